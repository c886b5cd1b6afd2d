"""What the virtual bus costs per 1 ms control period, against python-can's own cost, and against
an older commit of the bench, all in one run.

1. The loops: wall time of the closed loop over the virtual bus (``run_over_bus``, exact bit
   timing) and of the bus-free loop (``run_closed_loop``), SIL and MIL, on a step scenario; each
   loop runs in a fresh process (the current tree, and the old commit checked out into a
   temporary git worktree), one repetition of each tree per round, rounds interleaved so both
   trees see the same machine; medians of the rounds. ``wall_s`` of a run times its loop only
   (not the firmware build, not the trace's metrics).
2. The floor: python-can ``Bus.send`` + ``recv`` on the ``virtual`` interface of the frames of one
   period (frames per period counted in a real run, each built as the medium builds it: a
   ``vtime.WireMessage``, whose deep copy, the virtual bus's per-receiver copy, is direct),
   median of repetitions; ``overhead_ratio`` = (bus - bus-free) / floor (SIL, same run). The
   same frames as plain ``can.Message`` objects cost more (``us_pythoncan_floor_plain``: python-can's
   generic copy); the old tree sent those, so its ratio is taken against that floor.
3. Where a period's microseconds go (SIL, this tree): each part timed alone on the objects the
   bench uses (median of repetitions). ``medium_scheduler`` is the medium and the scheduler of
   their own: ``medium_only_run``, the bench's frames at the bench's instants through
   ``CanMedium`` and its scheduler (the C ones where they build: ``canbus/csched.c``) with nodes
   that do nothing else (``us_medium_only``, timed in every round beside the floor), less the
   floor and the frame length (one cffi call of ``bench_frame_bits``; the medium's C core calls it
   through its address, cheaper still). ``trace`` is the row of each sample (the true d_ext from
   the rate the plant's next advance starts with, the row, the ECU's columns); ``sensors`` (noise and quantization
   of a sample) and ``reference`` (the trajectory at a sample) cost the bus-free loop the same.
   ``rest`` is the remainder of the measured period: the nodes' own Python (the plant and ECU
   nodes' logic, their records, the calls into C). Parts measured alone run on warm caches: in
   the loop they cost more, which lands in ``rest``; ``us_pythoncan_in_loop`` is python-can's
   time measured inside one instrumented run, for comparison with the floor.

4. With ``--callgrind`` (valgrind needed; a few minutes): instructions per period of each loop of
   both trees, of the medium alone and of the floor, counted by callgrind; these do not depend on
   what else the machine runs, and their overhead ratio leaves out what the loop's cache misses
   add to python-can.

Run: .venv/bin/python benchmarks/bench_bus_rtf.py [--json] [--rounds N] [--duration S]
     [--before COMMIT | --before none] [--callgrind]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
import timeit
from collections.abc import Callable
from pathlib import Path
from typing import Any

import can

from ecu_emulator.canbus.vtime import WireMessage

ROOT = Path(__file__).resolve().parents[1]
BEFORE = "3454584"  # the bench before its speed work

# Runs in a fresh interpreter whose first sys.path entry is the tree to measure; the API it uses
# (run_over_bus, BusOptions, run_closed_loop) is the same in the old commit and now.
LOOPS = r"""
import dataclasses, json, sys
import ecu_emulator
from ecu_emulator.bench.no_bus import run_closed_loop
from ecu_emulator.bench.over_bus import BusOptions, run_over_bus
from ecu_emulator.config import DEFAULT
from ecu_emulator.scenario import BUILTIN

duration = float(sys.argv[1])
sc = dataclasses.replace(BUILTIN["step"], duration=duration)
warm = dataclasses.replace(sc, duration=0.2)
out = {"module": ecu_emulator.__file__}
keys = ("rmse_xi1_m", "std_u_A", "hf_frac", "osc_rms_m", "max_abs_xi1_m", "violations")
try:
    from ecu_emulator.ecu.sil.ffi import load_firmware
    out["cffi"] = getattr(load_firmware(), "mode", "abi")  # trees before the compiled wrapper: ABI
