"""The closed loop over the CAN bus in deterministic virtual time (python-can virtual interface)."""

from __future__ import annotations

import copy
import dataclasses
import subprocess
import sys
from pathlib import Path

import can
import numpy as np
import pytest

from ecu_emulator.bench.no_bus import run_closed_loop
from ecu_emulator.bench.over_bus import BusOptions, run_over_bus
from ecu_emulator.bench.replay import replay
from ecu_emulator.canbus import codec
from ecu_emulator.canbus.vtime import BusUnavailableError, CanMedium, Scheduler, WireMessage, open_bus
from ecu_emulator.cli import main
from ecu_emulator.config import DEFAULT
from ecu_emulator.scenario import BUILTIN

Q_X = codec.resolution(codec.PLANT_SENSORS, "x_L")  # 0.2 um
SHORT = dataclasses.replace(BUILTIN["step"], duration=1.5)


@pytest.mark.parametrize("scenario", ["step", "compound"])
@pytest.mark.parametrize("timing", ["exact", "ideal"])
def test_loop_over_bus_keeps_the_barrier(scenario: str, timing: str) -> None:
    r = run_over_bus(BUILTIN[scenario], DEFAULT, opts=BusOptions(timing=timing))
    m = r.metrics
    assert r.diverged is None
    assert m["violations"] == 0 and m["barrier_clamps"] == 0
    f = r.extra["frames"]
    assert f["plant_tx"] == 6000 or f["plant_tx"] == 10000
    assert f["rejected"] == 0 and f["lost"] == 0
    assert f["ecu_rx"] >= f["plant_tx"] - 1 and f["plant_rx"] >= f["plant_tx"] - 1


@pytest.mark.parametrize("scenario", ["step", "compound"])
def test_bus_vs_no_bus_differ_by_quantization_only(scenario: str) -> None:
    """With zero transmission time the bus adds only the DBC's quantization (x_L 0.2 um, P 6.4 kPa,
    u 1 nA): the echo measures a zero delay, so the compensation predicts nothing and the bus run
    is bit for bit the run without compensation. The quantization itself is no longer negligible:
    12-bit pressures jitter gamma_u through sqrt(P_r) of the ~1 MPa rod side (relative 3e-4), which
    the loop turns into um of xi1 (dbc/README.md gives the measured cost), so RMSE(xi1) is held to
    the acceptance factor of a compensated bus run (1.5x the bus-free run), std(u) to 1e-3."""
    a = run_closed_loop(BUILTIN[scenario], DEFAULT)
    b = run_over_bus(BUILTIN[scenario], DEFAULT, opts=BusOptions(timing="ideal"))
    off = dataclasses.replace(DEFAULT, ecu=dataclasses.replace(DEFAULT.ecu, delay_comp=False))
    c = run_over_bus(BUILTIN[scenario], off, opts=BusOptions(timing="ideal"))
    assert b.extra["delay_us"]["predicted"]["max"] == 0.0 == b.extra["delay_us"]["actuation"]["max"]
    assert np.array_equal(b.trace.u, c.trace.u) and np.array_equal(b.trace.xi1, c.trace.xi1)
    # the issue's own acceptance factor for a bus run (measured: +15 % step, +25 % compound)
    assert b.metrics["rmse_xi1_m"] <= 1.5 * a.metrics["rmse_xi1_m"]
    assert b.metrics["std_u_A"] == pytest.approx(a.metrics["std_u_A"], rel=1e-3)


def test_real_transmission_delay_excites_the_hydraulic_mode() -> None:
    """docs/reconstruction.md, section 4: ~0.5 ms of uncompensated sampling-to-actuation delay makes
    the loop oscillate at the lightly damped hydraulic mode, with errors far above the ideal bus,
    inside the barrier (docs/delay-compensation.md: what the compensation does about it)."""
    off = dataclasses.replace(DEFAULT, ecu=dataclasses.replace(DEFAULT.ecu, delay_comp=False))
    ideal = run_over_bus(BUILTIN["step"], off, opts=BusOptions(timing="ideal")).metrics
    exact = run_over_bus(BUILTIN["step"], off, opts=BusOptions(timing="exact")).metrics
    assert exact["rmse_xi1_m"] > 10 * ideal["rmse_xi1_m"]
    assert exact["hf_frac"] > 0.5 > ideal["hf_frac"]
    assert exact["violations"] == 0


