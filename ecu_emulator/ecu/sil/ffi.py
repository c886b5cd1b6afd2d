"""The one cffi loader of the SIL: the host build of the firmware, bound once per build for both
the ECU task (``ecu.sil.task``) and its CAN layer (``ecu.sil.can_layer``), and for the bench's
host-only C helpers of ``firmware/host`` (frame length, the plant's codec and integrator:
``bench.host_c``, ``bench.plant_codec``, ``bench.plant_c``; the SIL's boundary conversion of a
release: ``ecu.sil.task``).

The cdef is read from the firmware's own public headers (comments, preprocessor lines and
``extern "C"`` guards dropped, integer macros substituted), so the Python view of the structs
cannot drift from the C one; the struct sizes of the task are also checked against the library
(``ecu_abi_size``). ABI mode: nothing is compiled here beyond ``make host``.

The cache is keyed by the content of the built library (its sha256), not by its path: after a
rebuild every caller gets the new library, task and CAN layer alike. Each build is loaded from its
own copy, because ``dlopen`` of a path already loaded returns the old image.
"""

from __future__ import annotations

import hashlib
import re
import shutil
import tempfile
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ecu_emulator.ecu.sil.build import FIRMWARE_DIR, build_host_library

# the headers the SIL binds, in include order
TASK_HEADERS = (
    "aseha_config.h",
    "aseha_model.h",
    "pabeso.h",
    "dblf_cfbc.h",
    "ecu_timing.h",
    "fast_est.h",
    "ecu.h",
)
E2E_HEADERS = ("e2e_p02.h",)
CAN_HEADERS = ("e2e_p02.h", "ecu_can.h")
# host-only helpers of the bench (firmware/host: frame length, the plant's side of the codec)
HOST_HEADERS = ("bench_can.h", "bench_plant.h", "bench_ecu.h")
# struct sizes the library reports through ecu_abi_size(index), in this order
ABI_STRUCTS = (
    "aseha_config_t",
    "ecu_t",
    "ecu_in_t",
    "ecu_out_t",
    "aseha_terms_t",
    "pabeso_t",
    "pabeso_est_t",
    "dblf_cfbc_t",
    "dblf_out_t",
    "dblf_in_t",
    "ecu_timing_t",
    "ecu_segments_t",
    "fast_est_t",
)

_DEFINE = re.compile(r"#\s*define\s+(\w+)\s+\(?\s*(?:\(\w+\))?\s*(-?(?:0x[0-9A-Fa-f]+|\d+))[Uu]?\s*\)?\s*$")


def _strip_comments(text: str) -> str:
    text = re.sub(r"/\*.*?\*/", " ", text, flags=re.DOTALL)
    return re.sub(r"//[^\n]*", " ", text)


def _logical_lines(text: str) -> list[str]:
    return _strip_comments(text).replace("\\\n", " ").splitlines()


def header_cdef(headers: tuple[str, ...] = TASK_HEADERS, src: Path | None = None) -> tuple[str, dict[str, int]]:
    """The declarations of ``headers`` (in firmware/src) for cffi, and their integer #defines.

    Lines inside ``#ifdef __cplusplus`` are dropped; other conditionals (include guards) are
    kept. An integer macro used in a declaration (an array length) is replaced by its value."""
    src_dir = src if src is not None else FIRMWARE_DIR / "src"
    decls: list[str] = []
    macros: dict[str, int] = {}
    for name in headers:
        skip: list[bool] = []
        for line in _logical_lines((src_dir / name).read_text()):
            s = line.strip()
            if s.startswith("#"):
                d = s[1:].strip()
                if d.startswith(("if", "ifdef", "ifndef")):
                    skip.append(d.split()[-1] == "__cplusplus")
                elif d.startswith("endif") and skip:
                    skip.pop()
                elif not any(skip):
                    m = _DEFINE.match(s)
                    if m:
                        macros[m.group(1)] = int(m.group(2), 0)
                continue
            if any(skip):
                continue
            # cffi's ABI mode reads a global only if it is not declared const
            decls.append(line.replace("extern const ", "extern "))
    text = "\n".join(decls)
    if macros:
        text = re.sub(r"\b(" + "|".join(map(re.escape, macros)) + r")\b", lambda m: str(macros[m.group(1)]), text)
    return text, macros


E2E_CDEF = header_cdef(E2E_HEADERS)[0]  # e2e_p02.h (also bound by tests/test_e2e.py)
CAN_CDEF = header_cdef(CAN_HEADERS)[0]  # e2e_p02.h + ecu_can.h (also tests/test_ecu_can_c.py)


@dataclass(frozen=True)
class Firmware:
    ffi: Any
    lib: Any
    macros: dict[str, int]
    path: Path  # the private copy that was dlopen'ed
    digest: str  # sha256 of the library


_lock = threading.Lock()
_loaded: dict[str, Firmware] = {}


def load_firmware(firmware_dir: Path = FIRMWARE_DIR) -> Firmware:
    """Build (if needed) and load the host library: one cffi handle per library content."""
    from cffi import FFI

    path = build_host_library(firmware_dir=firmware_dir)
    blob = path.read_bytes()
    digest = hashlib.sha256(blob).hexdigest()
    with _lock:
        fw = _loaded.get(digest)
        if fw is not None:
            return fw
        tmp = Path(tempfile.mkdtemp(prefix="aseha-sil-"))
        copy = tmp / f"libaseha_fw-{digest[:16]}.so"
        copy.write_bytes(blob)
        shutil.copymode(path, copy)
        ffi = FFI()
        src = firmware_dir / "src"
        task_cdef, macros = header_cdef(TASK_HEADERS, src)
        can_cdef, can_macros = header_cdef(("ecu_can.h",), src)
        e2e_cdef, e2e_macros = header_cdef(E2E_HEADERS, src)
        host_cdef, host_macros = header_cdef(HOST_HEADERS, firmware_dir / "host")
        ffi.cdef(task_cdef)
        ffi.cdef(e2e_cdef)
        ffi.cdef(can_cdef)
        ffi.cdef(host_cdef)
        lib = ffi.dlopen(str(copy))
        for i, name in enumerate(ABI_STRUCTS):
            c_size, py_size = int(lib.ecu_abi_size(i)), ffi.sizeof(name)
            if c_size != py_size:
                raise RuntimeError(f"firmware ABI mismatch: sizeof({name}) is {c_size} in C, {py_size} in cffi")
        fw = Firmware(ffi, lib, macros | e2e_macros | can_macros | host_macros, copy, digest)
        _loaded[digest] = fw
        return fw
