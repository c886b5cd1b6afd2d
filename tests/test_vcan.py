"""The bench on a real SocketCAN interface (vcan0), checked by can-utils as independent peers.

Marked ``vcan`` and deselected by default (pyproject addopts); ``make test-vcan`` runs them where
vcan0 exists: on this machine's kernel (no CONFIG_CAN) that is inside the small VM of tools/vm/.
Without vcan0 they skip with the reason, except under CI=true or inside that VM (ASEHA_IN_VM=1),
where they fail. can-utils 2020.11 (Debian 12) is what CI installs.

1. The bench over vcan0 (``run_over_bus`` with the socketcan interface, as ``aseha run --bus
   socketcan`` calls it) completes, holds the barrier, and its frame counters agree with its own
   bus log; the same run on the python-can ``virtual`` bus gives the same bus log byte for byte
   (the transport changes nothing); ``aseha run --bus socketcan --channel vcan0`` gives the same.
2. ``candump -L vcan0`` running beside it records every frame, in order; each one decodes with
   the DBC (cantools) and passes the E2E checks in sequence.
3. The bench's ``.log`` (the writer of ``--out DIR --log-format log``) is accepted by can-utils:
   ``canplayer`` puts the same frames back on vcan0 (candump gets them), ``log2asc`` converts
   them all.
4. Frames injected with ``cansend``: a PlantSensors frame with a bad CRC and one with a repeated
   (stale) alive counter are rejected and counted by the ECU's receive layer, firmware (SIL) and
   Python reference (MIL) alike; a valid frame after them is accepted again.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import can
import cantools
import pytest
from conftest import missing, require_tool

ROOT = Path(__file__).resolve().parents[1]
DBC = ROOT / "dbc" / "aseha.dbc"
IFACE = "vcan0"
DURATION_S = 0.3
MARKER_ID = 0x7FF  # not in the DBC: brackets what a candump recorded
SENSORS_ID = 0x110
VALVE_ID = 0x100
STATUS_IDS = (0x300, 0x301)
GUEST_TIMEOUT_S = 900  # a process in the TCG guest runs about 15-30x slower than on the host

pytestmark = pytest.mark.vcan

Frame = tuple[int, bytes]  # (arbitration id, data): what is compared between recordings


# --------------------------------------------------------------------------------------------
# Tool policy: skip on a developer machine, fail under CI=true or inside the VM
# --------------------------------------------------------------------------------------------
def _tool(name: str) -> str:
    return require_tool(name)


@pytest.fixture(scope="module", autouse=True)
def _vcan0() -> None:
    if not Path(f"/sys/class/net/{IFACE}").exists():
        missing(
            f"no {IFACE} here: run `make test-vcan` (boots a VM with SocketCAN when this kernel has no CAN) "
            f"or create it with `sudo tools/vcan-up.sh`"
        )
    if not int(Path(f"/sys/class/net/{IFACE}/flags").read_text(), 16) & 0x1:  # IFF_UP
        missing(f"{IFACE} is down: sudo tools/vcan-up.sh")


# --------------------------------------------------------------------------------------------
# candump as an independent recorder
# --------------------------------------------------------------------------------------------
def _cansend(frame_id: int, data: bytes) -> None:
    subprocess.run([_tool("cansend"), IFACE, f"{frame_id:03X}#{data.hex().upper()}"], check=True, timeout=60)


def _read_log(path: Path) -> list[can.Message]:
    return list(can.CanutilsLogReader(str(path)))


def _frames(msgs: list[can.Message]) -> list[Frame]:
    return [(m.arbitration_id, bytes(m.data)) for m in msgs]


class Candump:
    """``candump -L vcan0`` into a file. Started and stopped with a marker frame each, so that it
    is known to be listening before the first frame of interest and to have written the last."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._out = path.open("wb")
        self.proc = subprocess.Popen([_tool("candump"), "-L", IFACE], stdout=self._out, stderr=subprocess.PIPE)
        self._wait_for(bytes([0x01]))

    def _wait_for(self, tag: bytes) -> None:
        """Send MARKER_ID#tag until candump has written it (the first few may precede its bind)."""
        needle = f"{MARKER_ID:03X}#{tag.hex().upper()}".encode()
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            _cansend(MARKER_ID, tag)
            for _ in range(20):
                if needle in self.path.read_bytes():
                    return
                if self.proc.poll() is not None:
                    err = self.proc.stderr.read().decode() if self.proc.stderr else ""
                    pytest.fail(f"candump exited with status {self.proc.returncode}: {err.strip()}")
                time.sleep(0.1)
        pytest.fail(f"candump did not record the marker frame {needle.decode()} within 120 s")

    def stop(self) -> list[can.Message]:
        """The frames recorded between the two markers (markers excluded)."""
        self._wait_for(bytes([0x02]))
        self.proc.send_signal(signal.SIGINT)
        try:
            self.proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self._out.close()
        return [m for m in _read_log(self.path) if m.arbitration_id != MARKER_ID]


