"""The SIL's two cffi bindings of one host library (``ecu.sil.ffi``, ``ecu.sil.api_mode``): the
compiled wrapper (API mode) is what the bench binds wherever it can be built, CI included; ABI
mode (``ffi.dlopen``) stays for machines without Python's C headers. Both call the same machine
code: the reference runs of tests/test_reference_trace.py are pinned for the default binding and
for ABI mode. A wrapper that cannot be built, and a bad ``ASEHA_CFFI``, are one line each."""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest
from conftest import host_firmware, missing

from ecu_emulator.cli import main
from ecu_emulator.ecu.sil.api_mode import ApiBuildError, build_api_module
from ecu_emulator.ecu.sil.build import FIRMWARE_DIR, FirmwareBuildError
from ecu_emulator.ecu.sil.ffi import HOST_HEADERS, cffi_mode, load_firmware


def test_the_default_binding_is_the_compiled_one(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("ASEHA_CFFI", raising=False)
    host_firmware()  # skips (fails in CI) without a C compiler
    fw = load_firmware()
    if fw.mode != "api":
        missing(f"cffi API mode cannot be built here: {fw.note}")
    assert fw.note == ""
    assert fw.path.parent.parent == FIRMWARE_DIR / "build" / "host" / "cffi"
    # the module links the library make host built, byte for byte
    assert hashlib.sha256(fw.path.read_bytes()).hexdigest() == fw.digest
    assert type(fw.lib.bench_frame_bits).__name__ == "builtin_function_or_method"  # not a libffi pointer


def test_both_bindings_compute_the_same() -> None:
    host_firmware()
    api, abi = load_firmware(mode="auto"), load_firmware(mode="abi")
    if api.mode != "api":
        missing(f"cffi API mode cannot be built here: {api.note}")
    assert (abi.mode, abi.digest) == ("abi", api.digest) and abi.lib is not api.lib
    frames = [(0x100, bytes(range(8))), (0x7FF, b"\xff" * 8), (0x0, b""), (0x123, b"\x00\x55")]
    for fid, data in frames:
        got = [
            fw.lib.bench_frame_bits(fid, fw.ffi.from_buffer("uint8_t[]", bytearray(data or b"\0")), len(data))
            for fw in (api, abi)
        ]
        assert got[0] == got[1] > 44  # 44 bits: the smallest data frame before stuffing
    # an out-of-range argument is refused the same way by both wrappers
    for fw in (api, abi):
        with pytest.raises(OverflowError):
            fw.lib.bench_frame_bits(-1, fw.ffi.NULL, 0)


def test_a_wrapper_that_cannot_be_built_is_one_line(tmp_path: Path) -> None:
    fw = host_firmware()
    (tmp_path / "build").mkdir()
    conflicting = "typedef struct { int only; } bench_plant_t;"  # bench_plant.h declares another
    with pytest.raises(ApiBuildError) as err:
        dirs = tuple(FIRMWARE_DIR / d for d in ("src", "host", "generated"))
        build_api_module(tmp_path, fw.path, "0" * 64, conflicting, HOST_HEADERS, dirs)
    msg = str(err.value)
    print(msg)
    assert "\n" not in msg and msg.startswith("compiling the cffi wrapper failed:"), msg
    assert "bench_plant_t" in msg  # the compiler's own words on the conflicting type
    assert not (tmp_path / "build" / "host" / "cffi" / ("0" * 16)).exists()  # nothing half-built is cached


def test_a_bad_mode_is_one_line_from_the_command_line(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setenv("ASEHA_CFFI", "fast")
    with pytest.raises(FirmwareBuildError, match="ASEHA_CFFI must be one of auto, api, abi, not 'fast'"):
        cffi_mode()
    for backend in ("sil", "mil"):
        rc = main(["run", "--backend", backend, "--duration", "0.05"])
        err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
        assert rc == 2 and len(err) == 1 and "ASEHA_CFFI" in err[0], err


def test_no_python_headers_is_said_without_a_compile(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A machine without Python's C headers (Debian without python3-dev): one line naming them,
    found before any compiler runs, so ``auto`` falls back to ABI mode at no cost."""
    import sysconfig

    fw = host_firmware()
    empty = tmp_path / "include"
    empty.mkdir()
    monkeypatch.setattr(sysconfig, "get_paths", lambda *a, **k: {"include": str(empty)})
    with pytest.raises(ApiBuildError, match=r"no Python\.h in .*python3-dev") as err:
        build_api_module(tmp_path, fw.path, "1" * 64, "", HOST_HEADERS, (FIRMWARE_DIR / "host",))
    assert "\n" not in str(err.value)
    assert not (tmp_path / "build").exists()  # nothing was started
