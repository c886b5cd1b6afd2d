"""The plant's CAN node: samples the sensors every period and publishes ``PlantSensors``; applies each
accepted ``ValveCommand`` from its arrival time on (zero-order hold); rejects and counts malformed or
E2E-failing commands, which are never applied. The plant itself (``plant_sim``) knows nothing of CAN.

Each sample also carries the echo of the command in effect at its sampling instant: its
SensorCounter (``CmdCounter``, the slot it was computed for) and how long it had been in effect
(``CmdAge``, 64 us steps), from which the ECU measures every command's actuation delay.

Fail-safe: a command holds for ``hold_us`` (default 10 ms, ten periods) after its arrival; when
no valid command has arrived by then, the valve's own fail-safe applies zero current (a closed
centre: the valve holds the piston) until the next valid command. A command computed in INIT
applies zero current; RUN, DEGRADED and FAULT (the ECU's safe command) are applied as sent.

Its frames are built and checked by a ``plant_codec.PlantCodec``: the project's codec by default,
the equal C one where the bench passes it (``bench.over_bus``)."""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field

import can

from ecu_emulator.bench.plant_codec import Command, PlantCodec, PyPlantCodec
from ecu_emulator.bench.plant_node_c import plant_c_path
from ecu_emulator.canbus import codec
from ecu_emulator.canbus.medium import Medium
from ecu_emulator.canbus.vtime import PRIO_TASK, EventScheduler
from plant_sim.plant import Plant
from plant_sim.sensors import Measurement, Sensors

NAME = "PLANT"
_VALVE_ID = codec.message(codec.VALVE_COMMAND).frame_id
_SENSORS_ID = codec.message(codec.PLANT_SENSORS).frame_id
_KNOWN_IDS = {m.frame_id for m in codec.DB.messages}
_APPLY_MODES = (int(codec.EcuMode.RUN), int(codec.EcuMode.DEGRADED), int(codec.EcuMode.FAULT))
HOLD_US = 10_000  # how long a command holds without a newer one before the valve's fail-safe


@dataclass(slots=True)
class PlantCounters:
    tx: int = 0  # PlantSensors frames sent
    rx: int = 0  # frames checked (ValveCommand and unknown ids)
    applied: int = 0  # commands applied
    lost: int = 0  # commands lost before accepted ones (E2E counter gaps)
    failsafe: int = 0  # times the valve fell back to zero current (no command for hold_us)
    rejected_by: Counter[codec.RxStatus] = field(default_factory=Counter)  # why a frame was refused

    @property
    def rejected(self) -> int:
        return sum(self.rejected_by.values())


