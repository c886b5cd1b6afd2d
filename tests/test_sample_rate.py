"""The bench over the bus takes the plant's rate at a sample (the trace's acceleration and d_ext)
from the first stage of the plant's next advance when that advance starts at the sample with the
same command (``PlantNode.sample_rate``), else from ``plant.rhs`` at the sample. Both give the
same doubles: a run with the capture disabled, where every row takes ``plant.rhs``, has the same
trace bit for bit. The cases cover the capture (exact timing), a command applied at the very
instant of its sample (ideal timing: the next advance integrates the new command, so the row
must not take its rate), the valve's fail-safe, and a run whose plant leaves its stroke."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pytest

from ecu_emulator.bench import plant_c
from ecu_emulator.bench.over_bus import BusOptions, run_over_bus
from ecu_emulator.bench.plant_node import PlantNode
from ecu_emulator.config import DEFAULT
from ecu_emulator.report.metrics import Trace
from ecu_emulator.scenario import BUILTIN

CASES: dict[str, tuple[float | None, dict[str, Any], str]] = {
    # name: (the plant's stroke, m (None: the scenario's), BusOptions, which rate most rows take)
    "exact": (None, {}, "captured"),
    "ideal": (None, {"timing": "ideal"}, "rhs"),
    "failsafe": (None, {"plant_rx_faults": {"busoff_window_s": (0.1, 0.15)}}, "captured"),
    # the step's piston passes 10.8 mm at about 70 ms: the run stops there
    "diverging": (0.0108, {}, "captured"),
}


def _run(case: str, capture: bool, monkeypatch: pytest.MonkeyPatch) -> tuple[Trace, int, dict[str, Any]]:
    stroke, kw, _ = CASES[case]
    calls = [0]
    rhs = plant_c.CPlant.rhs

    def counting_rhs(self: plant_c.CPlant, *a: Any) -> Any:
        calls[0] += 1
        return rhs(self, *a)

    with monkeypatch.context() as m:
        m.setattr(plant_c.CPlant, "rhs", counting_rhs)
        if not capture:  # every row computes its rate at the sample
            m.setattr(PlantNode, "sample_rate", property(lambda self: None, lambda self, v: None), raising=False)
        sc = dataclasses.replace(BUILTIN["step"], duration=0.3)
        if stroke is not None:
            sc = dataclasses.replace(sc, plant=dataclasses.replace(sc.plant, x_stroke=stroke))
        r = run_over_bus(sc, DEFAULT, backend="sil", opts=BusOptions(**kw))
    return r.trace, calls[0], {"diverged": r.diverged, "failsafe": r.extra["plant_failsafe"]["count"]}


@pytest.mark.parametrize("case", sorted(CASES))
def test_captured_rate_equals_rhs_at_the_sample(case: str, monkeypatch: pytest.MonkeyPatch) -> None:
    tr, calls, outcome = _run(case, True, monkeypatch)
    ref, ref_calls, ref_outcome = _run(case, False, monkeypatch)
    assert outcome == ref_outcome
    assert (outcome["diverged"] is not None) == (case == "diverging")
    assert (outcome["failsafe"] > 0) == (case == "failsafe")
    rows = len(tr.t)
    assert rows == len(ref.t) and rows > 10
    assert ref_calls == rows  # without the capture every row took plant.rhs
    for c in Trace.COLUMNS:
        a, b = getattr(tr, c).astype(float), getattr(ref, c).astype(float)
        assert a.tobytes() == b.tobytes(), c
    assert np.isfinite(tr.a).sum() > rows // 2  # the rows do carry rates
    if CASES[case][2] == "captured":
        assert calls <= rows // 10  # the capture, not plant.rhs, gave almost every row
    else:
        assert calls >= rows - 1  # the command changed at the sample: no row took the next advance's rate