# --------------------------------------------------------------------------------------------
# One bench run over vcan0, shared by the tests of this module
# --------------------------------------------------------------------------------------------
@dataclass
class BenchRun:
    summary: dict[str, Any]  # the run's metrics, with "bus", "frames" and "diverged"
    log: Path
    log_msgs: list[can.Message]
    dumped: list[can.Message]  # what candump recorded during the run


def _run_in_process(interface: str, log_dir: Path) -> dict[str, Any]:
    """The closed loop of ``aseha run --duration 0.3`` (step scenario, default parameters, SIL)
    over ``interface``:vcan0, with its bus log in ``log_dir`` (what ``--out DIR --log-format log``
    writes, without the trace and plots, which cost over a minute in the guest)."""
    from ecu_emulator.bench.over_bus import BusOptions, run_over_bus
    from ecu_emulator.config import load_params
    from ecu_emulator.scenario import load_scenario

    sc = dataclasses.replace(load_scenario("step"), duration=DURATION_S)
    opts = BusOptions(interface=interface, channel=IFACE, log_dir=log_dir, log_format="log")
    r = run_over_bus(sc, load_params("default"), "PABESO", "DBLF-CFBC", "sil", opts)
    return {
        **r.metrics,
        "bus": r.extra["bus"],
        "frames": r.extra["frames"],
        "diverged": r.diverged,
        "log": r.extra["log"],
    }


@pytest.fixture(scope="module")
def bench(tmp_path_factory: pytest.TempPathFactory) -> BenchRun:
    d = tmp_path_factory.mktemp("bench_vcan")
    dump = Candump(d / "candump.log")
    summary = _run_in_process("socketcan", d / "out")
    dumped = dump.stop()
    log = Path(summary["log"])
    return BenchRun(summary, log, _read_log(log), dumped)


def _count(frames: list[Frame], frame_id: int) -> int:
    return sum(1 for f, _ in frames if f == frame_id)


def _dbc() -> cantools.database.can.Database:
    db = cantools.database.load_file(str(DBC))
    assert isinstance(db, cantools.database.can.Database)
    return db


def _cycle_s(name: str) -> float:
    cycle_ms = _dbc().get_message_by_name(name).cycle_time
    assert cycle_ms, f"{name} has no GenMsgCycleTime in {DBC.name}"
    return float(cycle_ms) * 1e-3


# --------------------------------------------------------------------------------------------
# 1. the bench over vcan0
# --------------------------------------------------------------------------------------------
def test_bench_over_vcan0_completes_within_the_barrier(bench: BenchRun) -> None:
    s = bench.summary
    assert s["bus"] == "socketcan"
    assert s["diverged"] is None
    assert s["violations"] == 0
    assert s["min_margin_m"] > 0.0
    frames = _frames(bench.log_msgs)
    n_sensors, n_valve = _count(frames, SENSORS_ID), _count(frames, VALVE_ID)
    n_ecu = n_valve + sum(_count(frames, i) for i in STATUS_IDS)
    # one sensor frame per PlantSensors cycle; at most the last one still queued at the end
    expected = round(DURATION_S / _cycle_s("PlantSensors"))
    assert expected - 1 <= n_sensors <= expected
    fr = s["frames"]
    assert fr["ecu_rx"] == n_sensors, "every sensor frame on vcan0 reached the ECU"
    assert fr["plant_rx"] == n_valve, "every valve command on vcan0 reached the plant"
    assert 0 <= fr["plant_tx"] - n_sensors <= 1
    assert 0 <= fr["ecu_tx"] - n_ecu <= 3  # a valve command and both status pages may be queued at the end
    assert fr["rejected"] == 0 and fr["lost"] == 0
    # the status pages run at their own DBC cycle
    n_status_expected = n_valve * _cycle_s("ValveCommand") / _cycle_s("EcuStatus1")
    for i in STATUS_IDS:
        assert abs(_count(frames, i) - n_status_expected) <= 1


