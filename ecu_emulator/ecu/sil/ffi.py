"""The one cffi loader of the SIL: the host build of the firmware, bound once per build for both
the ECU task (``ecu.sil.task``) and its CAN layer (``ecu.sil.can_layer``), and for the bench's
host-only C helpers of ``firmware/host`` (frame length, the plant's codec and integrator:
``bench.host_c``, ``bench.plant_codec``, ``bench.plant_c``; the SIL's boundary conversion of a
release: ``ecu.sil.task``).

The cdef is read from the firmware's own public headers (comments, preprocessor lines and
``extern "C"`` guards dropped, integer macros substituted), so the Python view of the structs
cannot drift from the C one; the struct sizes of the task are also checked against the library
(``ecu_abi_size``).

Two ways to call the same library, chosen by ``ASEHA_CFFI``:
- ``auto`` (the default): API mode where the compiled wrapper can be built here (``api_mode``:
  Python's C headers and setuptools; built once per library content and cached), else ABI mode;
- ``api``: API mode or a ``FirmwareBuildError`` saying why not;
- ``abi``: ``ffi.dlopen``, nothing compiled beyond ``make host``.
Both run the same machine code (the wrapper links the library ``make host`` built) and give the
same results; API mode's calls cost about half as much. ``Firmware.mode`` says which one is bound
and ``Firmware.note`` why API mode is not.

The cache is keyed by the content of the built library (its sha256), not by its path: after a
rebuild every caller gets the new library, task and CAN layer alike. Each build is loaded from its
own copy, because ``dlopen`` of a path already loaded returns the old image.
"""

from __future__ import annotations

