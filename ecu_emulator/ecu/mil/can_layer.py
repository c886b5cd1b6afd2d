"""``PyCanLayer``: the Python twin of the firmware's CAN layer (firmware/src/ecu_can.c), built on
the project's codec (cantools with the E2E profile 2 receiver). The MIL ECU uses it; the SIL ECU
runs the C itself (``ecu.sil.can_layer``). tests/test_ecu_can_c.py checks that both decide alike.
The checks and counters are described in ``ecu.interface``."""

from __future__ import annotations

import dataclasses

from ecu_emulator.canbus import codec
from ecu_emulator.ecu.interface import RxCounters, Sample
from plant_sim.sensors import Measurement

SENSORS_ID = codec.message(codec.PLANT_SENSORS).frame_id
X_MAX = 0.1  # m
# Pa; the top raw value is the sensor's clipping value (the true pressure is unknown)
P_MAX = (codec.raw_maximum(codec.PLANT_SENSORS, "P_p") - 1) * codec.resolution(codec.PLANT_SENSORS, "P_p")
Q_AGE = codec.resolution(codec.PLANT_SENSORS, "CmdAge")  # us
K_MAX = codec.signal_maximum(codec.ECU_STATUS2, "k")  # m, the largest k EcuStatus2 carries

_FIELD_OF_STATUS = {
    codec.RxStatus.CRC_ERROR: "crc_error",
    codec.RxStatus.REPEATED: "repeated",
    codec.RxStatus.WRONG_SEQUENCE: "wrong_sequence",
    codec.RxStatus.WRONG_DLC: "wrong_dlc",
}


class PyCanLayer:
    def __init__(self, stale_us: int = 3000) -> None:
        self.stale_us = stale_us
        self.rxs = codec.Receiver()
        self.tx = {n: codec.E2ESender(n) for n in (codec.VALVE_COMMAND, codec.ECU_STATUS1, codec.ECU_STATUS2)}
        self._cnt = RxCounters()
        self.sample: Sample | None = None
        self._release_counter = 0
        self._stale_latched = False

    @property
    def counters(self) -> RxCounters:
        return dataclasses.replace(self._cnt)

    def rx(self, t_us: int, frame_id: int, data: bytes) -> Sample | None:
        c = self._cnt
        f = self.rxs.decode(frame_id, data) if frame_id == SENSORS_ID else None
        if f is None:
            c.unknown_id += 1
            return None
        if not f.accepted:
            name = _FIELD_OF_STATUS[f.status]
            setattr(c, name, getattr(c, name) + 1)
            return None
        c.lost += f.lost
        s = f.signals
        x, pp, pr = float(s["x_L"]), float(s["P_p"]), float(s["P_r"])
        if abs(x) > X_MAX or not (0.0 <= pp <= P_MAX and 0.0 <= pr <= P_MAX):
            c.range += 1
            return None
        age = codec.cmd_age_us(round(float(s["CmdAge"]) / Q_AGE))
        self.sample = Sample(Measurement(x, pp, pr), int(f.counter or 0), t_us, int(s["CmdCounter"]), age)
        self._stale_latched = False
        return self.sample

    def latest(self) -> Sample | None:
        return self.sample

    def release(self, t_us: int) -> Sample | None:
        s = self.sample
        if s is None:
            return None
        if self._stale_latched or t_us - s.arrival_us > self.stale_us:
            self._cnt.stale += 1
            self._stale_latched = True
        self._release_counter = s.counter
        return s

    def pack_valve(self, u_A: float, mode: int, sensor_counter: int | None = None) -> bytes:
        sc = self._release_counter if sensor_counter is None else sensor_counter & 0x0F
        return self.tx[codec.VALVE_COMMAND].encode({"u": u_A, "mode": mode, "SensorCounter": sc}, saturate=True)

    def pack_status(self, mode: int, xi1: float, z4: float, w: float, k: float) -> tuple[bytes, bytes]:
        faults = self._cnt.status2_faults()
        s1 = self.tx[codec.ECU_STATUS1].encode({"mode": mode, "xi1": xi1, "z4": z4}, saturate=True)
        s2 = self.tx[codec.ECU_STATUS2].encode({"w_opt": w, "k": min(k, K_MAX), **faults}, saturate=True)
        return s1, s2
