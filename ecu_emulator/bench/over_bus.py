"""The closed loop over a CAN bus in deterministic virtual time.

Plant node and ECU node exchange every sensor value and every command as DBC frames through
python-can Bus objects (``CanMedium``); the scheduler runs in integer microseconds, so the same
scenario and seed give the same bus log, byte for byte. Timing (what a frame costs between
sampling and actuation) is ``BusOptions.timing``, a timing of the medium: ``exact`` (bit-stuffed
length at the bitrate, the default), ``worst`` (worst-case stuffing) or ``ideal`` (frames arrive at
the instant they are queued; isolates the DBC's quantization from the bus delay; the bus load is
still that of the real frames at the bitrate).

Faults: ``BusOptions`` (``latency_ms``: the medium's fixed per-stream latency; ``loss``,
``sensor_dropout`` and ``ecu_rx_faults`` / ``plant_rx_faults``: ``canbus.faults`` keywords) and the
scenario's ``[[fault]]`` tables (``bench/fault_plan.py``) make one fault pipeline per receiving
node; foreign traffic and babbling idiots from either become one more node on the bus
(``bench/foreign_node.py``) whose frames compete in the arbitration.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ecu_emulator.bench import host_c
from ecu_emulator.bench.common import RunResult, initial_state, reference
from ecu_emulator.bench.ecu_node import EcuNode
from ecu_emulator.bench.fault_plan import canonical_order, plan_faults, split_sources
from ecu_emulator.bench.foreign_node import ForeignNode
from ecu_emulator.bench.plant_c import make_plant, make_true_d_ext
from ecu_emulator.bench.plant_codec import CPlantCodec
from ecu_emulator.bench.plant_node import HOLD_US, PlantNode
from ecu_emulator.bench.slot_reference import SlotReference
from ecu_emulator.bench.trace_rows import ACC, D_EXT, new_row, set_ecu, to_trace
from ecu_emulator.canbus import codec
from ecu_emulator.canbus.buslog import log_path, open_writer
from ecu_emulator.canbus.faults import FaultConfigError, FaultModel, FaultPipeline, parse_fault_kwargs
from ecu_emulator.canbus.vtime import CanMedium, new_scheduler
from ecu_emulator.config import ParamSet
from ecu_emulator.ecu.factory import make_can_layer, make_ecu
from ecu_emulator.ecu.interface import EcuOutput
from ecu_emulator.options import LogFormat, Release, Timing
from ecu_emulator.report.metrics import compute, mode_summary
from ecu_emulator.scenario import Scenario, ScenarioError
from plant_sim.params import PlantParams
from plant_sim.plant import PlantLimitError
from plant_sim.sensors import Measurement, Sensors
from plant_sim.third_order import ThirdOrderModel


@dataclass
class BusOptions:
    interface: str = "virtual"
    channel: str = "aseha-bench"
    bitrate: int = codec.BITRATE
    timing: Timing = "exact"
    release: Release = "arrival"
    ecu_phase_us: int = 500  # timer release: offset of the ECU task from the sampling instant
    compute_us: int = 0  # ECU task execution time before its frames are queued
    plant_phase_us: int = 0
    latency_us: dict[str, int] = field(default_factory=dict)  # message name -> extra delivery delay
    latency_ms: float = 0.0  # every frame, both directions, delivered this long after its end
    loss: float = 0.0  # probability that a PlantSensors frame does not reach the ECU
    sensor_dropout: tuple[float, float] | None = None  # s: no PlantSensors reaches the ECU in [t0, t1)
    ecu_rx_faults: dict[str, object] = field(default_factory=dict)  # more canbus.faults keywords, ECU side
    plant_rx_faults: dict[str, object] = field(default_factory=dict)  # canbus.faults keywords, plant side
    status_every: int = 10
    plant_hold_us: int = HOLD_US  # the plant holds a command this long before its fail-safe
    log_dir: Path | None = None
    log_format: LogFormat = "log"


def ecu_side_faults(o: BusOptions) -> dict[str, object]:
    """The ``canbus.faults`` keywords of what happens to frames on their way to the ECU."""
    kw: dict[str, object] = dict(o.ecu_rx_faults)
    sensors = codec.message(codec.PLANT_SENSORS).frame_id
    if o.loss > 0.0:
        kw.update(loss=o.loss, loss_ids=sensors)
    if o.sensor_dropout is not None:
        kw.update(busoff_window_s=o.sensor_dropout, busoff_ids=sensors)
    return kw


def _bus_models(kw: dict[str, object], what: str) -> list[FaultModel]:
    try:
        return parse_fault_kwargs(kw)
    except FaultConfigError as exc:
        raise ScenarioError(f"{what}: {exc}") from None


def _stats(v: Sequence[float]) -> dict[str, float]:
    a = np.asarray(v, dtype=float)
    if a.size == 0:
        return {"min": math.nan, "median": math.nan, "max": math.nan}
    return {"min": float(a.min()), "median": float(np.median(a)), "max": float(a.max())}


def run_over_bus(
    sc: Scenario,
    ps: ParamSet,
    observer: str = "PABESO",
    controller: str = "DBLF-CFBC",
    backend: str = "mil",
    opts: BusOptions | None = None,
    progress: Callable[[float], None] | None = None,
) -> RunResult:
    o = opts or BusOptions()
    plan = plan_faults(sc.faults, o.bitrate)  # a bad [[fault]] table fails here, before the run
    ecu_stages, ecu_sources = split_sources(_bus_models(ecu_side_faults(o), "ECU-side faults"))
    plant_stages, plant_sources = split_sources(_bus_models(dict(o.plant_rx_faults), "plant-side faults"))
    T_us = round(ps.ecu.T * 1e6)
    n = round(sc.duration / ps.ecu.T)
    sched = new_scheduler()
    fw = host_c.load()  # the C helpers: the same frames and times, faster (None: the Python references)
    medium = CanMedium(
        sched,
        o.interface,
        o.channel,
        o.bitrate,
        o.timing,
        recv_timeout_s=0.0 if o.interface == "virtual" else 1.0,
        frame_bits=host_c.c_frame_bits(fw) if fw is not None else codec.frame_bits,
        frame_bits_address=host_c.c_frame_bits_address(fw) if fw is not None else 0,
    )
    try:  # the medium's bus is open from here: shut it if building the run fails
        plant = make_plant(fw, sc.plant, sc.build_disturbances())
        s0 = initial_state(sc)
        plant.set_state(s0)
        model = ThirdOrderModel(PlantParams())
        d_ext_of = make_true_d_ext(fw, plant, model)  # the trace's d_ext (the model's terms in C)
        # One row per sensor sample: the plant's true state at the sampling instant, completed with the
        # ECU's output computed from that very sample when it arrives (NaN if the frame never did).
        rows: list[list[float]] = []
        row_of_sample: dict[int, int] = {}

        # the reference at each sampling instant, computed once: the rows' x_d and the ECU's releases
        refs = SlotReference(lambda t: reference(sc, t), o.plant_phase_us, T_us)

        # The plant's rate at a sample (the trace's acceleration and d_ext) is the first stage of the
        # next advance from it when that advance integrates the same command (``PlantNode.sample_rate``:
        # the same doubles as ``plant.rhs`` there, one C call less per period); a row waits for it
        # until the next sample or the end of the run, else it is computed at the sample's t, s and u.
        unsettled: list[tuple[list[float], int, float, list[float], float]] = []

        def settle() -> None:
            row, t_us, t, s, u = unsettled.pop()
            sr = pnode.sample_rate
            rate = sr[2] if sr is not None and sr[0] == t_us and sr[1] is u else plant.rhs(t, s, u)
            row[ACC], row[D_EXT] = d_ext_of(t, s, u, rate)

        def on_sample(t_us: int, m: Measurement, u: float) -> None:
            if unsettled:
                settle()
            t = t_us * 1e-6
            s = plant.s
            row_of_sample[t_us] = len(rows)
            row = new_row(t, s, math.nan, refs.at((t_us - o.plant_phase_us) // T_us).x, u, math.nan)
            rows.append(row)
            unsettled.append((row, t_us, t, s, u))
            if progress is not None and len(rows) % 200 == 0:
                progress(len(rows) / n)

        horizons: list[float] = []

        def on_output(t_us: int, out: EcuOutput, sample_us: int) -> None:
            horizons.append(out.horizon_us)
            i = row_of_sample.pop(sample_us, None)
            if i is None:
                return
            set_ecu(rows[i], out)

        pnode = PlantNode(
            sched,
            medium,
            plant,
            Sensors(sc.sensors, seed=sc.seed),
            u0=s0[4],
            period_us=T_us,
            phase_us=o.plant_phase_us,
            max_step_s=ps.ecu.T / sc.plant_substeps,
            on_sample=on_sample,
            hold_us=o.plant_hold_us,
            quantize_command=sc.command_quantizer(),
            plant_codec=CPlantCodec(fw) if fw is not None else None,
        )
        algo = make_ecu(backend, ps, observer, controller)
        can_layer = make_can_layer(backend, 3 * T_us)  # stale after three periods without a sample
        enode = EcuNode(
            sched,
            medium,
            algo,
            refs,
            o.release,
            T_us,
            o.plant_phase_us + o.ecu_phase_us,
            o.compute_us,
            o.status_every,
            on_output=on_output,
            can_layer=can_layer,
            grid_phase_us=o.plant_phase_us,
        )
        lat_all = round(o.latency_ms * 1000.0)
        for msg in codec.DB.messages:
            lat = o.latency_us.get(msg.name, lat_all)
            if lat:
                for node in ("PLANT", "ECU"):
                    medium.set_latency(node, msg.frame_id, lat)
        ecu_models = canonical_order([*ecu_stages, *plan.rx["ECU"]])
        if ecu_models:
            medium.set_faults("ECU", FaultPipeline(ecu_models, seed=sc.seed))
        plant_models = canonical_order([*plant_stages, *plan.rx["PLANT"]])
        if plant_models:
            medium.set_faults("PLANT", FaultPipeline(plant_models, seed=sc.seed + 1))
        sources = [*ecu_sources, *plant_sources, *plan.sources]
        foreign = ForeignNode(sched, medium, sources, seed=sc.seed + 2) if sources else None
        writer = None
        lpath: Path | None = None
        if o.log_dir is not None:
            o.log_dir.mkdir(parents=True, exist_ok=True)
            lpath = log_path(o.log_dir, o.log_format)
            writer = open_writer(lpath, o.log_format)
            medium.listeners.append(writer)
    except BaseException:
        medium.shutdown()
        raise

    diverged: str | None = None
    wall0 = time.perf_counter()
    t_end = o.plant_phase_us + (n - 1) * T_us
    try:
        step = 100 * T_us
        t = 0
        while t < t_end:
            t = min(t + step, t_end)
            sched.run_until(t)
            if not math.isfinite(sum(plant.s)):
                diverged = f"non-finite plant state at t = {t * 1e-6:.4f} s"
                break
    except PlantLimitError as exc:
        diverged = str(exc)
    finally:
        wall = time.perf_counter() - wall0
        pnode.finish(sched.now_us)
        medium.shutdown()
        if writer is not None:
            writer.stop()
    if unsettled:
        settle()
    tr = to_trace(rows)
    m = compute(tr, ps.ecu.T, sc.step_window(), sc.force_step_window())
    sim = len(tr.t) * ps.ecu.T
    m.update({"sim_s": sim, "wall_s": wall, "rtf": sim / wall if wall > 0 else math.inf})
    pc, ec = pnode.counters, enode.counters
    frames = {
        "plant_tx": pc.tx,
        "ecu_rx": enode.rx_frames,
        "ecu_tx": enode.tx_frames,
        "plant_rx": pc.rx,
        "rejected": pc.rejected + ec.rejected,
        "lost": pc.lost + ec.lost,
    }
    extra: dict[str, Any] = {
        "bus": o.interface,
        "timing": o.timing,
        "frames": frames,
        "ecu_rx_faults": ec.faults(),
        "bus_load_pct": 100.0 * medium.stats.busy_us / (sim * 1e6),
        "bus_max_wait_us": medium.stats.max_wait_us,
        "foreign_rx": {
            node: {f"0x{fid:03X}": n for (nd, fid), n in sorted(medium.stats.foreign.items()) if nd == node}
            for node in ("PLANT", "ECU")
        },
        "log": str(lpath) if lpath else None,
        "tasks": {"releases": enode.tasks.releases, "bridged": enode.tasks.bridged, "late": enode.tasks.late},
        "modes": mode_summary(tr.mode, ps.ecu.T, enode.tasks.mode_changes),
        "delay_us": {
            "actuation": _stats(pnode.actuation_delays_us),
            "predicted": _stats(horizons),
        },
        "plant_failsafe": {"count": pc.failsafe, "time_s": pnode.failsafe_us * 1e-6},
    }
    if foreign is not None:
        extra["foreign"] = foreign.counters.as_dict()
    if progress is not None:
        progress(1.0)
    return RunResult(sc.name, algo.observer, algo.controller, ps.name, tr, m, diverged, backend, extra)
