"""A stateful property test of the ECU as it runs on the bench: the firmware (SIL) task and CAN
layer inside the ECU node, driven by arbitrary frame sequences and timing (hypothesis).

Whatever arrives, and whenever: every ValveCommand the ECU sends decodes, its current stays within
the controller's limit (or is the safe command in FAULT), the mode machine takes only the
documented transitions (docs/delay-compensation.md), the receive counters never decrease and stay
within their 16 bits, and nothing raises."""

from __future__ import annotations

import math

import can
from hypothesis import settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, invariant, rule

from ecu_emulator.bench.common import reference
from ecu_emulator.bench.ecu_node import EcuNode
from ecu_emulator.canbus import codec
from ecu_emulator.canbus.medium import FrameHandler
from ecu_emulator.canbus.vtime import PRIO_DELIVER, Scheduler
from ecu_emulator.config import DEFAULT
from ecu_emulator.ecu.factory import make_can_layer, make_ecu
from ecu_emulator.ecu.interface import EcuMode
from ecu_emulator.scenario import load_scenario

SENSORS = codec.message(codec.PLANT_SENSORS).frame_id
VALVE = codec.message(codec.VALVE_COMMAND).frame_id
T_US = 1000
ALLOWED = {
    (EcuMode.INIT, EcuMode.RUN),
    (EcuMode.INIT, EcuMode.DEGRADED),  # the first usable sample may already be missing
    (EcuMode.RUN, EcuMode.DEGRADED),
    (EcuMode.DEGRADED, EcuMode.RUN),
    (EcuMode.DEGRADED, EcuMode.FAULT),
    (EcuMode.FAULT, EcuMode.RUN),
}


class _Capture:
    """The bus as the node sees it: transmissions collected."""

    def __init__(self, sched: Scheduler) -> None:
        self.sched = sched
        self.sent: list[tuple[int, int, bytes]] = []
        self.bitrate = codec.BITRATE

    def attach(self, node: str, on_frame: FrameHandler) -> None:
        pass

    def transmit(self, sender: str, arbitration_id: int, data: bytes) -> None:
        self.sent.append((self.sched.now_us, arbitration_id, bytes(data)))


class EcuUnderFire(RuleBasedStateMachine):
    def __init__(self) -> None:
        super().__init__()
        self.sched = Scheduler()
        self.medium = _Capture(self.sched)
        sc = load_scenario("step")
        self.node = EcuNode(
            self.sched,
            self.medium,
            make_ecu("sil", DEFAULT, "PABESO", "DBLF-CFBC"),
            lambda t: reference(sc, t),
            can_layer=make_can_layer("sil"),
        )
        self.counter = 0
        self.t = 0
        self.checked = 0
        self.modes: list[int] = [int(EcuMode.INIT)]
        self.last_counters = self.node.counters

    def _deliver(self, fid: int, data: bytes, dt_us: int) -> None:
        self.t += dt_us
        msg = can.Message(arbitration_id=fid, data=data, is_extended_id=False)
        self.sched.at(self.t, lambda t: self.node.on_frame(t, msg, t), PRIO_DELIVER)
        self.sched.run_until(self.t)

    @rule(
        step=st.integers(1, 20),
        dt=st.integers(0, 5 * T_US),
        x=st.floats(-0.11, 0.11),
        pp=st.floats(0.0, 27e6),
        pr=st.floats(0.0, 27e6),
        cmd=st.integers(0, 15),
        age=st.one_of(st.none(), st.integers(0, 3000)),
    )
    def sensor_frame(self, step: int, dt: int, x: float, pp: float, pr: float, cmd: int, age: int | None) -> None:
        """A PlantSensors frame, its counter advanced by `step` (1: in sequence; >3: a jump)."""
        self.counter = (self.counter + step) % 16
        data = codec.encode_plant_sensors(x, pp, pr, self.counter, cmd_counter=cmd, cmd_age_us=age, saturate=True)
        self._deliver(SENSORS, data, dt)

    @rule(dt=st.integers(0, 3 * T_US), data=st.binary(min_size=0, max_size=8), fid=st.sampled_from([SENSORS, 0x123]))
    def garbage_frame(self, dt: int, data: bytes, fid: int) -> None:
        """A frame of any length and content, on the sensor id or another one."""
        self._deliver(fid, data, dt)

    @rule(dt=st.integers(T_US, 60 * T_US))
    def silence(self, dt: int) -> None:
        """Nothing arrives for a while: the ECU bridges, then falls back to its safe command."""
        self.t += dt
        self.sched.run_until(self.t)

    @invariant()
    def commands_are_sane(self) -> None:
        u_max, u_safe = DEFAULT.controller.u_max, DEFAULT.ecu.u_safe
        for _, fid, data in self.medium.sent[self.checked :]:
            if fid != VALVE:
                continue
            assert codec.decode(VALVE, data).accepted  # CRC and layout (no sequence state here)
            s = codec.DB.decode_message(VALVE, data, decode_choices=False)
            u, mode = float(s["u"]), int(s["mode"])
            assert math.isfinite(u)
            if mode == EcuMode.FAULT:
                assert abs(u - u_safe) <= 1e-9
            else:
                assert abs(u) <= u_max + 1e-9
        self.checked = len(self.medium.sent)

    @invariant()
    def modes_take_documented_transitions(self) -> None:
        for _, _, m in self.node.tasks.mode_changes[len(self.modes) - 1 :]:
            assert (EcuMode(self.modes[-1]), EcuMode(m)) in ALLOWED, (self.modes[-1], m)
            self.modes.append(m)

    @invariant()
    def counters_saturate(self) -> None:
        c = self.node.counters
        for name in c.field_names():
            now, before = getattr(c, name), getattr(self.last_counters, name)
            assert before <= now <= 65535, name
        self.last_counters = c

    @invariant()
    def horizon_is_bounded(self) -> None:
        out = self.node.last
        if out is not None:
            assert 0 <= out.horizon_us <= 20 * T_US  # the echo names commands of the last 16 slots


EcuUnderFire.TestCase.settings = settings(max_examples=25, stateful_step_count=40, deadline=None)
TestEcuUnderFire = EcuUnderFire.TestCase