except Exception as exc:  # no host library: the Python references
    out["cffi"] = f"none ({exc})"
for backend in ("sil", "mil"):
    run_over_bus(warm, DEFAULT, backend=backend, opts=BusOptions())  # builds / loads the firmware
    for name, run in (
        ("bus", lambda: run_over_bus(sc, DEFAULT, backend=backend, opts=BusOptions())),
        ("nobus", lambda: run_closed_loop(sc, DEFAULT, backend=backend)),
    ):
        r = run()
        periods = len(r.trace.t)
        out[f"{backend}_{name}"] = r.metrics["wall_s"] / periods * 1e6
        out[f"{backend}_{name}_metrics"] = {k: r.metrics[k] for k in keys}
        if name == "bus":
            f = r.extra["frames"]
            out[f"{backend}_frames_per_period"] = (f["plant_tx"] + f["ecu_tx"]) / periods
            out[f"{backend}_actuation_us"] = r.extra["delay_us"]["actuation"]["median"]
print(json.dumps(out))
"""


# --callgrind: one loop of one tree for a given duration, or python-can send + recv of n frames
LOOP_ONCE = r"""
import dataclasses, sys
from ecu_emulator.bench.no_bus import run_closed_loop
from ecu_emulator.bench.over_bus import BusOptions, run_over_bus
from ecu_emulator.config import DEFAULT
from ecu_emulator.scenario import BUILTIN

kind, backend, duration = sys.argv[1], sys.argv[2], float(sys.argv[3])
sc = dataclasses.replace(BUILTIN["step"], duration=duration)
if kind == "bus":
    run_over_bus(sc, DEFAULT, backend=backend, opts=BusOptions())
else:
    run_closed_loop(sc, DEFAULT, backend=backend)
"""
FLOOR_ONCE = r"""
import sys
import can
from ecu_emulator.canbus import codec
from ecu_emulator.canbus.vtime import WireMessage

n = int(sys.argv[1])
cls = WireMessage if sys.argv[2] == "wire" else can.Message
a = can.Bus(interface="virtual", channel="floor", receive_own_messages=False, preserve_timestamps=True)
b = can.Bus(interface="virtual", channel="floor", receive_own_messages=False, preserve_timestamps=True)
frames = [codec.encode_plant_sensors(0.01, 3e6, 1.1e6, k % 16 or 1) for k in range(16)]
msgs = [
    cls(timestamp=1e-3 * i, arbitration_id=0x110, data=frames[i % 16], is_extended_id=False, channel="floor")
    for i in range(64)
]
for i in range(n):
    a.send(msgs[i % 64])
    b.recv(timeout=0.0)