def test_socketcan_run_matches_the_virtual_bus_byte_for_byte(bench: BenchRun, tmp_path: Path) -> None:
    """The same run on python-can's in-process ``virtual`` bus (same channel name, so the log
    lines can be equal): identical bus log, counters and metrics."""
    virtual = _run_in_process("virtual", tmp_path)
    assert Path(virtual["log"]).read_bytes() == bench.log.read_bytes()
    assert virtual["frames"] == bench.summary["frames"]
    for key in ("rmse_xi1_m", "max_abs_xi1_m", "min_margin_m", "std_u_A", "rmse_e4", "violations"):
        assert virtual[key] == bench.summary[key], key


def _aseha() -> str:
    beside = Path(sys.executable).with_name("aseha")
    return str(beside) if beside.exists() else (shutil.which("aseha") or "aseha")


def test_aseha_cli_runs_over_vcan0(bench: BenchRun) -> None:
    """``aseha run --bus socketcan --channel vcan0`` as a user types it: the same run."""
    cmd = [_aseha(), "run", "--bus", "socketcan", "--channel", IFACE, "--duration", str(DURATION_S), "--json"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=GUEST_TIMEOUT_S)
    assert proc.returncode == 0, f"aseha run over {IFACE} failed ({proc.returncode}): {proc.stderr.strip()}"
    s = json.loads(proc.stdout.strip().splitlines()[-1])
    assert (s["bus"], s["backend"], s["diverged"], s["violations"]) == ("socketcan", "sil", None, 0)
    assert s["frames"] == bench.summary["frames"]
    assert s["rmse_xi1_m"] == bench.summary["rmse_xi1_m"]


# --------------------------------------------------------------------------------------------
# 2. candump beside the bench
# --------------------------------------------------------------------------------------------
def test_candump_records_every_frame_of_the_run(bench: BenchRun) -> None:
    dumped = _frames(bench.dumped)
    assert dumped == _frames(bench.log_msgs), "candump saw exactly the bench's frames, in order"
    fr = bench.summary["frames"]
    assert _count(dumped, SENSORS_ID) == fr["ecu_rx"]
    assert _count(dumped, VALVE_ID) == fr["plant_rx"]
    assert all(m.channel == IFACE for m in bench.dumped)


def test_candump_frames_decode_with_the_dbc_and_pass_e2e(bench: BenchRun) -> None:
    from ecu_emulator.canbus import codec

    db = _dbc()
    rx = codec.Receiver()
    x_max = db.get_message_by_frame_id(SENSORS_ID).get_signal_by_name("x_L").maximum
    assert x_max is not None
    for i, m in enumerate(bench.dumped):
        msg = db.get_message_by_frame_id(m.arbitration_id)
        signals = msg.decode(bytes(m.data), decode_choices=False)
        assert isinstance(signals, dict)
        assert set(signals) == {sig.name for sig in msg.signals}, msg.name
        if msg.frame_id == SENSORS_ID:
            x = signals["x_L"]
            assert isinstance(x, int | float) and abs(x) <= x_max
        got = rx.decode(m.arbitration_id, bytes(m.data))
        assert got.accepted, f"frame {i} ({msg.name}): {got.reason}"


# --------------------------------------------------------------------------------------------
# 3. the bench's log through can-utils
# --------------------------------------------------------------------------------------------
def test_canplayer_replays_the_bench_log_onto_vcan0(bench: BenchRun, tmp_path: Path) -> None:
    dump = Candump(tmp_path / "replayed.log")
    # the log names vcan0 as its interface, so canplayer sends there without a mapping
    proc = subprocess.run(
        [_tool("canplayer"), "-I", str(bench.log)], capture_output=True, text=True, timeout=GUEST_TIMEOUT_S
    )
    replayed = dump.stop()
    assert proc.returncode == 0, proc.stderr
    assert _frames(replayed) == _frames(bench.log_msgs)


