"""The plant's CAN node: samples the sensors every period and publishes ``PlantSensors``; applies each
accepted ``ValveCommand`` from its arrival time on (zero-order hold); rejects and counts malformed or
E2E-failing commands, which are never applied. The plant itself (``plant_sim``) knows nothing of CAN."""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field

import can

from ecu_emulator.canbus import codec
from ecu_emulator.canbus.medium import Medium
from ecu_emulator.canbus.vtime import Scheduler
from plant_sim.plant import Plant
from plant_sim.sensors import Measurement, Sensors

NAME = "PLANT"
_VALVE_ID = codec.message(codec.VALVE_COMMAND).frame_id
_KNOWN_IDS = {m.frame_id for m in codec.DB.messages}
_APPLY_MODES = (int(codec.EcuMode.RUN), int(codec.EcuMode.DEGRADED))


@dataclass(slots=True)
class PlantCounters:
    tx: int = 0  # PlantSensors frames sent
    rx: int = 0  # frames checked (ValveCommand and unknown ids)
    applied: int = 0  # commands applied
    lost: int = 0  # commands lost before accepted ones (E2E counter gaps)
    rejected_by: Counter[codec.RxStatus] = field(default_factory=Counter)  # why a frame was refused

    @property
    def rejected(self) -> int:
        return sum(self.rejected_by.values())


class PlantNode:
    def __init__(
        self,
        sched: Scheduler,
        medium: Medium,
        plant: Plant,
        sensors: Sensors,
        u0: float,
        period_us: int = 1000,
        phase_us: int = 0,
        max_step_s: float = 5e-4,
        on_sample: Callable[[int, Measurement, float], None] | None = None,
    ) -> None:
        self.sched, self.medium, self.plant, self.sensors = sched, medium, plant, sensors
        self.u = u0  # current applied valve command, A
        self.period_us, self.phase_us = period_us, phase_us
        self.max_step_s = max_step_s
        self.on_sample = on_sample
        self.t_us = 0  # the plant is integrated up to here
        self.rx = codec.Receiver()
        self.tx = codec.E2ESender(codec.PLANT_SENSORS)
        self.counters = PlantCounters()
        self.last_sensor_counter = 0
        medium.attach(NAME, self.on_frame)
        sched.at(phase_us, self._sample)

    def advance_to(self, t_us: int) -> None:
        if t_us <= self.t_us:
            return
        dt = (t_us - self.t_us) * 1e-6
        n = max(1, math.ceil(dt / self.max_step_s - 1e-9))
        self.plant.advance(self.u, dt, n)
        self.plant.t = t_us * 1e-6
        self.t_us = t_us

    def _sample(self, t_us: int) -> None:
        self.advance_to(t_us)
        s = self.plant.s
        m = self.sensors.sample(s[0], s[2], s[3])
        data = self.tx.encode({"x_L": m.x_L, "P_p": m.P_p, "P_r": m.P_r}, saturate=True)
        self.medium.transmit(NAME, codec.message(codec.PLANT_SENSORS).frame_id, data)
        self.counters.tx += 1
        if self.on_sample is not None:
            self.on_sample(t_us, m, self.u)
        self.sched.at(t_us + self.period_us, self._sample)

    def on_frame(self, t_us: int, msg: can.Message, sof_us: int) -> None:
        fid = msg.arbitration_id
        if fid in _KNOWN_IDS and fid != _VALVE_ID:
            return  # status frames are for other listeners
        c = self.counters
        c.rx += 1
        f = self.rx.decode(fid, bytes(msg.data))
        if not f.accepted:
            c.rejected_by[f.status] += 1
            return
        self.advance_to(t_us)
        if int(f.signals["mode"]) in _APPLY_MODES:
            self.u = float(f.signals["u"])
        else:
            self.u = 0.0
        c.applied += 1
        c.lost += f.lost
