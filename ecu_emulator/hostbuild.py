"""What the project's builds of host extensions share (the cffi wrapper of ``ecu.sil.api_mode``,
the host library of ``ecu.sil.build``, the C scheduler of ``canbus.csched``): a file lock across
processes, the compiler's cause of a failure in one line, and the import of a built extension
from its path."""

from __future__ import annotations

import contextlib
import importlib.util
from collections.abc import Iterator
from pathlib import Path
from typing import Any


@contextlib.contextmanager
def file_lock(lock_path: Path) -> Iterator[None]:
    """Serialize builds across processes (e.g. pytest-xdist workers) where flock exists."""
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


def compiler_cause(text: str) -> str:
    """The compiler's first error (``x.c:1:2: error: ...``, a missing Python.h), else the last line."""
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    first = [ln for ln in lines if ": error:" in ln or "fatal error" in ln]
    return (first[:1] or lines[-1:] or ["no output"])[0][:300]


def load_extension(name: str, path: Path, error: type[Exception]) -> Any:
    """The extension module ``name`` built at ``path``.

    @raise error if it cannot be imported (a broken or foreign file in a cache), in one line
    """
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise error(f"{path} is not an extension module")
    mod = importlib.util.module_from_spec(spec)
    try:
        spec.loader.exec_module(mod)
    except ImportError as exc:
        raise error(f"cannot import {path.name}: {exc}") from None
    return mod