@pytest.mark.parametrize("fmt", ["log", "asc", "blf"])
def test_same_seed_same_log_bytes_and_readable(fmt: str, tmp_path: Path) -> None:
    sc = dataclasses.replace(BUILTIN["compound"], duration=0.3)
    paths = []
    for i in range(2):
        r = run_over_bus(sc, DEFAULT, opts=BusOptions(log_dir=tmp_path / str(i), log_format=fmt))
        paths.append(Path(r.extra["log"]))
    assert paths[0].read_bytes() == paths[1].read_bytes()
    other = run_over_bus(
        dataclasses.replace(sc, seed=5), DEFAULT, opts=BusOptions(log_dir=tmp_path / "o", log_format=fmt)
    )
    assert Path(other.extra["log"]).read_bytes() != paths[0].read_bytes()
    msgs = list(can.LogReader(str(paths[0])))
    assert len(msgs) == r.metrics["sim_s"] * 1000 * 2 + 2 * 30 - 1 or len(msgs) > 500
    ids = {m.arbitration_id for m in msgs}
    assert {0x110, 0x100, 0x300, 0x301} <= ids
    rx = codec.Receiver()
    assert all(rx.decode(m.arbitration_id, bytes(m.data)).accepted for m in msgs)
    assert msgs[1].timestamp > msgs[0].timestamp > 0.0