a.shutdown()
b.shutdown()
"""


# --callgrind: the medium and the scheduler alone (medium_only_run) for n periods
MEDIUM_ONCE = r"""
import sys
sys.path.insert(0, sys.argv[1])
import bench_bus_rtf
bench_bus_rtf.medium_only_run(int(sys.argv[2]))
"""


def instructions(tree: Path, script: str, *args: str) -> int:
    """Instructions the process executes (valgrind --tool=callgrind), BLAS threads off (their
    spinning would count) and string hashing fixed (random hashes moved the counts by up to 3 %
    between runs of the same tree)."""
    env = {**os.environ, "PYTHONPATH": str(tree), "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
    env["PYTHONHASHSEED"] = "0"  # str hashes fixed: set and dict layouts, so the count, repeat run to run
    cmd = ["valgrind", "--tool=callgrind", "--callgrind-out-file=/dev/null", sys.executable, "-c", script, *args]
    proc = subprocess.run(cmd, cwd=tree, env=env, capture_output=True, text=True, check=False)
    for line in proc.stderr.splitlines():
        if "Collected :" in line:
            return int(line.split(":")[-1])
    raise RuntimeError(f"callgrind in {tree} failed:\n{proc.stderr[-3000:]}")


def callgrind_figures(trees: dict[str, Path], frames_per_period: float) -> dict[str, Any]:
    """Instructions per period of each loop (difference of a 0.7 s and a 0.2 s run over 500
    periods, so start-up cancels) and of the floor; deterministic, unlike wall time on a shared
    machine."""
    out: dict[str, Any] = {}
    for name, tree in trees.items():
        for loop in ("bus", "nobus"):
            for backend in ("sil", "mil"):
                lo = instructions(tree, LOOP_ONCE, loop, backend, "0.2")
                hi = instructions(tree, LOOP_ONCE, loop, backend, "0.7")
                out[f"{name}_{backend}_{loop}"] = (hi - lo) / 500
    hi = instructions(ROOT, MEDIUM_ONCE, str(ROOT / "benchmarks"), "700")
    out["now_medium_only"] = (hi - instructions(ROOT, MEDIUM_ONCE, str(ROOT / "benchmarks"), "200")) / 500
    for kind, key in (("wire", "pythoncan_floor"), ("plain", "pythoncan_floor_plain")):
        hi = instructions(ROOT, FLOOR_ONCE, "11000", kind)
        per_frame = (hi - instructions(ROOT, FLOOR_ONCE, "1000", kind)) / 10000
        out[key] = per_frame * frames_per_period
    out["overhead_ratio"] = (out["now_sil_bus"] - out["now_sil_nobus"]) / out["pythoncan_floor"]
    # of what the bus adds: the medium and scheduler with python-can, and the nodes beyond them
    out["medium_only_ratio"] = out["now_medium_only"] / out["pythoncan_floor"]
    out["nodes_beyond_medium"] = out["now_sil_bus"] - out["now_sil_nobus"] - out["now_medium_only"]
    if "before_sil_bus" in out:
        # against the floor of the messages the old tree sends (plain can.Message before WireMessage)
        floor = out["pythoncan_floor" if sends_wire_messages(trees["before"]) else "pythoncan_floor_plain"]
        out["before_overhead_ratio"] = (out["before_sil_bus"] - out["before_sil_nobus"]) / floor
    return out


def sends_wire_messages(tree: Path) -> bool:
    """Whether the bench of ``tree`` hands python-can its ``WireMessage`` (a direct deep copy)
    rather than plain ``can.Message`` objects, whose floor is higher."""
    try:
        return "class WireMessage" in (tree / "ecu_emulator" / "canbus" / "vtime.py").read_text()
    except OSError:
        return False


def median_us(f: Callable[[], object], number: int, repeat: int = 7) -> float:
    return statistics.median(timeit.repeat(f, number=number, repeat=repeat)) / number * 1e6


def run_loops(tree: Path, duration: float, cffi: str | None = None) -> dict[str, Any]:
    """The loops of ``tree`` in a fresh interpreter; ``cffi``: its ASEHA_CFFI (None: as set)."""
    env = {**os.environ, "PYTHONPATH": str(tree)} | ({"ASEHA_CFFI": cffi} if cffi else {})
    proc = subprocess.run(
        [sys.executable, "-c", LOOPS, str(duration)], cwd=tree, env=env, capture_output=True, text=True, check=False
    )
    if proc.returncode != 0:
        raise RuntimeError(f"loops in {tree} failed:\n{proc.stderr[-3000:]}")
    out: dict[str, Any] = json.loads(proc.stdout.strip().splitlines()[-1])
    if not Path(out["module"]).resolve().is_relative_to(tree.resolve()):
        raise RuntimeError(f"the loops of {tree} imported {out['module']}: PYTHONPATH did not take")
    return out


def pythoncan_floor_us(frames: list[tuple[int, bytes]], channel: str, cls: type[can.Message] = WireMessage) -> float:
    """send + recv of each frame once (as CanMedium builds and sends it: ``cls``), us per frame."""
    a = can.Bus(interface="virtual", channel=channel, receive_own_messages=False, preserve_timestamps=True)
    b = can.Bus(interface="virtual", channel=channel, receive_own_messages=False, preserve_timestamps=True)
    msgs = [
        cls(timestamp=1e-3 * i, arbitration_id=fid, data=d, is_extended_id=False, channel=channel)
        for i, (fid, d) in enumerate(frames)
    ]

    def send_recv() -> None:
        for m in msgs:
            a.send(m)
            b.recv(timeout=0.0)

    try:
        return median_us(send_recv, 200) / len(msgs)
    finally:
        a.shutdown()
        b.shutdown()


def period_frames(frames_per_period: float) -> list[tuple[int, bytes]]:
    """Ten periods of real frames: PlantSensors and ValveCommand each period, the two status
    frames in the proportion of the run."""
    from ecu_emulator.canbus import codec

    out: list[tuple[int, bytes]] = []
    n_status = round((frames_per_period - 2.0) * 10)
    for k in range(10):
        out.append((0x110, codec.encode_plant_sensors(0.01 + 1e-5 * k, 3e6, 1.1e6, (k + 1) % 16, cmd_counter=k)))
        out.append((0x100, codec.encode_valve_command(3e-3 - 1e-5 * k, (k + 1) % 16, sensor_counter=k)))
    for k in range(n_status):
        name = codec.ECU_STATUS1 if k % 2 == 0 else codec.ECU_STATUS2
        if name == codec.ECU_STATUS1:
            out.append((0x300, codec.encode_ecu_status1(1, 1e-5, 0.5, k % 16)))
        else:
            out.append((0x301, codec.encode_ecu_status2(100.0, 1e-3, k % 16)))
    return out


def pythoncan_in_loop_us(duration: float) -> float:
    """python-can's send + recv time inside one SIL run over the bus, us per period."""
    from can.interfaces.virtual import VirtualBus

    from ecu_emulator.bench.over_bus import BusOptions, run_over_bus
    from ecu_emulator.config import DEFAULT
    from ecu_emulator.scenario import BUILTIN

    spent = [0]
    send, recv = VirtualBus.send, can.BusABC.recv
    clock = time.perf_counter_ns

    def timed_send(self: VirtualBus, msg: can.Message, timeout: float | None = None) -> None:
        t = clock()
        send(self, msg, timeout)
        spent[0] += clock() - t

    def timed_recv(self: can.BusABC, timeout: float | None = None) -> can.Message | None:
        t = clock()
        m = recv(self, timeout)
        spent[0] += clock() - t
        return m

    sc = dataclasses.replace(BUILTIN["step"], duration=duration)
    VirtualBus.send, can.BusABC.recv = timed_send, timed_recv  # type: ignore[method-assign]
    try:
        r = run_over_bus(sc, DEFAULT, backend="sil", opts=BusOptions())
    finally:
        VirtualBus.send, can.BusABC.recv = send, recv  # type: ignore[method-assign]
    return spent[0] / 1e3 / len(r.trace.t)


