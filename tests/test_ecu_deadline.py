"""The ECU node's bridge deadline is one re-armed timer (``EcuNode._arm_deadline``); it must run
exactly as one deadline event per release would: the same releases at the same instants, in the
same order among everything else, so the same bus log and trace."""

from __future__ import annotations

import dataclasses
import hashlib
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ecu_emulator.bench import over_bus
from ecu_emulator.bench.ecu_node import EcuNode
from ecu_emulator.bench.over_bus import BusOptions, run_over_bus
from ecu_emulator.config import DEFAULT
from ecu_emulator.scenario import BUILTIN


class PerReleaseDeadlineNode(EcuNode):
    """The reference: every release queues its own deadline event; only the newest one acts."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        self._seq_ref = 0
        self.queued = 0
        super().__init__(*args, **kwargs)

    def _arm_deadline(self, due_us: int) -> None:
        self._seq_ref += 1
        seq = self._seq_ref
        self.queued += 1
        self.sched.at(due_us, lambda t: self._deadline_ref(t, seq))

    def _deadline_ref(self, t_us: int, seq: int) -> None:
        if seq == self._seq_ref:
            self._task(t_us)


def _run(node: type[EcuNode], tmp: Path, monkeypatch: pytest.MonkeyPatch, **kw: Any) -> tuple[bytes, str, Any]:
    monkeypatch.setattr(over_bus, "EcuNode", node)
    sc = dataclasses.replace(BUILTIN["step"], duration=0.6, seed=7)
    r = run_over_bus(sc, DEFAULT, backend="sil", opts=BusOptions(log_dir=tmp, **kw))
    log = Path(r.extra["log"]).read_bytes()
    h = hashlib.sha256()
    for name in ("t", "xi1", "u", "mode"):
        h.update(np.ascontiguousarray(getattr(r.trace, name)).tobytes())
    return log, h.hexdigest(), r.extra["tasks"]


# bridged releases (a dropout long enough for FAULT, lost and late samples), samples reordered
# behind newer ones, and jittered arrivals that move the deadline by fractions of a period
CASES = {
    "dropout": {"sensor_dropout": (0.2, 0.26)},
    "loss": {"loss": 0.35},
    "reorder_jitter": {"ecu_rx_faults": {"reorder": 0.2, "duplicate": 0.1, "latency_sigma_ms": 0.4}},
    "compute_time": {"compute_us": 300, "loss": 0.2},
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_rearmed_deadline_runs_as_one_event_per_release(
    case: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    ref_log, ref_trace, ref_tasks = _run(PerReleaseDeadlineNode, tmp_path / "ref", monkeypatch, **CASES[case])
    log, trace, tasks = _run(EcuNode, tmp_path / "now", monkeypatch, **CASES[case])
    assert ref_tasks["bridged"] > 0 or case == "reorder_jitter"  # the deadline really fired
    assert tasks == ref_tasks
    assert trace == ref_trace
    assert log == ref_log


def test_bridge_shorter_than_a_period_is_refused() -> None:
    from ecu_emulator.canbus.vtime import CanMedium, Scheduler
    from ecu_emulator.ecu.factory import make_ecu

    sched = Scheduler()
    medium = CanMedium(sched, channel="deadline-test")
    try:
        with pytest.raises(ValueError, match="bridge_us must be at least one period"):
            EcuNode(sched, medium, make_ecu("mil", DEFAULT, "PABESO", "DBLF-CFBC"), lambda t: None, bridge_us=999)  # type: ignore[arg-type,return-value]
    finally:
        medium.shutdown()
