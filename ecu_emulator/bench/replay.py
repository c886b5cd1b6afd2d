"""Re-simulation of a recorded bus log: feed its ``PlantSensors`` frames, at their recorded times,
into a fresh ECU and compare the ``ValveCommand`` frames it sends with the recorded ones."""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

import can

from ecu_emulator.bench.common import reference
from ecu_emulator.bench.ecu_node import EcuNode
from ecu_emulator.canbus import codec
from ecu_emulator.canbus.buslog import read_log
from ecu_emulator.canbus.medium import FrameHandler
from ecu_emulator.canbus.vtime import PRIO_DELIVER, EventScheduler, frame_duration_us, new_scheduler
from ecu_emulator.config import ParamSet
from ecu_emulator.ecu.factory import make_can_layer, make_ecu
from ecu_emulator.options import TIMINGS, choice
from ecu_emulator.scenario import Scenario

_SENSORS = codec.message(codec.PLANT_SENSORS).frame_id
_VALVE = codec.message(codec.VALVE_COMMAND).frame_id


def _deliver(node: EcuNode, msg: can.Message, sof_us: int, t_us: int) -> None:
    node.on_frame(t_us, msg, sof_us)


class _CaptureMedium:
    """Stands in for the bus (a ``canbus.medium.Medium``): the ECU's transmissions are collected,
    nothing is re-sent."""

    def __init__(self, bitrate: int) -> None:
        self.bitrate = bitrate
        self.sent: list[tuple[int, int, bytes]] = []
        self.sched: EventScheduler | None = None

    def attach(self, node: str, on_frame: FrameHandler) -> None:
        pass

    def transmit(self, sender: str, arbitration_id: int, data: bytes) -> None:
        assert self.sched is not None
        self.sent.append((self.sched.now_us, arbitration_id, bytes(data)))


@dataclass
class ReplayResult:
    sensor_frames: int
    recorded_commands: int
    replayed_commands: int
    compared: int
    identical: int
    max_abs_du_A: float
    first_mismatch: int | None

    @property
    def ok(self) -> bool:
        return self.compared > 0 and self.identical == self.compared


def replay(
    log: Path,
    sc: Scenario,
    ps: ParamSet,
    observer: str,
    controller: str,
    backend: str,
    timing: str = "exact",
    bitrate: int = codec.BITRATE,
) -> ReplayResult:
    tm = choice("timing", timing, TIMINGS)
    msgs = read_log(log)
    t0 = msgs[0].timestamp
    base = 0.0 if abs(t0) < 1e3 else t0  # ASC/BLF readers may add an absolute start time
    sched = new_scheduler()
    medium = _CaptureMedium(bitrate)
    medium.sched = sched
    algo = make_ecu(backend, ps, observer, controller)
    node = EcuNode(sched, medium, algo, lambda t: reference(sc, t), can_layer=make_can_layer(backend))
    recorded: list[bytes] = []
    n_sensors = 0
    for m in msgs:
        t_us = round((m.timestamp - base) * 1e6)
        if m.arbitration_id == _SENSORS:
            n_sensors += 1
            data = bytes(m.data)
            dur = frame_duration_us(tm, _SENSORS, data, bitrate)
            sched.at(t_us, functools.partial(_deliver, node, m, t_us - dur), PRIO_DELIVER)
        elif m.arbitration_id == _VALVE:
            recorded.append(bytes(m.data))
    # up to the last recorded frame (later releases would bridge slots the recording has no samples for)
    sched.run_until(round((msgs[-1].timestamp - base) * 1e6) + 1)
    replayed = [d for _, fid, d in medium.sent if fid == _VALVE]
    n = min(len(recorded), len(replayed))
    identical = 0
    max_du = 0.0
    first: int | None = None
    for i in range(n):
        if recorded[i] == replayed[i]:
            identical += 1
            continue
        if first is None:
            first = i
        a = codec.decode(_VALVE, recorded[i])
        b = codec.decode(_VALVE, replayed[i])
        if a.accepted and b.accepted:
            max_du = max(max_du, abs(float(a.signals["u"]) - float(b.signals["u"])))
    return ReplayResult(n_sensors, len(recorded), len(replayed), n, identical, max_du, first)
