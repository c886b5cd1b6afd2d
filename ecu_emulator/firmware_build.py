"""Build the ECU firmware for the host (SIL) on demand.

``build_host_library()`` runs ``make -C firmware host`` (which compiles every
``firmware/src/*.c`` into ``firmware/build/host/libaseha_fw.so``) at most once per process,
and again only if a firmware source or the Makefile changed since (mtime check).  Load the
result with ``cffi.FFI().dlopen(str(path))``.

A missing ``make`` or C compiler raises :class:`MissingToolError` naming the tool; a failing
build raises :class:`FirmwareBuildError` with make's output.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import subprocess
import threading
from collections.abc import Iterator, Sequence
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FIRMWARE_DIR = ROOT / "firmware"
HOST_LIBRARY = FIRMWARE_DIR / "build" / "host" / "libaseha_fw.so"

_COMPILERS = ("cc", "gcc")
_lock = threading.Lock()
_built_at: float | None = None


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


def run_make(target: str, *variables: str, check: bool = True) -> subprocess.CompletedProcess[str]:
    """Run ``make -C firmware TARGET [VAR=value ...]`` and return the completed process.

    With ``check`` a non-zero exit raises FirmwareBuildError carrying make's output.
    """
    cmd: Sequence[str] = [find_make(), "-C", str(FIRMWARE_DIR), target, *variables]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if check and proc.returncode != 0:
        raise FirmwareBuildError(
            f"`{' '.join(cmd)}` failed with exit code {proc.returncode}\n"
            f"--- stdout ---\n{proc.stdout[-4000:]}\n--- stderr ---\n{proc.stderr[-4000:]}"
        )
    return proc


def _newest_input_mtime() -> float:
    paths = [FIRMWARE_DIR / "Makefile", *sorted((FIRMWARE_DIR / "src").glob("*.[ch]"))]
    return max(p.stat().st_mtime for p in paths if p.exists())


@contextlib.contextmanager
def _build_lock() -> Iterator[None]:
    """Serialize builds across processes (e.g. pytest-xdist workers) where flock exists."""
    lock_path = FIRMWARE_DIR / "build" / ".host-build.lock"
    lock_path.parent.mkdir(parents=True, exist_ok=True)
    with lock_path.open("w") as fh:
        try:
            import fcntl
        except ImportError:  # pragma: no cover - non-POSIX
            yield
            return
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh.fileno(), fcntl.LOCK_UN)


def build_host_library(force: bool = False) -> Path:
    """Build ``firmware/build/host/libaseha_fw.so`` if needed and return its path.

    make runs once per process (and again when a source is newer than the last build, or
    with ``force``); make's own dependency tracking keeps repeated runs cheap.
    """
    global _built_at
    with _lock:
        fresh = _built_at is not None and HOST_LIBRARY.exists() and _newest_input_mtime() <= _built_at
        if fresh and not force:
            return HOST_LIBRARY
        cc = find_c_compiler()
        with _build_lock():
            run_make("host", f"CC={cc}")
        if not HOST_LIBRARY.exists():
            raise FirmwareBuildError(f"make host succeeded but {HOST_LIBRARY} does not exist")
        _built_at = HOST_LIBRARY.stat().st_mtime
        return HOST_LIBRARY
