"""Arguments more than one subcommand takes, and the backend a run uses."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ecu_emulator.ecu.factory import resolve_backend
from ecu_emulator.ecu.mil.controllers import CONTROLLERS
from ecu_emulator.ecu.mil.observers import OBSERVERS
from ecu_emulator.options import BACKENDS, TIMINGS, Backend


def add_ecu_arguments(p: argparse.ArgumentParser, backend_help: str) -> None:
    p.add_argument("--observer", default="PABESO", type=str.upper, choices=list(OBSERVERS))
    p.add_argument("--controller", default="DBLF-CFBC", type=str.upper, choices=list(CONTROLLERS))
    p.add_argument("--backend", default=None, choices=list(BACKENDS), help=backend_help)


def add_timing_argument(p: argparse.ArgumentParser, help: str | None = None) -> None:
    p.add_argument("--timing", default="exact", choices=list(TIMINGS), help=help)


def backend_of(a: argparse.Namespace) -> Backend:
    """The backend of the run (``ecu.factory.resolve_backend``); its note goes to stderr."""
    backend, note = resolve_backend(a.backend, a.observer, a.controller)
    if note is not None:
        print(f"aseha: note: {note}", file=sys.stderr)
    return backend


class OutputDirError(ValueError):
    """An output directory that cannot be created or written."""


def out_dir(spec: str, option: str = "--out") -> Path:
    """The output directory ``spec``, created now (before any run), or OutputDirError naming it."""
    p = Path(spec)
    try:
        p.mkdir(parents=True, exist_ok=True)
        probe = p / ".aseha-write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise OutputDirError(f"{option} {spec}: cannot write there ({exc.strerror or exc})") from None
    return p