class PlantNode:
    def __init__(
        self,
        sched: EventScheduler,
        medium: Medium,
        plant: Plant,
        sensors: Sensors,
        u0: float,
        period_us: int = 1000,
        phase_us: int = 0,
        max_step_s: float = 5e-4,
        on_sample: Callable[[int, Measurement, float], None] | None = None,
        hold_us: int = HOLD_US,
        quantize_command: Callable[[float], float] | None = None,
        plant_codec: PlantCodec | None = None,
    ) -> None:
        self.sched, self.medium, self.plant, self.sensors = sched, medium, plant, sensors
        self.u = u0  # current applied valve command, A
        self.period_us, self.phase_us = period_us, phase_us
        self.max_step_s = max_step_s
        self.on_sample = on_sample
        self.t_us = 0  # the plant is integrated up to here
        self.codec: PlantCodec = plant_codec if plant_codec is not None else PyPlantCodec()
        self.counters = PlantCounters()
        self.hold_us = hold_us
        self.quantize_command = quantize_command  # the valve driver's current resolution (None: as sent)
        self.cmd_counter = 0  # SensorCounter of the command in effect (0: none yet)
        self.cmd_since_us: int | None = None  # when it took effect (None: none, or the fail-safe)
        # one fail-safe timer, re-armed (see _hold_check): the newest command's arrival and the
        # scheduler's order key reserved then; whether an expiry check is queued
        self._hold_from_us = 0
        self._hold_key = 0
        self._hold_armed = False
        self.failsafe_us = 0  # total time spent in the valve's fail-safe
        self._failsafe_from: int | None = None
        self.actuation_delays_us: list[int] = []  # per applied command: arrival - its slot's sample
        self._sample_us: dict[int, int] = {}  # alive counter -> sampling instant of the last 16 samples
        # the plant's rate at the last sample, from the first stage of the advance that starts there:
        # (sampling instant, the command it integrated, the rate); None before the first
        self.sample_rate: tuple[int, float, tuple[float, ...]] | None = None
        self._sampled_us = -1  # the last sampling instant
        # advance length (us) -> (dt in s, RK4 steps); at most period_us entries: a sample each period
        self._steps: dict[int, tuple[float, int]] = {}
        # the usual ValveCommand's check and advance in C (bench/plant_node_c.py), where it applies
        self._c = plant_c_path(plant, self.codec)
        medium.attach(NAME, self.on_frame)
        sched.at(phase_us, self._sample)

    def advance_to(self, t_us: int) -> None:
        start = self.t_us
        if t_us <= start:
            return
        steps = self._steps.get(t_us - start)  # (dt in s, RK4 steps) of this length, computed once
        if steps is None:
            steps = self._steps_of(t_us - start)
        self.plant.advance(self.u, *steps)
        if start == self._sampled_us:  # the first advance from a sample: its first stage is the rate there
            self.sample_rate = (start, self.u, self.plant.start_rate)
        self.plant.t = t_us * 1e-6
        self.t_us = t_us

    def _steps_of(self, length_us: int) -> tuple[float, int]:
        """(dt in s, RK4 steps) of an advance of ``length_us``, kept for the next one."""
        dt = length_us * 1e-6
        n = math.ceil(dt / self.max_step_s - 1e-9)
        steps = self._steps[length_us] = (dt, n if n >= 1 else 1)
        return steps

    def _sample(self, t_us: int) -> None:
        self.advance_to(t_us)
        self._sampled_us = t_us
        s = self.plant.s
        m = self.sensors.sample(s[0], s[2], s[3])
        age = None if self.cmd_since_us is None else t_us - self.cmd_since_us
        data = self.codec.encode_sensors(m.x_L, m.P_p, m.P_r, self.cmd_counter, age)
        self._sample_us[self.codec.counter] = t_us
        self.medium.transmit(NAME, _SENSORS_ID, data)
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
        data = bytes(msg.data)
        start = self.t_us
        cp = self._c
        if cp is not None and fid == _VALVE_ID and t_us > start:
            # the C path: the frame checked and the plant advanced to t_us in one call, or None
            steps = self._steps.get(t_us - start)
            if steps is None:
                steps = self._steps_of(t_us - start)
            f: Command | None = cp.command(data, self.u, steps[0] / steps[1], steps[1])
            if f is not None:  # advance_to's end, its twin
                if start == self._sampled_us:
                    self.sample_rate = (start, self.u, self.plant.start_rate)
                self.plant.t = t_us * 1e-6
                self.t_us = t_us
        else:
            f = None
        if f is None:
            d = self.codec.decode_command(fid, data)
            if not isinstance(d, tuple):  # refused: the record says why
                c.rejected_by[d.status] += 1
                return
            f = d
            self.advance_to(t_us)
        u, mode, sensor_counter, lost = f
        if mode in _APPLY_MODES:
            self.u = u if self.quantize_command is None else self.quantize_command(u)
        else:
            self.u = 0.0
        self.cmd_counter = sensor_counter
        self.cmd_since_us = t_us
        sampled = self._sample_us.get(self.cmd_counter)
        if sampled is not None and 0 <= t_us - sampled < 16 * self.period_us:
            self.actuation_delays_us.append(t_us - sampled)
        if self._failsafe_from is not None:
            # in virtual time a command comes after the expiry it ends; on a real bus a frame
            # stamped before the expiry may be read after it (the fail-safe then lasted 0)
            self.failsafe_us += max(0, t_us - self._failsafe_from)
            self._failsafe_from = None
        c.applied += 1
        c.lost += lost
        self._hold_from_us = t_us
        self._hold_key = self.sched.reserve()
        if not self._hold_armed:
            self._hold_armed = True
            self.sched.at_reserved(t_us + self.hold_us, self._hold_check, PRIO_TASK, self._hold_key)

    def _hold_check(self, t_us: int) -> None:
        """The fail-safe timer: one queued event instead of one per command. When commands came
        since it was armed, it moves on to the newest one's expiry, ordered by the key reserved at
        that command's arrival: the same place in the run as an expiry event queued then, and the
        events it skips were the ones that would have found a newer command and done nothing."""
        due = self._hold_from_us + self.hold_us
        if due > t_us:
            self.sched.at_reserved(due, self._hold_check, PRIO_TASK, self._hold_key)
            return
        self._hold_armed = False
        self.advance_to(t_us)
        self.u = 0.0
        self.cmd_counter, self.cmd_since_us = 0, None
        self.counters.failsafe += 1
        self._failsafe_from = t_us

    def finish(self, t_us: int) -> None:
        """Close the fail-safe time at the end of a run."""
        if self._failsafe_from is not None:
            self.failsafe_us += max(0, t_us - self._failsafe_from)
            self._failsafe_from = t_us