def test_log_decodable_by_cantools_cli(tmp_path: Path) -> None:
    r = run_over_bus(dataclasses.replace(SHORT, duration=0.05), DEFAULT, opts=BusOptions(log_dir=tmp_path))
    log = Path(r.extra["log"]).read_text()
    out = subprocess.run(
        [sys.executable, "-m", "cantools", "decode", str(codec.DBC_PATH)],
        input=log,
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert out.count("PlantSensors(") >= 49 and out.count("ValveCommand(") >= 49
    assert "x_L:" in out and "u:" in out


def test_replay_reproduces_every_command(tmp_path: Path) -> None:
    sc = dataclasses.replace(BUILTIN["step"], duration=1.2)
    r = run_over_bus(sc, DEFAULT, opts=BusOptions(log_dir=tmp_path, log_format="blf"))
    rr = replay(Path(r.extra["log"]), BUILTIN["step"], DEFAULT, "PABESO", "DBLF-CFBC", "mil")
    assert rr.ok and rr.compared >= 1190 and rr.max_abs_du_A == 0.0
    # a different controller does not reproduce the recording
    bad = replay(Path(r.extra["log"]), BUILTIN["step"], DEFAULT, "PABESO", "FBLF", "mil")
    assert not bad.ok and bad.max_abs_du_A > 0.0


@pytest.mark.parametrize("timing", ["worst", "ideal"])
def test_replay_reproduces_recordings_of_every_medium_timing(timing: str, tmp_path: Path) -> None:
    """The ECU's time base is the plant's sample slots (alive counter + arrival), not a frame's
    start of frame: a recording made with worst-case stuffing or none is reproduced command for
    command, whatever frame time the replay assumes."""
    sc = dataclasses.replace(BUILTIN["step"], duration=0.4)
    r = run_over_bus(sc, DEFAULT, opts=BusOptions(timing=timing, log_dir=tmp_path))
    log = Path(r.extra["log"])
    for assumed in (timing, "exact"):
        rr = replay(log, BUILTIN["step"], DEFAULT, "PABESO", "DBLF-CFBC", "mil", timing=assumed)
        assert rr.ok and rr.compared >= 390 and rr.replayed_commands == rr.recorded_commands


def test_arbitration_and_bit_timing() -> None:
    """Two frames queued at once: the lower id goes first, each takes its stuffed length at 500 kbit/s."""
    sched = Scheduler()
    med = CanMedium(sched, channel="arb-test")
    got: list[tuple[int, int, int]] = []
    med.attach("A", lambda t, m, sof: None)
    med.attach("B", lambda t, m, sof: got.append((t, m.arbitration_id, sof)))
    hi, lo = bytes(range(8)), bytes(8)
    sched.at(10, lambda t: (med.transmit("A", 0x300, hi), med.transmit("A", 0x100, lo)))
    sched.run_until(2000)
    med.shutdown()
    d1 = codec.frame_bits(0x100, lo) * 2  # us at 500 kbit/s
    d2 = codec.frame_bits(0x300, hi) * 2
    assert got == [(10 + d1, 0x100, 10), (10 + d1 + d2, 0x300, 10 + d1)]


@pytest.mark.parametrize("data", [b"", bytes(range(8)), b"\xff\x00\x10"])
def test_wire_message_copies_as_python_can_copies(data: bytes) -> None:
    """The medium's message deep-copies (what the virtual bus does for each receiver) to a plain
    can.Message equal to python-can's own copy, field for field, with a data buffer of its own."""
    fields = dict(timestamp=1.25e-3, arbitration_id=0x110, is_extended_id=False, channel="bench", data=data)
    mine, theirs = copy.deepcopy(WireMessage(**fields)), copy.deepcopy(can.Message(**fields))
    assert type(mine) is can.Message
    assert {k: getattr(mine, k) for k in can.Message.__slots__ if not k.startswith("_")} == {
        k: getattr(theirs, k) for k in can.Message.__slots__ if not k.startswith("_")
    }
    original = WireMessage(**fields)
    assert copy.deepcopy(original).data is not original.data


def test_after_instant_runs_once_nothing_else_is_due_at_its_instant() -> None:
    """The medium's arbitration without the heap: it runs after every event due at its instant,
    also those queued there after it was requested, and before anything later."""
    sched = Scheduler()
    ran: list[tuple[int, str]] = []

    def first(t: int) -> None:
        ran.append((t, "first"))
        sched.after_instant(lambda t: ran.append((t, "after")))
        sched.at(t, lambda t: ran.append((t, "queued at the same instant later")), 0)
        with pytest.raises(RuntimeError, match="already pending"):
            sched.after_instant(lambda t: None)

    sched.at(20, first)
    sched.at(20, lambda t: ran.append((t, "task at the instant")))
    sched.at(21, lambda t: ran.append((t, "next instant")), 0)
    sched.run_until(100)
    assert ran == [
        (20, "first"),
        (20, "queued at the same instant later"),
        (20, "task at the instant"),
        (20, "after"),
        (21, "next instant"),
    ]


def test_reserved_key_orders_an_event_as_if_queued_when_reserved() -> None:
    """Events at one time and priority run in insertion order; an event queued with a key
    reserved earlier takes the place of an event queued at the reservation."""
    sched = Scheduler()
    ran: list[str] = []
    key = sched.reserve()
    sched.at(50, lambda t: ran.append("queued after the reservation"))
    sched.at_reserved(50, lambda t: ran.append("reserved first"), 2, key)
    sched.at(50, lambda t: ran.append("queued last"))
    sched.run_until(100)
    assert ran == ["reserved first", "queued after the reservation", "queued last"]
    with pytest.raises(ValueError, match="in the past"):
        sched.at_reserved(10, lambda t: None, 2, sched.reserve())


@pytest.mark.parametrize("backend", ["mil", "sil"])
def test_bad_frames_are_rejected_counted_and_never_applied(backend: str) -> None:
    """Feed the plant node corrupted ValveCommands and the ECU node corrupted PlantSensors; the
    ECU's checks are the Python reference (MIL) or the firmware's ecu_can.c (SIL)."""
    from ecu_emulator.bench.ecu_node import EcuNode
    from ecu_emulator.bench.plant_node import PlantNode
    from ecu_emulator.ecu.factory import make_can_layer, make_ecu
    from plant_sim.plant import Plant, equilibrium_state
    from plant_sim.sensors import Sensors

    sched = Scheduler()
    med = CanMedium(sched, channel="fault-test")
    plant = Plant(SHORT.plant)
    s0 = equilibrium_state(SHORT.plant, 0.0, 0.0)
    plant.set_state(s0)
    pn = PlantNode(sched, med, plant, Sensors(SHORT.sensors), u0=1e-3, period_us=10**9)
    vid = codec.message(codec.VALVE_COMMAND).frame_id
    good = codec.encode_valve_command(2e-3, 1)
    pn.on_frame(0, can.Message(arbitration_id=vid, data=good), 0)
    assert pn.u == pytest.approx(2e-3)
    bad_crc = bytes([good[0] ^ 1]) + codec.encode_valve_command(5e-3, 2)[1:]
    frozen = codec.encode_valve_command(5e-3, 1)
    skipped = codec.encode_valve_command(5e-3, 9)
    for data, fid in ((bad_crc, vid), (frozen, vid), (skipped, vid), (good[:7], vid), (good, 0x555)):
        pn.on_frame(0, can.Message(arbitration_id=fid, data=data), 0)
        assert pn.u == pytest.approx(2e-3), "a rejected command must never be applied"
    rej = pn.counters.rejected_by
    assert pn.counters.rejected == 5
    assert rej[codec.RxStatus.CRC_ERROR] == 1 and rej[codec.RxStatus.REPEATED] == 1
    assert rej[codec.RxStatus.WRONG_SEQUENCE] == 1 and rej[codec.RxStatus.WRONG_DLC] == 1
    assert rej[codec.RxStatus.UNKNOWN_ID] == 1
    # the ECU node: the mailbox keeps the last good sample
    from ecu_emulator.bench.common import reference

    algo = make_ecu(backend, DEFAULT, "PABESO", "DBLF-CFBC")
    en = EcuNode(sched, med, algo, lambda t: reference(SHORT, t), can_layer=make_can_layer(backend))
    sid = codec.message(codec.PLANT_SENSORS).frame_id
    ok = codec.encode_plant_sensors(0.01, 3e6, 1e6, 1)
    en.on_frame(0, can.Message(arbitration_id=sid, data=ok), 0)
    assert en.mailbox is not None and en.mailbox.meas.x_L == pytest.approx(0.01)
    out_of_range = codec.encode_plant_sensors(-0.104, 3e6, 1e6, 9)  # in sequence after the resync on 8
    crc = bytes([ok[0] ^ 0x80]) + codec.encode_plant_sensors(0.02, 3e6, 1e6, 3)[1:]
    for data in (
        crc,
        codec.encode_plant_sensors(0.02, 3e6, 1e6, 1),
        codec.encode_plant_sensors(0.02, 3e6, 1e6, 8),
        ok[:5],
        out_of_range,
    ):
        en.on_frame(0, can.Message(arbitration_id=sid, data=data), 0)
        assert en.mailbox.meas.x_L == pytest.approx(0.01)
    c = en.counters
    assert (c.crc_error, c.counter_errors, c.wrong_dlc, c.range) == (1, 2, 1, 1)
    assert c.rejected == 5
    med.shutdown()


def test_missing_vcan0_says_how_to_create_it() -> None:
    try:
        bus = open_bus("socketcan", "vcan-aseha-missing")
    except BusUnavailableError as exc:
        assert "ip link add dev vcan-aseha-missing type vcan" in str(exc)
    else:  # pragma: no cover - a machine with that interface
        bus.shutdown()
        pytest.skip("this machine has the interface")


def test_cli_run_over_bus_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import json

    assert main(["run", "--duration", "0.3", "--json", "--out", str(tmp_path), "--log-format", "asc"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert set(d["frames"]) == {"plant_tx", "ecu_rx", "ecu_tx", "plant_rx", "rejected", "lost"}
    assert 40.0 < d["bus_load_pct"] <= 60.0 and d["log"].endswith("bus.asc") and Path(d["log"]).is_file()
    assert main(["replay", d["log"]]) == 0
    assert "identical frames" in capsys.readouterr().out
    assert main(["run", "--bus", "socketcan", "--channel", "vcan-aseha-missing", "--duration", "0.1"]) == 2
    assert "ip link add" in capsys.readouterr().err