def _asc_frames(path: Path) -> list[Frame]:
    """The classic-CAN frame lines of an ASC file: ``<t> <ch> <id> Rx d <dlc> <bytes...>``."""
    out: list[Frame] = []
    for line in path.read_text().splitlines():
        f = line.split()
        if len(f) >= 6 and f[3] == "Rx" and f[4] == "d":
            dlc = int(f[5])
            out.append((int(f[2].rstrip("x"), 16), bytes(int(b, 16) for b in f[6 : 6 + dlc])))
    return out


def test_log2asc_converts_the_bench_log(bench: BenchRun, tmp_path: Path) -> None:
    asc = tmp_path / "bus.asc"
    proc = subprocess.run(
        [_tool("log2asc"), "-I", str(bench.log), "-O", str(asc), IFACE], capture_output=True, text=True, timeout=600
    )
    assert proc.returncode == 0, proc.stderr
    assert _asc_frames(asc) == _frames(bench.log_msgs)


# --------------------------------------------------------------------------------------------
# 4. foreign frames from cansend, received by the ECU's CAN layer
# --------------------------------------------------------------------------------------------
@contextlib.contextmanager
def _receiver() -> Iterator[can.BusABC]:
    bus = can.Bus(interface="socketcan", channel=IFACE, can_filters=[{"can_id": SENSORS_ID, "can_mask": 0x7FF}])
    try:
        yield bus
    finally:
        bus.shutdown()


def _inject(bus: can.BusABC, data: bytes) -> tuple[int, bytes]:
    """cansend one PlantSensors frame; what the receiver got (its arrival in us, its data)."""
    _cansend(SENSORS_ID, data)
    msg = bus.recv(timeout=60)
    assert msg is not None, "the injected frame did not arrive"
    assert msg.arbitration_id == SENSORS_ID
    return round(msg.timestamp * 1e6), bytes(msg.data)


@pytest.mark.parametrize("backend", ["sil", "mil"])
def test_injected_bad_crc_and_stale_counter_are_rejected_and_counted(backend: str) -> None:
    from ecu_emulator.canbus import codec
    from ecu_emulator.ecu.factory import make_can_layer

    layer = make_can_layer(backend)
    x, pp, pr = 0.0123, 5.0e6, 3.2e6
    good = [codec.encode_plant_sensors(x, pp, pr, counter=c) for c in (0, 1)]
    bad_crc = bytes([good[1][0] ^ 0x5A]) + good[1][1:]
    with _receiver() as bus:
        t, d = _inject(bus, good[0])
        first = layer.rx(t, SENSORS_ID, d)
        assert first is not None, "a valid frame is accepted"
        assert abs(first.meas.x_L - x) <= codec.resolution(codec.PLANT_SENSORS, "x_L")
        t, d = _inject(bus, bad_crc)
        assert layer.rx(t, SENSORS_ID, d) is None
        t, d = _inject(bus, good[0])  # counter 0 again: a frozen sender
        assert layer.rx(t, SENSORS_ID, d) is None
        c = layer.counters
        assert c.crc_error == 1
        assert c.counter_errors == 1
        assert c.rejected == 2
        assert layer.latest() == first, "the mailbox kept the last good sample"
        t, d = _inject(bus, good[1])  # the next counter after the last accepted one
        again = layer.rx(t, SENSORS_ID, d)
        assert again is not None and again.counter == 1
        assert layer.counters.rejected == 2


# --------------------------------------------------------------------------------------------
# 5. a bus shared with other programs: random frames from another socket on vcan0
# --------------------------------------------------------------------------------------------
def test_random_traffic_from_another_socket_costs_only_counters() -> None:
    """Another program on vcan0 sends random frames (bench identifiers and others, DLC 3 or 8,
    about 100 per second) while the virtual-time bench runs over vcan0: the loop controls as well
    as without them, and each one the nodes read is refused (or ignored) and counted."""
    from foreign_frames import check_runs_with_and_without

    check_runs_with_and_without("socketcan", IFACE, DURATION_S, lambda: can.Bus(interface="socketcan", channel=IFACE))