def medium_only_run(periods: int, status_every: int = 10) -> float:
    """The medium and the scheduler alone, with the bench's frames and timing but nodes that do
    nothing else: PlantSensors queued every 1 ms, the ValveCommand queued on its arrival and the
    two status frames with every ``status_every``-th, through ``CanMedium`` (exact timing, the C
    frame length, python-can's virtual bus); wall seconds of ``periods`` periods. Less python-can's
    floor and the frame length, it is what the medium and the scheduler cost of their own."""
    from ecu_emulator.bench import host_c
    from ecu_emulator.canbus import codec
    from ecu_emulator.canbus.vtime import CanMedium, new_scheduler

    fw = host_c.load()
    sched = new_scheduler()
    medium = CanMedium(
        sched,
        "virtual",
        "bench-medium-only",
        frame_bits=host_c.c_frame_bits(fw) if fw else codec.frame_bits,
        frame_bits_address=host_c.c_frame_bits_address(fw) if fw else 0,
    )
    frames = period_frames(2.0 + 2.0 / status_every)
    sensors = [d for fid, d in frames if fid == 0x110]
    valve = [d for fid, d in frames if fid == 0x100]
    status = [(fid, d) for fid, d in frames if fid in (0x300, 0x301)]
    n = [0, 0]

    def sample(t_us: int) -> None:
        medium.transmit("PLANT", 0x110, sensors[n[0] % len(sensors)])
        n[0] += 1
        sched.at(t_us + 1000, sample)

    def ecu_rx(t_us: int, msg: can.Message, sof_us: int) -> None:
        if msg.arbitration_id != 0x110:
            return
        k = n[1]
        n[1] += 1
        medium.transmit("ECU", 0x100, valve[k % len(valve)])
        if k % status_every == 0:
            for fid, d in status[:2]:
                medium.transmit("ECU", fid, d)

    medium.attach("PLANT", lambda t, m, s: None)
    medium.attach("ECU", ecu_rx)
    sched.at(0, sample)
    t0 = time.perf_counter()
    sched.run_until(periods * 1000 - 1)
    wall = time.perf_counter() - t0
    medium.shutdown()
    return wall


