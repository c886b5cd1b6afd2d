"""The scenario's [[fault]] tables (parsing, the receiving node and ids each lands on, one-line
errors naming the bad field), the valve's command resolution, and the other nodes on the bus:
foreign traffic and a babbling idiot cost bus time, delay the bench's frames, and every one of
their frames is counted and refused by the plant and the ECU, never taken for a bench frame.
Runs are MIL and short (0.3-0.6 s)."""

from __future__ import annotations

import dataclasses
import random
import tomllib
from pathlib import Path
from typing import Any

import pytest

from ecu_emulator.bench.fault_plan import plan_faults
from ecu_emulator.bench.over_bus import BusOptions, run_over_bus
from ecu_emulator.canbus import codec
from ecu_emulator.canbus.faults import Babble, BusOff, FaultPipeline, ForeignTraffic, Latency, Loss
from ecu_emulator.cli import main
from ecu_emulator.config import DEFAULT
from ecu_emulator.scenario import Scenario, ScenarioError, load_scenario, scenario_from_dict

SENSORS = codec.message(codec.PLANT_SENSORS).frame_id
VALVE = codec.message(codec.VALVE_COMMAND).frame_id


def _scenario(text: str, duration: float = 0.5) -> Scenario:
    sc = scenario_from_dict(tomllib.loads(text))
    return dataclasses.replace(sc, duration=duration)


def test_fault_tables_land_on_their_receiver_and_ids() -> None:
    sc = _scenario(
        """
        [[fault]]
        kind = "loss"
        stream = "PlantSensors"
        p = 0.1
        window = [1.0, 2.0]
        [[fault]]
        kind = "latency"
        stream = "ValveCommand"
        ms = 2.0
        [[fault]]
        kind = "busoff"
        stream = "PLANT"
        window = [0.2, 0.3]
        [[fault]]
        kind = "foreign"
        load = 0.1
        """
    )
    plan = plan_faults(sc.faults)
    ecu, plant = plan.rx["ECU"], plan.rx["PLANT"]
    loss = next(m for m in ecu if isinstance(m, Loss))
    assert loss.p == 0.1 and loss.scope.ids == {SENSORS} and loss.scope.window_us == (1_000_000, 2_000_000)
    lat = next(m for m in plant if isinstance(m, Latency))
    assert lat.fixed_us == 2000.0 and lat.scope.ids == {VALVE}
    # the plant off the bus: it hears nothing, and the ECU hears none of its PlantSensors
    off_plant = next(m for m in plant if isinstance(m, BusOff))
    off_ecu = next(m for m in ecu if isinstance(m, BusOff))
    assert off_plant.scope.ids is None and off_ecu.scope.ids == {SENSORS}
    assert off_plant.scope.window_us == off_ecu.scope.window_us == (200_000, 300_000)
    assert [type(m) for m in plan.sources] == [ForeignTraffic]


BAD_TABLES: list[tuple[str, str]] = [
    ('kind = "loss"\nstream = "PlantSensors"\np = 0.1\npp = 1', "'pp'"),
    ('kind = "lossy"\nstream = "PlantSensors"\np = 0.1', "fault[0].kind"),
    ('kind = "loss"\nstream = "PlantSensors"\np = 1.5', "fault[0].p"),
    ('kind = "loss"\np = 0.1', "fault[0].stream"),
    ('kind = "loss"\nstream = "PlantSensors"', "fault[0].p: missing"),
    ('kind = "foreign"\nstream = "ECU"\nload = 0.1', "fault[0].stream"),
    ('kind = "busoff"\nstream = "ECU"', "fault[0].window"),
    ('kind = "loss"\nstream = "PlantSensors"\np = 0.1\nwindow = [2.0, 1.0]', "fault[0].window"),
    ('kind = "corruption"\nstream = "PlantSensors"\np = 0.1\nbits = 4', "fault[0].bits"),
    ('kind = "jitter"\nstream = "PlantSensors"\nms = 1.0', "fault[0]: jitter needs"),
    ('kind = "babble"\nhz = 100\nid = 2048', "fault[0].id"),
    ('kind = "loss"\nstream = "PlantSensor"\np = 0.1', "fault[0].stream: 'PlantSensor'"),
    ('kind = "loss"\nstream = "EcuStatus1"\np = 0.1', "no receiver on the bench"),
    ('kind = "burst_loss"\nstream = "ECU"\np_gb = 0.1\np_bg = 0', "fault[0].p_bg"),
]