# --------------------------------------------------------------------------------------------
# 6. the real-time pair: plant and ECU as separate processes paced by the wall clock
# --------------------------------------------------------------------------------------------
# The loop holds T = 2 ms at most (3 ms breaks it in virtual time); the TCG guest, one vCPU for
# both processes, is 15-30x slower than the host: Python there cannot hold any such period in real
# time (at T = 2 ms the plant fell to one sample every 6 ms and the loop diverged). So the guest runs
# the 1 kHz loop slowed down: a bench millisecond lasts RT_SLOWDOWN ms of wall time (at 25x the
# loop still lagged, RMSE 1.5 mm; at 50x two runs gave 12.7 um and, with the host loaded, 1.7 mm).
RT_PERIOD_US = 1000
RT_SLOWDOWN = 40.0
RT_DURATION_S = 2.0


def _report_rt(name: str, res: dict[str, Any]) -> None:
    p, e = res["plant"], res["ecu"]
    lat = e["latency_us"]
    print(
        f"\n[{name}] emulated vcan0 in the TCG guest, T = {p['period_us']} us slowed {p['slowdown']}x, "
        f"{p['samples']} samples: "
        f"latency p50/p99/max {lat['p50']:.0f}/{lat['p99']:.0f}/{lat['max']:.0f} us, "
        f"deadline misses plant {p['deadline_misses']} ECU {e['deadline_misses']}, "
        f"RMSE(xi1) {p['metrics'].get('rmse_xi1_m', float('nan')):.3g} m, violations {p['metrics'].get('violations')}"
    )


def test_realtime_python_pair_on_vcan0_reports_latency_and_deadline_misses() -> None:
    from ecu_emulator.realtime.pair import PairSpec, run_pair

    spec = PairSpec("socketcan", IFACE, duration=RT_DURATION_S, period_us=RT_PERIOD_US, slowdown=RT_SLOWDOWN)
    res = run_pair(spec)
    _report_rt("python plant + python ECU", res)
    p, e = res["plant"], res["ecu"]
    n = round(RT_DURATION_S * 1e6 / RT_PERIOD_US)
    assert p["samples"] == n and p["frames"]["tx"] == n
    assert e["rx_frames"] == n  # vcan0 loses nothing; the ECU read every sample
    assert p["frames"]["rejected"] == 0 and e["counters"]["crc_error"] == 0
    # every command the plant read was applied; the last few may come after it stopped
    assert 0 < p["frames"]["applied"] <= e["releases"] and p["frames"]["rx"] == p["frames"]["applied"]
    assert e["latency_us"]["n"] > 0 and p["lateness_us"]["n"] >= n
    assert p["diverged"] is None and p["metrics"]["violations"] == 0


def test_realtime_c_ecu_and_python_plant_on_vcan0() -> None:
    """The C virtual ECU (firmware/targets/linux) as the ECU process: the same checks as the
    Python pair, with its own counters."""
    from ecu_emulator.config import load_params
    from ecu_emulator.realtime.c_ecu import c_ecu_command
    from ecu_emulator.realtime.pair import PairSpec, run_pair
    from ecu_emulator.scenario import load_scenario

    sc = dataclasses.replace(load_scenario("step"), duration=RT_DURATION_S)
    k = round(RT_SLOWDOWN)
    spec = PairSpec("socketcan", IFACE, duration=RT_DURATION_S, ecu="c", slowdown=k)
    res = run_pair(spec, c_ecu_command(sc, load_params("default"), IFACE, k))
    _report_rt("python plant + C ECU", res)
    p, e = res["plant"], res["ecu"]
    n = round(RT_DURATION_S * 1e6 / RT_PERIOD_US)
    assert p["samples"] == n and p["frames"]["tx"] == n
    assert e["rx_frames"] == n and e["slowdown"] == k
    assert p["frames"]["rejected"] == 0 and e["counters"]["crc_error"] == 0
    assert 0 < p["frames"]["applied"] <= e["releases"] and p["frames"]["rx"] == p["frames"]["applied"]
    assert e["latency_us"]["n"] > 0 and p["lateness_us"]["n"] >= n
    assert p["diverged"] is None and p["metrics"]["violations"] == 0
