"""Reference traces: a short seeded run over the virtual bus, SIL and MIL, must give exactly the
bus log (bytes of ``bus.log``) and the trace (every column's float64 bytes) pinned here.

The bench is deterministic (integer virtual time, seeded sensors and faults), so any change of
these hashes is a change of behaviour: of a frame's content or timing, of the plant, of the ECU
or of the order of events. A speed-up must leave them alone. A deliberate change of behaviour
updates them in the same commit, and its message says why the bench now behaves differently
(print the new values with ``pytest tests/test_reference_trace.py -s``)."""

from __future__ import annotations

import dataclasses
import hashlib
from pathlib import Path

import numpy as np
import pytest
from conftest import host_firmware

from ecu_emulator.bench import host_c
from ecu_emulator.bench.over_bus import BusOptions, run_over_bus
from ecu_emulator.canbus import vtime
from ecu_emulator.config import DEFAULT
from ecu_emulator.report.metrics import Trace
from ecu_emulator.scenario import BUILTIN

DURATION_S = 1.5  # covers the disturbance step at 1 s

# backend -> (sha256 of bus.log, sha256 of the trace's columns)
REFERENCE = {
    "sil": (
        "3d01e7b716171cc4faec4d9fef21eb43c428cbf42d3bb5fe2fad4f06ca26dacc",
        "96230761c327fd8c53e5331035b6956058ee8632e9668ca470744a7e03799911",
    ),
    "mil": (
        "8af7361321ce0480aebce17d3f63afc1fd0a702642bd5d4e4f626d89f8b9fdba",
        "72efe59ef4eef944938a031821e00ddc4ac603584489bccb58118ddd5d094f4d",
    ),
}


def trace_digest(tr: Trace) -> str:
    h = hashlib.sha256()
    for col in Trace.COLUMNS:
        h.update(np.ascontiguousarray(getattr(tr, col), dtype="<f8").tobytes())
    return h.hexdigest()


@pytest.mark.parametrize("backend", sorted(REFERENCE))
def test_seeded_step_run_reproduces_its_reference_bus_log_and_trace(backend: str, tmp_path: Path) -> None:
    sc = dataclasses.replace(BUILTIN["step"], duration=DURATION_S)
    r = run_over_bus(sc, DEFAULT, backend=backend, opts=BusOptions(log_dir=tmp_path))
    assert r.diverged is None
    log_hash = hashlib.sha256((tmp_path / "bus.log").read_bytes()).hexdigest()
    tr_hash = trace_digest(r.trace)
    print(f"\n{backend}: bus.log {log_hash}\n{backend}: trace   {tr_hash}")
    want_log, want_tr = REFERENCE[backend]
    assert r.extra["frames"]["plant_tx"] == round(DURATION_S * 1000)  # one PlantSensors per period
    assert log_hash == want_log, (
        f"{backend}: the bus log of the reference run changed. If this is a deliberate change of "
        "behaviour, update REFERENCE in this file and say why in the commit; a pure speed-up must not change it."
    )
    assert tr_hash == want_tr, (
        f"{backend}: the trace of the reference run changed. If this is a deliberate change of "
        "behaviour, update REFERENCE in this file and say why in the commit; a pure speed-up must not change it."
    )


@pytest.mark.parametrize("backend", sorted(REFERENCE))
def test_the_python_references_give_the_same_run(backend: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Without the host helpers (as on a machine that cannot build them) the plant's codec, its
    RK4 and the frame length run in Python: the same bus log and trace."""
    monkeypatch.setattr(host_c, "load", lambda: None)
    sc = dataclasses.replace(BUILTIN["step"], duration=DURATION_S)
    r = run_over_bus(sc, DEFAULT, backend=backend, opts=BusOptions(log_dir=tmp_path))
    log_hash = hashlib.sha256((tmp_path / "bus.log").read_bytes()).hexdigest()
    assert (log_hash, trace_digest(r.trace)) == REFERENCE[backend]


def test_the_abi_binding_gives_the_same_run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The C helpers and the SIL called through ``ffi.dlopen`` instead of the compiled wrapper
    (``ASEHA_CFFI=abi``, what a machine without Python's C headers gets): the same bus log and trace."""
    monkeypatch.setenv("ASEHA_CFFI", "abi")
    assert host_firmware().mode == "abi"
    sc = dataclasses.replace(BUILTIN["step"], duration=DURATION_S)
    r = run_over_bus(sc, DEFAULT, backend="sil", opts=BusOptions(log_dir=tmp_path))
    log_hash = hashlib.sha256((tmp_path / "bus.log").read_bytes()).hexdigest()
    assert (log_hash, trace_digest(r.trace)) == REFERENCE["sil"]


def test_the_python_scheduler_gives_the_same_run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The bench's events ordered by the Python reference scheduler (``ASEHA_SCHED=py``, what a
    machine that cannot build ``canbus/csched.c`` gets) instead of the C one: the same bus log
    and trace."""
    monkeypatch.setenv("ASEHA_SCHED", "py")
    assert type(vtime.new_scheduler()) is vtime.Scheduler
    sc = dataclasses.replace(BUILTIN["step"], duration=DURATION_S)
    r = run_over_bus(sc, DEFAULT, backend="sil", opts=BusOptions(log_dir=tmp_path))
    log_hash = hashlib.sha256((tmp_path / "bus.log").read_bytes()).hexdigest()
    assert (log_hash, trace_digest(r.trace)) == REFERENCE["sil"]