@pytest.mark.parametrize(("table", "names"), BAD_TABLES)
def test_a_bad_fault_table_is_one_line_naming_it(
    table: str, names: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "bad.toml"
    path.write_text("duration = 0.2\n[[fault]]\n" + table + "\n")
    with pytest.raises(ScenarioError, match="fault") as exc:
        plan_faults(load_scenario(str(path)).faults)
    assert names in str(exc.value)
    for cmd in (["run", "--backend", "mil", "--json"], ["sweep", "--dask", "serial", "--out", str(tmp_path / "o")]):
        assert main([*cmd, "--scenario", str(path)]) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("aseha: error:") and names in err and "\n" not in err
    assert not (tmp_path / "o" / "points.jsonl").exists()  # nothing ran


def test_the_valve_applies_the_command_resolution() -> None:
    q = 50e-6  # A: coarse against the few-mA commands of the step case
    sc = dataclasses.replace(load_scenario("step"), duration=0.3, command_resolution=q)
    r = run_over_bus(sc, DEFAULT, backend="mil")
    u = r.trace.u[1:]  # the current the plant applied at each sampling instant
    assert max(abs(x - round(x / q) * q) for x in u) < 1e-12
    assert len({round(x / q) for x in u}) > 3  # it still moves
    with pytest.raises(ScenarioError, match=r"valve\.command_resolution"):
        scenario_from_dict({"valve": {"command_resolution": -1.0}})


def _load_run(extra: str, duration: float = 0.5, seed: int = 3) -> dict[str, Any]:
    sc = _scenario(f'seed = {seed}\n[[disturbance]]\nkind = "step"\namplitude = 10.0\nt_on = 0.1\n' + extra, duration)
    r = run_over_bus(sc, DEFAULT, backend="mil")
    assert r.diverged is None
    return {"metrics": r.metrics, **r.extra}


def test_foreign_traffic_costs_bus_time_and_is_refused_by_both_nodes() -> None:
    base = _load_run("")
    load = 0.2
    got = _load_run(f'[[fault]]\nkind = "foreign"\nload = {load}\n')
    f = got["foreign"]
    # the foreign node put its load on the bus: the measured load rises by it (exponential gaps over
    # ~600 frames: the rate's sampling error is ~4 %; the bench already loads the bus to ~51 %, so a
    # few foreign frames find the node's three mailboxes full and are dropped)
    assert got["bus_load_pct"] - base["bus_load_pct"] == pytest.approx(100 * load, rel=0.15)
    assert f["sent"] > 400 and f["dropped"] <= 0.05 * f["generated"]
    assert got["bus_max_wait_us"] > base["bus_max_wait_us"]  # the bench's frames waited for foreign ones
    # every foreign frame reached both nodes and was refused as an unknown id, nothing else
    assert got["ecu_rx_faults"] == {"rx_unknown_id": f["sent"]}
    fr = got["frames"]
    assert fr["plant_rx"] - base["frames"]["plant_rx"] == f["sent"]
    assert fr["rejected"] == 2 * f["sent"] and fr["lost"] == 0
    assert got["metrics"]["violations"] == 0


def test_a_babbling_idiot_starves_the_bench_for_its_window_only() -> None:
    t0, t1, seed = 0.2, 0.3, 3
    got = _load_run(f'[[fault]]\nkind = "babble"\nhz = 1e5\nid = 0\nwindow = [{t0}, {t1}]\n', 0.6, seed)
    f = got["foreign"]
    # asked for far more than the bus carries, it sends back to back for the window (its frame
    # time from its seeded payload), plus at most its three mailboxes after; the rest is dropped
    payload = bytes(FaultPipeline([Babble(1e5, 0)], seed + 2).foreign(0, 1)[0][1].data)
    frame_us = codec.frame_bits(0, payload) * 1_000_000 // codec.BITRATE
    back_to_back = (t1 - t0) * 1e6 / frame_us
    assert back_to_back - 1 <= f["sent"] <= back_to_back + 3
    assert f["dropped"] > 0
    assert got["bus_max_wait_us"] >= 0.95 * (t1 - t0) * 1e6
    modes = got["modes"]
    assert modes["time_s"]["FAULT"] > 0  # no sample for 100 ms: the ECU safe-states ...
    assert modes["transitions"][-1][2] == "RUN"  # ... and recovers after the window
    assert got["ecu_rx_faults"]["rx_unknown_id"] == f["sent"]


@pytest.mark.parametrize("name", [codec.PLANT_SENSORS, codec.VALVE_COMMAND])
def test_a_babbler_on_a_bench_id_is_never_taken_for_the_bench(name: str) -> None:
    """A babbling idiot sending a bench id: its fixed payload fails the E2E CRC (checked below for
    this seed), so every one of its frames must be refused by the node that receives that id."""
    fid = codec.message(name).frame_id
    seed = 3
    pipe = FaultPipeline([Babble(1000.0, fid)], seed + 2)  # the foreign node's pipeline and seed
    payload = bytes(pipe.foreign(0, 1)[0][1].data)
    assert codec.compute_crc(name, payload) != payload[0]
    got = _load_run(f'[[fault]]\nkind = "babble"\nhz = 1000\nid = {fid}\nwindow = [0.1, 0.4]\n', seed=seed)
    sent = got["foreign"]["sent"]
    assert sent == pytest.approx(300, abs=2)
    if name == codec.PLANT_SENSORS:
        assert got["ecu_rx_faults"].get("rx_crc_errors", 0) == sent
    else:
        assert got["frames"]["rejected"] - got["ecu_rx_faults"].get("rx_unknown_id", 0) == sent
    assert got["metrics"]["violations"] == 0


KINDS: list[str] = [
    "latency",
    "jitter",
    "loss",
    "burst_loss",
    "corruption",
    "duplicate",
    "reorder",
    "frozen_counter",
    "skipped_counter",
    "busoff",
    "foreign",
    "babble",
]


def _random_table(rng: random.Random) -> str:
    kind = rng.choice(KINDS)
    lines = [f'kind = "{kind}"']
    if kind not in ("foreign", "babble"):
        stream = rng.choice(["PlantSensors", "ValveCommand", "ECU", "PLANT"])
        lines.append(f'stream = "{stream}"')
    t0 = rng.uniform(0.0, 0.3)
    if kind == "busoff" or rng.random() < 0.5:
        lines.append(f"window = [{t0:.3f}, {t0 + rng.uniform(0.001, 0.3):.3f}]")
    p = rng.choice([0.01, 0.3, 1.0])
    params = {
        "latency": f"ms = {rng.uniform(0, 8):.2f}",
        "jitter": f"sigma_ms = {rng.uniform(0, 3):.2f}",
        "loss": f"p = {p}",
        "burst_loss": f"p_gb = {p}\np_bg = {rng.choice([0.05, 0.5, 1.0])}",
        "corruption": f"p = {p}\nbits = {rng.randint(1, 3)}",
        "duplicate": f"p = {p}",
        "reorder": f"p = {p}\nmax_ms = {rng.uniform(0, 20):.1f}",
        "frozen_counter": f"p = {p}\nrecrc = {rng.choice(['true', 'false'])}",
        "skipped_counter": f"p = {p}\nmax_skip = {rng.randint(2, 15)}\nrecrc = {rng.choice(['true', 'false'])}",
        "busoff": "",
        "foreign": f"load = {rng.choice([0.05, 0.5, 1.0])}",
        "babble": f"hz = {rng.choice([10, 3000, 1e5])}\nid = {rng.choice([0, 0x100, 0x110, 0x7FF])}",
    }
    return "\n".join(["[[fault]]", *lines, params[kind]]) + "\n"


@pytest.mark.parametrize("case", range(6))
def test_random_fault_combinations_crash_no_node(case: int) -> None:
    """Three random [[fault]] tables at a time (any kind, stream, window, extreme rates): the run
    ends without an exception and the ECU's commands stay within its current limit."""
    rng = random.Random(f"fault-combination-{case}")
    text = "".join(_random_table(rng) for _ in range(3))
    sc = _scenario(f"seed = {case}\n" + text, duration=0.3)
    r = run_over_bus(sc, DEFAULT, backend="mil", opts=BusOptions())
    u = [x for x in r.trace.u if x == x]
    assert u and max(abs(x) for x in u) <= DEFAULT.controller.u_max + 1e-12, text