def parts_us(frames_per_period: float, actuation_us: float, c_path: bool = True) -> dict[str, float]:
    """Each part of one SIL period over the bus, timed alone (this tree). ``c_path``: the bench's
    ECU node takes its C path (then its CAN layer's part is that call's beyond the task's)."""
    from ecu_emulator.bench import host_c
    from ecu_emulator.bench.common import initial_state, reference
    from ecu_emulator.bench.plant_c import make_plant, make_true_d_ext
    from ecu_emulator.bench.plant_codec import CPlantCodec
    from ecu_emulator.bench.trace_rows import new_row, set_ecu
    from ecu_emulator.canbus import codec
    from ecu_emulator.config import DEFAULT
    from ecu_emulator.ecu.interface import TaskInput
    from ecu_emulator.ecu.sil.can_layer import CCanLayer
    from ecu_emulator.ecu.sil.task import SilEcu
    from ecu_emulator.scenario import BUILTIN
    from plant_sim.params import PlantParams
    from plant_sim.sensors import Measurement, Sensors
    from plant_sim.third_order import ThirdOrderModel

    fw = host_c.load()
    if fw is None:
        raise RuntimeError("the parts need the host library (a C compiler)")
    sc = BUILTIN["step"]
    plant = make_plant(fw, sc.plant, sc.build_disturbances())  # as the bench integrates it
    s0 = initial_state(sc)
    dt = 1e-3 / sc.plant_substeps
    # the plant is integrated from the sample to the command's arrival and on to the next sample,
    # each piece in steps of at most T / substeps (PlantNode.advance_to)
    pieces = [(d, max(1, math.ceil(d / dt - 1e-9))) for d in (actuation_us * 1e-6, 1e-3 - actuation_us * 1e-6)]

    def integrate() -> None:
        plant.set_state(s0)
        for d, n in pieces:
            plant.advance(s0[4], d, n)

    valve = [codec.encode_valve_command(3e-3, (k + 1) % 16, sensor_counter=k % 16) for k in range(16)]
    sensors = [codec.encode_plant_sensors(0.01, 3e6, 1.1e6, (k + 1) % 16) for k in range(16)]
    pc = CPlantCodec(fw)
    layer = CCanLayer(fw=fw)
    i = [0]

    def plant_codec() -> None:
        k = i[0] = (i[0] + 1) % 16
        pc.encode_sensors(0.01, 3e6, 1.1e6, k, 250.0)
        pc.decode(0x100, valve[k])

    status_share = (frames_per_period - 2.0) / 2.0  # status pairs per period

    def can_layer() -> None:
        k = i[0] = (i[0] + 1) % 16
        layer.rx(k * 1000, 0x110, sensors[k])
        layer.release(k * 1000 + 1)
        layer.pack_valve(3e-3, 1, k)

    bits = fw.lib.bench_frame_bits  # the medium's C core calls it through its address, without cffi: a bound
    algo = SilEcu(DEFAULT, "PABESO", "DBLF-CFBC", fw=fw)
    ref = reference(sc, 0.1)
    algo.reset((s0[0], ref.v, ref.a, 0.0))
    meas = Measurement(s0[0], s0[2], s0[3])
    step = [0]

    def ecu_step() -> None:
        k = step[0] = step[0] + 1
        algo.task(TaskInput(k, ref, k * 1000 + 470, meas, None))

    out = algo.task(TaskInput(1, ref, 1470, meas, None))
    # the ECU node's C path (rx, release, task, ValveCommand in one call, and its EcuOutput): on a
    # task and a CAN layer of its own, fed a sample per slot as the bench feeds it
    from ecu_emulator.bench.ecu_node_c import CNodePath
    from ecu_emulator.bench.slot_reference import SlotReference

    c_algo, c_layer = SilEcu(DEFAULT, "PABESO", "DBLF-CFBC", fw=fw), CCanLayer(fw=fw)
    c_algo.reset((s0[0], ref.v, ref.a, 0.0))
    path = CNodePath(c_layer, c_algo, SlotReference(lambda t: reference(sc, t), 0, 1000, chunk=1 << 16))
    path.move_window(0)
    slot = [0]

    def ecu_c_path() -> None:
        k = slot[0] = slot[0] + 1
        rx = path.rx(*path.args, 0x110, sensors[k % 16], k * 1000 + 470, k - 1, 1, path.o, path.frame)
        if rx != k:
            raise RuntimeError(f"the C path did not release slot {k}: {rx}")
        path.result()
        path.frame_bytes[:]

    d_ext_of = make_true_d_ext(fw, plant, ThirdOrderModel(PlantParams()))
    rows: list[list[float]] = []

    def trace() -> None:
        # what run_over_bus records of a sample (on_sample) and of the ECU's output for it
        # (on_output): the true d_ext from the rate the plant's next advance starts with, the
        # row, the ECU's columns
        s = plant.s
        rate = plant.start_rate
        acc, d_ext = d_ext_of(0.1, s, 3e-3, rate)
        row = new_row(0.1, s, acc, ref.x, 3e-3, d_ext)
        rows.append(row)
        set_ecu(row, out)
        if len(rows) > 4096:
            rows.clear()

    sens = Sensors(sc.sensors, seed=sc.seed)
    plant.set_state(s0)

    step_us = median_us(ecu_step, 2000)
    return {
        "plant_integration": median_us(integrate, 500),
        "plant_codec": median_us(plant_codec, 3000),
        # the C path's call beyond a task's (the bus-free loop pays that), or the Python layer's calls
        "ecu_can_layer": (median_us(ecu_c_path, 2000) - step_us if c_path else median_us(can_layer, 3000))
        + status_share * median_us(lambda: layer.pack_status(1, 1e-5, 0.5, 100.0, 1e-3), 3000),
        "pythoncan_send_recv": math.nan,  # the floor, measured in every round (main)
        "frame_length": frames_per_period * median_us(lambda: bits(0x110, sensors[3], 8), 5000),
        "ecu_step": step_us,
        # (the bus-free loop pays sensors, reference and the trace too)
        "trace": median_us(trace, 2000),
        "sensors": median_us(lambda: sens.sample(s0[0], s0[2], s0[3]), 3000),
        "reference": median_us(lambda: reference(sc, 0.1), 5000),
    }


