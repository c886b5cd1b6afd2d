"""Build the ECU firmware for the host (SIL) on demand.

``build_host_library()`` runs ``make -C firmware host`` (which compiles every
``firmware/src/*.c``, the generated codec ``firmware/generated/*.c`` and the bench's host-only
helpers ``firmware/host/*.c`` into ``firmware/build/host/libaseha_fw.so``) at most once per
process, and again only if one of those sources or the Makefile changed since (mtime check).  The result
is loaded by ``ecu.sil.ffi.load_firmware()``, the one cffi loader of the SIL.
``firmware_dir`` points every function at another copy of the firmware tree (tests use it).

A missing ``make`` or C compiler raises :class:`MissingToolError` naming the tool; a failing
build raises :class:`FirmwareBuildError` with make's output.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import subprocess
import threading
from collections.abc import Sequence
from pathlib import Path

from ecu_emulator.hostbuild import file_lock

ROOT = Path(__file__).resolve().parents[3]
FIRMWARE_DIR = ROOT / "firmware"
HOST_LIBRARY_REL = Path("build") / "host" / "libaseha_fw.so"
HOST_LIBRARY = FIRMWARE_DIR / HOST_LIBRARY_REL
# what the host library is built from: the firmware, its generated CAN codec, the bench's host helpers
SOURCE_DIRS = ("src", "generated", "host")

_COMPILERS = ("cc", "gcc")
_lock = threading.Lock()
_built_at: dict[Path, float] = {}


class FirmwareBuildError(RuntimeError):
    """The firmware build failed."""


class MissingToolError(FirmwareBuildError):
    """A tool the build needs (make, a C compiler, ...) is not on PATH."""

    def __init__(self, tool: str, hint: str = "") -> None:
        self.tool = tool
        msg = f"firmware build needs `{tool}`, which is not on PATH"
        super().__init__(f"{msg}: {hint}" if hint else msg)


def find_c_compiler() -> str:
    """The C compiler make will use: $CC if set, else the first of cc, gcc on PATH."""
    env_cc = os.environ.get("CC")
    candidates = (env_cc,) if env_cc else _COMPILERS
    for cc in candidates:
        if shutil.which(cc.split()[0]) is not None:
            return cc
    raise MissingToolError(" or ".join(candidates), "install a C99 compiler (Debian: apt-get install gcc)")


def find_make() -> str:
    """Path of GNU make, or MissingToolError."""
    make = shutil.which("make")
    if make is None:
        raise MissingToolError("make", "install GNU make (Debian: apt-get install make)")
    return make


def run_make(
    target: str, *variables: str, check: bool = True, firmware_dir: Path = FIRMWARE_DIR
) -> subprocess.CompletedProcess[str]:
    """Run ``make -C firmware TARGET [VAR=value ...]`` and return the completed process.

    With ``check`` a non-zero exit raises FirmwareBuildError carrying make's output.
    """
    cmd: Sequence[str] = [find_make(), "-C", str(firmware_dir), target, *variables]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if check and proc.returncode != 0:
        raise FirmwareBuildError(
            f"`{' '.join(cmd)}` failed with exit code {proc.returncode}\n"
            f"--- stdout ---\n{proc.stdout[-4000:]}\n--- stderr ---\n{proc.stderr[-4000:]}"
        )
    return proc


def _newest_input_mtime(firmware_dir: Path) -> float:
    paths = [firmware_dir / "Makefile"]
    for sub in SOURCE_DIRS:
        paths.extend(sorted((firmware_dir / sub).glob("*.[ch]")))
    return max(p.stat().st_mtime for p in paths if p.exists())


def build_lock(firmware_dir: Path) -> contextlib.AbstractContextManager[None]:
    """Serialize builds across processes (e.g. pytest-xdist workers) where flock exists."""
    return file_lock(firmware_dir / "build" / ".host-build.lock")


def build_host_library(force: bool = False, firmware_dir: Path = FIRMWARE_DIR) -> Path:
    """Build ``firmware/build/host/libaseha_fw.so`` if needed and return its path.

    make runs once per process (and again when a source is newer than the last build, or
    with ``force``); make's own dependency tracking keeps repeated runs cheap.
    """
    fw_dir = firmware_dir.resolve()
    lib = fw_dir / HOST_LIBRARY_REL
    with _lock:
        built = _built_at.get(fw_dir)
        fresh = built is not None and lib.exists() and _newest_input_mtime(fw_dir) <= built
        if fresh and not force:
            return lib
        cc = find_c_compiler()
        with build_lock(fw_dir):
            run_make("host", f"CC={cc}", firmware_dir=fw_dir)
        if not lib.exists():
            raise FirmwareBuildError(f"make host succeeded but {lib} does not exist")
        _built_at[fw_dir] = lib.stat().st_mtime
        return lib
