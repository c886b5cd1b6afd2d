"""``aseha plant``: the plant and its CAN node as a process paced by the wall clock.

It samples every period from the epoch on, publishes ``PlantSensors``, applies each accepted
``ValveCommand`` from its receive time, and records a trace from what a test bench can see: the
plant's true state, and the ECU's mode, barrier k, z4 and bandwidth from the last ``EcuStatus1/2``
it received (they come every tenth release, so k is held up to 10 ms: the violations of this
bench are counted against that held k). Its summary: the run's metrics, the node's counters and
how late each sampling started (a deadline miss: more than half a period late).
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, field
from typing import Any

import can

from ecu_emulator.bench import host_c
from ecu_emulator.bench.common import initial_state, reference, true_d_ext
from ecu_emulator.bench.plant_c import make_plant
from ecu_emulator.bench.plant_codec import CPlantCodec
from ecu_emulator.bench.plant_node import PlantNode
from ecu_emulator.bench.trace_rows import new_row, set_status, to_trace
from ecu_emulator.canbus import codec
from ecu_emulator.canbus.vtime import open_bus
from ecu_emulator.config import ParamSet
from ecu_emulator.realtime.clock import WallScheduler
from ecu_emulator.realtime.epoch import EpochSource, check_not_past, next_whole_second
from ecu_emulator.realtime.medium import WallMedium
from ecu_emulator.realtime.stats import percentiles
from ecu_emulator.report.metrics import compute
from ecu_emulator.scenario import Scenario, ScenarioError
from plant_sim.params import PlantParams
from plant_sim.plant import PlantLimitError
from plant_sim.sensors import Measurement, Sensors
from plant_sim.third_order import ThirdOrderModel

_S1 = codec.message(codec.ECU_STATUS1).frame_id
_S2 = codec.message(codec.ECU_STATUS2).frame_id


@dataclass
class StatusSeen:
    """The ECU's last reported status (NaN/INIT until its first EcuStatus frames)."""

    mode: int = int(codec.EcuMode.INIT)
    k: float = math.nan
    z4: float = math.nan
    w: float = math.nan
    frames: int = 0
    rejected: int = 0
    _rx: codec.Receiver = field(default_factory=codec.Receiver, repr=False)

    def on_frame(self, t_us: int, msg: can.Message, sof_us: int) -> None:
        fid = msg.arbitration_id
        if fid not in (_S1, _S2):
            return
        f = self._rx.decode(fid, bytes(msg.data))
        if not f.accepted:
            self.rejected += 1
            return
        self.frames += 1
        s = f.signals
        if fid == _S1:
            self.mode, self.z4 = int(s["mode"]), float(s["z4"])
        else:
            self.w = float(s["w_opt"])
            self.k = float(s["k"]) if self.mode != int(codec.EcuMode.FAULT) else math.nan


def run_plant(
    sc: Scenario,
    ps: ParamSet,
    interface: str,
    channel: str,
    epoch: EpochSource | None = None,
    stop: threading.Event | None = None,
    slowdown: float = 1.0,
) -> dict[str, Any]:
    """Run the plant node for ``sc.duration`` from the epoch (or until ``stop``); its summary."""
    T_us = round(ps.ecu.T * 1e6)
    if sc.faults:
        raise ScenarioError(f"{sc.name}: [[fault]] tables act on the virtual-time bench's bus, not on a real one")
    bus = open_bus(interface, channel)
    try:
        ep = epoch() if epoch is not None else next_whole_second()
        check_not_past(ep, "the plant")
        sched = WallScheduler(ep, slowdown)
        medium = WallMedium(bus, sched)
        fw = host_c.load()  # the bench's C helpers (plant RK4, codec) where they build: same results
        plant = make_plant(fw, sc.plant, sc.build_disturbances())
        s0 = initial_state(sc)
        plant.set_state(s0)
        model = ThirdOrderModel(PlantParams())
        status = StatusSeen()
        rows: list[list[float]] = []

        def on_sample(t_us: int, m: Measurement, u: float) -> None:
            t = t_us * 1e-6
            s = plant.s
            rate = plant.rhs(t, s, u)
            acc, d_ext = true_d_ext(plant, model, t, s, u, rate)
            row = new_row(t, s, acc, reference(sc, t).x, u, d_ext)
            set_status(row, status.mode, status.k, status.z4, status.w)
            rows.append(row)

        medium.attach("STATUS", status.on_frame)
        node = PlantNode(
            sched,
            medium,
            plant,
            Sensors(sc.sensors, seed=sc.seed),
            u0=s0[4],
            period_us=T_us,
            max_step_s=ps.ecu.T / sc.plant_substeps,
            on_sample=on_sample,
            quantize_command=sc.command_quantizer(),
            plant_codec=CPlantCodec(fw) if fw is not None else None,
        )
        n = round(sc.duration / ps.ecu.T)
        diverged: str | None = None
        try:
            sched.run_wall(n * T_us, medium, stop)  # n samples, and the command of the last
        except PlantLimitError as exc:
            diverged = str(exc)
        except KeyboardInterrupt:
            pass
        node.finish(sched.clock_us())
    finally:
        bus.shutdown()
    tr = to_trace(rows)
    m = compute(tr, ps.ecu.T, sc.step_window()) if rows else {}
    late = sched.lateness_us
    c = node.counters
    return {
        "role": "plant",
        "scenario": sc.name,
        "epoch_us": ep,
        "period_us": T_us,
        "diverged": diverged,
        "metrics": m,
        "samples": len(rows),
        "frames": {
            "tx": c.tx,
            "rx": c.rx,
            "applied": c.applied,
            "lost": c.lost,
            "rejected": c.rejected,
            "rejected_by": {k.value: v for k, v in c.rejected_by.items()},
            "status_frames": status.frames,
            "status_rejected": status.rejected,
            "tx_errors": medium.counters.tx_errors,
        },
        "failsafe": {"count": c.failsafe, "time_s": node.failsafe_us * 1e-6},
        "actuation_delay_us": percentiles(node.actuation_delays_us),
        "lateness_us": percentiles(late),
        "deadline_misses": sum(1 for x in late if 2 * x > T_us * slowdown),
        "slowdown": slowdown,
        "trace": tr,
    }