def c_call_us() -> dict[str, float]:
    """One call of three arguments (``bench_frame_bits``) through each cffi binding that loads here."""
    from ecu_emulator.ecu.sil.ffi import load_firmware

    out: dict[str, float] = {}
    data = bytes(range(8))
    for mode in ("api", "abi"):
        try:
            fw = load_firmware(mode=mode)
        except Exception:  # no compiled wrapper here: ABI only
            continue
        f = fw.lib.bench_frame_bits
        out[mode] = median_us(lambda f=f: f(0x110, data, 8), 20000)
    return out


def worktree(commit: str, into: Path) -> Path:
    path = into / "before"
    subprocess.run(
        ["git", "-C", str(ROOT), "worktree", "add", "--detach", str(path), commit],
        check=True,
        capture_output=True,
        text=True,
    )
    return path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--rounds", type=int, default=5, help="repetitions of each loop and tree (median)")
    ap.add_argument("--duration", type=float, default=4.0, help="simulated seconds of each run")
    ap.add_argument("--before", default=BEFORE, help="commit to compare with, or 'none'")
    ap.add_argument(
        "--callgrind", action="store_true", help="also count instructions per period under valgrind (minutes)"
    )
    a = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="aseha-bench-"))
    old: Path | None = None
    try:
        if a.before != "none":
            old = worktree(a.before, tmp)
        new_runs: list[dict[str, Any]] = []
        abi_runs: list[dict[str, Any]] = []
        old_runs: list[dict[str, Any]] = []
        floors: list[float] = []
        floors_plain: list[float] = []
        mediums: list[float] = []
        for _ in range(a.rounds):
            new_runs.append(run_loops(ROOT, a.duration))
            # the floor in every round, beside the loops: the machine's speed drifts within minutes
            fpp = new_runs[-1]["sil_frames_per_period"]
            floors.append(pythoncan_floor_us(period_frames(fpp), "bench-floor") * fpp)
            floors_plain.append(pythoncan_floor_us(period_frames(fpp), "bench-floor-plain", can.Message) * fpp)
            mediums.append(statistics.median(medium_only_run(2000) for _ in range(5)) / 2000 * 1e6)
            if new_runs[0]["cffi"] == "api":  # and the same tree through ffi.dlopen
                abi_runs.append(run_loops(ROOT, a.duration, "abi"))
            if old is not None:
                old_runs.append(run_loops(old, a.duration))
        trees = {"now": ROOT} | ({"before": old} if old is not None else {})
        old_wire = old is not None and sends_wire_messages(old)  # (read before the work tree goes)
        counted = callgrind_figures(trees, new_runs[0]["sil_frames_per_period"]) if a.callgrind else None
    finally:
        if old is not None:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(old)], check=False)
        shutil.rmtree(tmp, ignore_errors=True)

    def med(runs: list[dict[str, Any]], key: str) -> float:
        return statistics.median(r[key] for r in runs)

    loops = ("sil_bus", "sil_nobus", "mil_bus", "mil_nobus")
    new = {k: med(new_runs, k) for k in loops}
    fpp = new_runs[0]["sil_frames_per_period"]
    parts = parts_us(fpp, new_runs[0]["sil_actuation_us"], os.environ.get("ASEHA_ECU_NODE", "auto") != "py")
    floor, floor_plain = statistics.median(floors), statistics.median(floors_plain)
    parts["pythoncan_send_recv"] = floor
    medium = statistics.median(mediums)
    parts["medium_scheduler"] = medium - floor - parts["frame_length"]
    parts["rest"] = new["sil_bus"] - sum(parts.values())
    in_loop = pythoncan_in_loop_us(min(a.duration, 2.0))
    res: dict[str, Any] = {
        "us_per_period_bus": new["sil_bus"],
        "us_per_period_nobus": new["sil_nobus"],
        "us_pythoncan_floor": floor,
        "overhead_ratio": (new["sil_bus"] - new["sil_nobus"]) / floor,
        "us_pythoncan_floor_plain": floor_plain,
        "overhead_ratio_plain_floor": (new["sil_bus"] - new["sil_nobus"]) / floor_plain,
        "rtf_bus": 1000.0 / new["sil_bus"],
        "parts": parts,
        "frames_per_period": fpp,
        "us_pythoncan_in_loop": in_loop,
        "us_bench_own": new["sil_bus"] - new["sil_nobus"] - in_loop,  # what the bus adds beyond python-can
        # the medium and the scheduler alone with the same frames (python-can and frame length in)
        "us_medium_only": medium,
        "medium_only_ratio": medium / floor,
        # what the nodes add beyond the medium: codec, CAN layer, the extra integration, glue
        "us_nodes_beyond_medium": new["sil_bus"] - new["sil_nobus"] - medium,
        "mil": {"us_per_period_bus": new["mil_bus"], "us_per_period_nobus": new["mil_nobus"]},
        "cffi": new_runs[0]["cffi"],
        "us_c_call": c_call_us(),  # per binding
        "rounds": a.rounds,
        "duration_s": a.duration,
    }
    if abi_runs:
        abi = {k: med(abi_runs, k) for k in loops}
        res["abi"] = {f"us_per_period_{k}": v for k, v in abi.items()}
        res["abi"]["speedup_of_api"] = {k: abi[k] / new[k] for k in loops}
        res["abi"]["same_metrics"] = {
            k: json.dumps(abi_runs[0][f"{k}_metrics"]) == json.dumps(new_runs[0][f"{k}_metrics"]) for k in loops
        }
    if old_runs:
        before = {k: med(old_runs, k) for k in loops}
        res["before"] = {"commit": a.before, **{f"us_per_period_{k}": v for k, v in before.items()}}
        # against the floor of the messages the old tree sends
        old_floor = floor if old_wire else floor_plain
        res["before"]["overhead_ratio"] = (before["sil_bus"] - before["sil_nobus"]) / old_floor
        res["speedup"] = {k: before[k] / new[k] for k in loops}
        # per loop: the MIL's filter coefficients moved in the last bits with ecu.matexp (7b00a17)
        res["same_metrics"] = {
            k: json.dumps(old_runs[0][f"{k}_metrics"]) == json.dumps(new_runs[0][f"{k}_metrics"]) for k in loops
        }
    if counted is not None:
        res["instructions_per_period"] = counted
    if a.json:
        print(json.dumps(res))
        return
    print(f"SIL over the virtual bus (exact timing), {a.duration:g} s step, median of {a.rounds} rounds")
    print(f"  one period: bus {res['us_per_period_bus']:.1f} us, bus-free {res['us_per_period_nobus']:.1f} us")
    print(f"  python-can floor ({fpp:.2f} frames) {floor:.1f} us; in the loop {res['us_pythoncan_in_loop']:.1f} us")
    print(f"  overhead ratio (bus - bus-free) / floor = {res['overhead_ratio']:.2f} (goal <= 2)")
    print(
        f"  the same frames as plain can.Message: floor {floor_plain:.1f} us, "
        f"ratio {res['overhead_ratio_plain_floor']:.2f}; the bench's own part beyond python-can "
        f"{res['us_bench_own']:.1f} us"
    )
    print(
        f"  the medium and scheduler alone with these frames {medium:.1f} us ({res['medium_only_ratio']:.2f} x the "
        f"floor); the nodes beyond them {res['us_nodes_beyond_medium']:.1f} us"
    )
    print(f"  real-time factor over the bus {res['rtf_bus']:.1f}x (cffi {res['cffi']})")
    calls = ", ".join(f"{k} {v:.2f} us" for k, v in res["us_c_call"].items())
    print(f"  one C call of three arguments: {calls}")
    if abi_runs:
        print("  the same tree through ffi.dlopen (ASEHA_CFFI=abi):")
        for k in loops:
            was, gain = res["abi"][f"us_per_period_{k}"], res["abi"]["speedup_of_api"][k]
            print(f"    {k:<10} {was:7.1f} us  x{gain:.2f} with API")
    for k, v in parts.items():
        print(f"    {k:<22} {v:7.1f} us  ({100 * v / res['us_per_period_bus']:4.1f} %)")
    if old_runs:
        print(f"  against {a.before} (same run): overhead ratio then {res['before']['overhead_ratio']:.2f}")
        for k in loops:
            was = res["before"][f"us_per_period_{k}"]
            print(f"    {k:<10} {was:7.1f} -> {new[k]:7.1f} us  x{res['speedup'][k]:.2f}")
        same = ", ".join(f"{k} {v}" for k, v in res["same_metrics"].items())
        print(f"  metrics identical to {a.before}: {same}")
    if counted is not None:
        print("  instructions per period (callgrind):")
        for k, v in counted.items():
            print(f"    {k:<24} {v:12.2f}" if "ratio" in k else f"    {k:<24} {v:12.0f}")


if __name__ == "__main__":
    main()