import functools
import hashlib
import os
import re
import shutil
import struct
import tempfile
import threading
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ecu_emulator.ecu.sil.api_mode import ApiBuildError, build_api_module, library_name, load_api_module
from ecu_emulator.ecu.sil.build import FIRMWARE_DIR, FirmwareBuildError, build_host_library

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
HOST_HEADERS = ("bench_can.h", "bench_plant.h", "bench_plant_node.h", "bench_ecu.h", "bench_ecu_node.h")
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
    kept. An integer macro used in a declaration (an array length) is replaced by its value.
    ``extern const`` globals lose their const: ABI mode reads them only so, and API mode takes
    their address only so (``ffi.addressof``; the C object stays const, nothing writes it)."""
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


CFFI_MODES = ("auto", "api", "abi")


@dataclass(frozen=True)
class Firmware:
    ffi: Any
    lib: Any
    macros: dict[str, int]
    path: Path  # the copy of the library that is bound (dlopen'ed, or linked by the API module)
    digest: str  # sha256 of the library
    mode: str = "abi"  # "api": the compiled wrapper (api_mode); "abi": ffi.dlopen
    note: str = ""  # why API mode is not bound ("" when it is, or when ABI mode was asked for)


_lock = threading.Lock()
_loaded: dict[tuple[str, str], Firmware] = {}  # (digest, mode asked for) -> binding


def _checked_mode(mode: str, what: str) -> str:
    if mode not in CFFI_MODES:
        raise FirmwareBuildError(f"{what} must be one of {', '.join(CFFI_MODES)}, not {mode!r}")
    return mode


def cffi_mode() -> str:
    """``ASEHA_CFFI`` (default ``auto``), checked."""
    return _checked_mode(os.environ.get("ASEHA_CFFI", "auto").strip().lower() or "auto", "ASEHA_CFFI")


def _cdefs(firmware_dir: Path) -> tuple[list[str], dict[str, int]]:
    """The four cdef parts (task, E2E, CAN layer, host helpers) in binding order, and their macros."""
    src = firmware_dir / "src"
    parts = (
        (TASK_HEADERS, src),
        (E2E_HEADERS, src),
        (("ecu_can.h",), src),
        (HOST_HEADERS, firmware_dir / "host"),
    )
    texts: list[str] = []
    macros: dict[str, int] = {}
    for headers, where in parts:
        text, m = header_cdef(headers, where)
        texts.append(text)
        macros |= m
    return texts, macros


def _bind_api(firmware_dir: Path, path: Path, digest: str, texts: list[str]) -> tuple[Any, Any, Path]:
    headers = (*TASK_HEADERS, *CAN_HEADERS, *HOST_HEADERS)
    dirs = (firmware_dir / "src", firmware_dir / "host", firmware_dir / "generated")
    module = build_api_module(firmware_dir, path, digest, "\n".join(texts), headers, dirs)
    ffi, lib = load_api_module(module, digest)
    return ffi, lib, module.parent / library_name(digest)


def _bind_abi(blob: bytes, path: Path, digest: str, texts: list[str]) -> tuple[Any, Any, Path]:
    from cffi import FFI

    copy = Path(tempfile.mkdtemp(prefix="aseha-sil-")) / library_name(digest)
    copy.write_bytes(blob)
    shutil.copymode(path, copy)
    ffi = FFI()
    for text in texts:
        ffi.cdef(text)
    return ffi, ffi.dlopen(str(copy)), copy


def load_firmware(firmware_dir: Path = FIRMWARE_DIR, mode: str | None = None) -> Firmware:
    """Build (if needed) and load the host library: one binding per library content and mode.

    @param mode  ``auto``, ``api`` or ``abi`` (module doc); None: ``ASEHA_CFFI``
    @raise FirmwareBuildError  the build failed, or API mode was asked for and cannot be had
    """
    asked = cffi_mode() if mode is None else _checked_mode(mode, "cffi mode")
    path = build_host_library(firmware_dir=firmware_dir)
    blob = path.read_bytes()
    digest = hashlib.sha256(blob).hexdigest()
    with _lock:
        fw = _loaded.get((digest, asked))
        if fw is not None:
            return fw
        texts, macros = _cdefs(firmware_dir)
        note = ""
        bound: tuple[Any, Any, Path] | None = None
        if asked != "abi":
            try:
                bound = _bind_api(firmware_dir, path, digest, texts)
            except ApiBuildError as exc:
                if asked == "api":
                    raise FirmwareBuildError(f"cffi API mode: {exc}") from exc
                note = str(exc)
        kind = "api" if bound is not None else "abi"
        ffi, lib, copy = bound if bound is not None else _bind_abi(blob, path, digest, texts)
        for i, name in enumerate(ABI_STRUCTS):
            c_size, py_size = int(lib.ecu_abi_size(i)), ffi.sizeof(name)
            if c_size != py_size:
                raise RuntimeError(f"firmware ABI mismatch: sizeof({name}) is {c_size} in C, {py_size} in cffi")
        fw = Firmware(ffi, lib, macros, copy, digest, kind, note)
        _loaded[(digest, asked)] = fw
        return fw


_CODES = {"int8_t": "b", "uint8_t": "B", "int16_t": "h", "uint16_t": "H", "int32_t": "i", "uint32_t": "I"}


def struct_reader(ffi: Any, cdata: Any, names: tuple[str, ...]) -> Callable[[], tuple[int, ...]]:
    """A function giving the integer fields ``names`` of the struct ``cdata`` points to, in that
    order, read in one ``struct.unpack_from`` of its memory (one call instead of a cffi attribute
    read per field). The layout is cffi's (offsets and types from the cdef, which the loader checks
    against the library's struct sizes), in native byte order."""
    fields = dict(ffi.typeof(cdata).item.fields)
    order = sorted(names, key=lambda n: fields[n].offset)
    fmt, at = "=", 0
    for n in order:
        f = fields[n]
        fmt += "x" * (f.offset - at) + _CODES[f.type.cname]
        at = f.offset + ffi.sizeof(f.type)
    unpack, buf = struct.Struct(fmt).unpack_from, ffi.buffer(cdata)
    where = [order.index(n) for n in names]
    if where == list(range(len(names))):
        return functools.partial(unpack, buf)

    def reordered() -> tuple[int, ...]:
        vals = unpack(buf)
        return tuple(vals[j] for j in where)

    return reordered
