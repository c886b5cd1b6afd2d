"""The bench's event scheduler in C (``csched.c``): ``vtime.Scheduler``'s methods and order of
events, as a Python extension type, for the bench's virtual time (``vtime.new_scheduler``); on
it, ``vtime.Timer``'s twin (``Timer``, ``vtime.new_timer``) and the hot part of
``vtime.CanMedium`` (``MediumCore``: transmit, arbitration, the end of a frame with one receiving
port), which the medium takes whenever its scheduler is the C one.

It only makes the bench faster: the events run in the same order as with the Python reference
(tests/test_csched.py drives both with the same random programs, and the pinned reference runs of
tests/test_reference_trace.py run on it). It is compiled on first use, with the C compiler and
Python's C headers, into ``build/csched/<digest of the source and the Python build>/`` in this
checkout, under a file lock, and reused by every later process. Where it cannot be built (no
compiler, no headers, a read-only checkout) the bench keeps the Python scheduler.

``ASEHA_SCHED`` chooses: ``auto`` (the default: C where it builds), ``c`` (C or a
``SchedulerBuildError`` saying why not), ``py`` (the Python reference).
"""

from __future__ import annotations

import hashlib
import os
import shlex
import subprocess
import sys
import sysconfig
from pathlib import Path
from typing import Any

from ecu_emulator.hostbuild import compiler_cause, file_lock, load_extension
from ecu_emulator.options import env_choice

SOURCE = Path(__file__).with_name("csched.c")
BUILD_DIR = Path(__file__).resolve().parents[2] / "build" / "csched"
MODULE = "_aseha_csched"
MODES = ("auto", "c", "py")
# warnings are errors: the source compiles clean with gcc and clang
CFLAGS = ("-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-fno-strict-aliasing", "-fPIC", "-shared")


class SchedulerBuildError(RuntimeError):
    """The C scheduler could not be built or loaded here (the message says why, in one line)."""


def scheduler_mode() -> str:
    """``ASEHA_SCHED`` (default ``auto``), checked."""
    return env_choice("ASEHA_SCHED", MODES, SchedulerBuildError)


def _compiler() -> list[str]:
    """``$CC``, else the compiler Python was built with, else ``cc``."""
    cc = os.environ.get("CC") or sysconfig.get_config_var("CC") or "cc"
    return shlex.split(cc)


def _digest(source: bytes) -> str:
    """The build's key: the source, the compiler command and the Python it is built for."""
    h = hashlib.sha256(source)
    for part in (*_compiler(), *CFLAGS, sys.version, sysconfig.get_config_var("EXT_SUFFIX") or ""):
        h.update(b"\0" + part.encode())
    return h.hexdigest()


def build(source: Path = SOURCE, build_dir: Path = BUILD_DIR) -> Path:
    """The extension module compiled from ``source``, built if it is not there yet.

    @param source     the C source
    @param build_dir  the cache: one folder per digest (``_digest``)
    @return the module's path
    @raise SchedulerBuildError naming the cause (no Python.h, no compiler, a compile error, a
           cache that cannot be written)
    """
    try:
        text = source.read_bytes()
    except OSError as exc:
        raise SchedulerBuildError(f"cannot read {source}: {exc.strerror}") from None
    digest = _digest(text)
    suffix = sysconfig.get_config_var("EXT_SUFFIX") or ".so"
    target = build_dir / digest[:16] / (MODULE + suffix)
    if target.exists():
        return target
    include = Path(sysconfig.get_paths()["include"])
    if not (include / "Python.h").is_file():
        raise SchedulerBuildError(f"no Python.h in {include} (Debian: apt-get install python3-dev)")
    try:
        with file_lock(build_dir / ".lock"):
            if target.exists():  # built by another process meanwhile
                return target
            target.parent.mkdir(parents=True, exist_ok=True)
            tmp = target.with_name(f".{os.getpid()}{suffix}")
            src = target.with_name(f".{os.getpid()}.c")  # the very text the digest names
            src.write_bytes(text)
            cmd = [*_compiler(), *CFLAGS, f"-I{include}", str(src), "-o", str(tmp)]
            try:
                proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
            except OSError as exc:
                raise SchedulerBuildError(f"cannot run the C compiler {cmd[0]}: {exc.strerror}") from None
            src.unlink(missing_ok=True)
            if proc.returncode != 0:
                tmp.unlink(missing_ok=True)
                cause = compiler_cause(proc.stderr + proc.stdout).replace(src.name, source.name)
                raise SchedulerBuildError(f"compiling {source.name} failed: {cause}")
            os.replace(tmp, target)
    except OSError as exc:  # a read-only checkout, a full disk
        raise SchedulerBuildError(f"cannot write {build_dir}: {exc.strerror}") from None
    return target


def load_module(path: Path) -> Any:
    """The module built by ``build``.

    @raise SchedulerBuildError if it cannot be imported (a broken or foreign file in the cache)
    """
    return load_extension(MODULE, path, SchedulerBuildError)


_loaded: dict[Path, Any] = {}


def _module_of(sched: object) -> Any:
    """The loaded C module whose ``Scheduler`` ``sched`` is, else None."""
    for mod in _loaded.values():
        if type(sched) is mod.Scheduler:
            return mod
    return None


def medium_core_type(sched: object) -> Any:
    """The C ``MediumCore`` type when ``sched`` is a C scheduler (whose module defines both),
    else None (the medium stays in Python)."""
    mod = _module_of(sched)
    return None if mod is None else mod.MediumCore


def timer_type(sched: object) -> Any:
    """The C ``Timer`` type when ``sched`` is a C scheduler, else None."""
    mod = _module_of(sched)
    return None if mod is None else mod.Timer


def scheduler_type() -> Any:
    """The C ``Scheduler`` type (built and imported once per process).

    @raise SchedulerBuildError if it cannot be built or imported here
    """
    path = build(SOURCE, BUILD_DIR)
    mod = _loaded.get(path)
    if mod is None:
        mod = _loaded[path] = load_module(path)
    return mod.Scheduler
