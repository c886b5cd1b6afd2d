"""The plant node's C path for the usual ValveCommand (``bench/plant_node_c.py``,
firmware/host/bench_plant_node.c) against its Python reference (``ASEHA_PLANT_NODE=py``): seeded
runs over the bus with lost, duplicated, reordered, corrupted and late commands, the valve's
fail-safe, disturbances, and a piston that leaves its stroke give the same bus log, trace,
figures, plant state and E2E state, and the C path did take most commands. Where it does not
apply (the Python plant or codec, a profile the C does not evaluate) the node does not take it."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from conftest import host_firmware

from ecu_emulator.bench import host_c, plant_node, plant_node_c
from ecu_emulator.bench.over_bus import BusOptions, run_over_bus
from ecu_emulator.bench.plant_c import CPlant
from ecu_emulator.bench.plant_codec import CPlantCodec, PyPlantCodec
from ecu_emulator.config import DEFAULT
from ecu_emulator.report.metrics import Trace
from ecu_emulator.scenario import BUILTIN
from plant_sim.disturbance import Disturbances, Sine
from plant_sim.plant import Plant

pytestmark = pytest.mark.usefixtures("need_host")


@pytest.fixture
def need_host() -> None:
    host_firmware()  # fails under CI=true, skips with the reason elsewhere


CASES: dict[str, tuple[str, float | None, dict[str, Any]]] = {
    # name: (scenario, the plant's stroke in m (None: the scenario's), BusOptions)
    "clean": ("step", None, {}),
    "compound": ("compound", None, {}),  # force and jerk profiles, in C
    "plant_faults": ("step", None, {"plant_rx_faults": {"loss": 0.3, "duplicate": 0.1, "reorder": 0.1}}),
    "corrupt": ("step", None, {"plant_rx_faults": {"corrupt": 0.1}}),
    "failsafe": ("compound", None, {"plant_rx_faults": {"busoff_window_s": (0.1, 0.15)}}),
    "late_valve": ("step", None, {"latency_us": {"ValveCommand": 1300}}),
    "ideal": ("step", None, {"timing": "ideal"}),
    # the step's piston passes 10.8 mm at about 70 ms: the run stops there
    "diverging": ("step", 0.0108, {}),
}


def _run(case: str, tmp: Path) -> tuple[bytes, Trace, dict[str, Any], dict[str, Any], tuple[Any, ...], list[int]]:
    """The run's bus log, trace, metrics and figures, the plant node's state at its end, and
    how many commands its C path took (one count per path made)."""
    scenario, stroke, kw = CASES[case]
    nodes: list[plant_node.PlantNode] = []
    taken: list[int] = []
    init, command = plant_node.PlantNode.__init__, plant_node_c.PlantCPath.command

    def recording_init(self: plant_node.PlantNode, *a: Any, **k: Any) -> None:
        init(self, *a, **k)
        nodes.append(self)
        if self._c is not None:
            taken.append(0)

    def counting_command(self: plant_node_c.PlantCPath, *a: Any) -> Any:
        r = command(self, *a)
        taken[-1] += r is not None
        return r

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(plant_node.PlantNode, "__init__", recording_init)
        mp.setattr(plant_node_c.PlantCPath, "command", counting_command)
        sc = dataclasses.replace(BUILTIN[scenario], duration=0.3)
        if stroke is not None:
            sc = dataclasses.replace(sc, plant=dataclasses.replace(sc.plant, x_stroke=stroke))
        r = run_over_bus(sc, DEFAULT, backend="sil", opts=BusOptions(log_dir=tmp, **kw))
    (node,) = nodes
    assert isinstance(node.codec, CPlantCodec)
    e2e = node.codec._valve_rx
    state = (
        tuple(node.plant.s),
        node.plant.t,
        node.plant.start_rate,
        node.t_us,
        node.u,
        node.sample_rate,
        node.actuation_delays_us,
        (e2e.last_valid_counter, e2e.lost_data, e2e.status),
    )
    metrics = {k: v for k, v in r.metrics.items() if k not in ("wall_s", "rtf")}
    extra = {k: v for k, v in r.extra.items() if k != "log"} | {"diverged": r.diverged}
    return (tmp / "bus.log").read_bytes(), r.trace, metrics, extra, state, taken


@pytest.mark.parametrize("case", sorted(CASES))
def test_the_c_path_gives_the_python_nodes_run(case: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(plant_node_c.ENV, "py")
    log_py, tr_py, m_py, x_py, st_py, taken_py = _run(case, tmp_path / "py")
    monkeypatch.setenv(plant_node_c.ENV, "auto")
    log_c, tr_c, m_c, x_c, st_c, taken = _run(case, tmp_path / "c")
    assert taken_py == []
    assert log_c == log_py
    for col in Trace.COLUMNS:
        np.testing.assert_array_equal(getattr(tr_c, col), getattr(tr_py, col), err_msg=col)
    assert json.dumps(m_c, sort_keys=True, default=str) == json.dumps(m_py, sort_keys=True, default=str)
    assert json.dumps(x_c, sort_keys=True, default=str) == json.dumps(x_py, sort_keys=True, default=str)
    assert st_c == st_py
    # the C path took every applied command but the first and those after a gap, a duplicate or
    # a reordering (their counter is not the one expected) or at the instant of the last advance
    # (which has nothing to integrate)
    frames = x_c["frames"]
    applied = frames["plant_rx"] - frames["rejected"]
    assert len(taken) == 1 and taken[0] <= applied
    if case == "ideal":  # every command arrives at its sample's instant: no advance, the Python path
        assert taken[0] == 0
    else:
        assert taken[0] >= applied // 2, (taken, applied)
    if case == "diverging":
        assert x_c["diverged"] is not None and "stroke" in x_c["diverged"]


def test_the_c_path_applies_only_to_the_c_plant_and_codec_with_profiles_in_c() -> None:
    fw = host_c.load()
    assert fw is not None
    p = BUILTIN["compound"].plant
    dist = BUILTIN["compound"].build_disturbances()
    assert plant_node_c.plant_c_path(CPlant(fw, p, dist), CPlantCodec(fw)) is not None
    assert plant_node_c.plant_c_path(Plant(p, dist), CPlantCodec(fw)) is None
    assert plant_node_c.plant_c_path(CPlant(fw, p, dist), PyPlantCodec()) is None

    class Doubled(Sine):  # a subclass may override value: evaluated in Python, so not in C
        pass

    odd = Disturbances(force=Doubled(100.0, 2.0))
    assert plant_node_c.plant_c_path(CPlant(fw, p, odd), CPlantCodec(fw)) is None


def test_a_bad_aseha_plant_node_is_one_line_from_the_cli(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from ecu_emulator.cli import main

    monkeypatch.setenv(plant_node_c.ENV, "fast")
    rc = main(["run", "--duration", "0.05", "--backend", "sil"])
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert rc == 2 and len(err) == 1 and plant_node_c.ENV in err[0], err
