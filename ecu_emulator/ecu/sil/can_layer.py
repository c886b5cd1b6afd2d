"""``CCanLayer``: the firmware's CAN layer (firmware/src/ecu_can.c) as the SIL ECU's ``CanLayer``:
receive checks, mailbox, staleness and frame packing run in the C that would be flashed, through
the SIL's one cffi binding (``ecu.sil.ffi``, shared with the ECU task).

Raw units at this boundary are the DBC's (x_L 0.2 um, pressures 400 Pa, u 1 nA, xi1 20 nm, z4
0.004 m/s^3, w_opt 1/16 rad/s, k 0.2 um): every scale is read from the DBC through the codec.
"""

from __future__ import annotations

from ecu_emulator.canbus import codec
from ecu_emulator.ecu.interface import RxCounters, Sample
from ecu_emulator.ecu.sil.ffi import Firmware, load_firmware, struct_reader
from plant_sim.sensors import Measurement

ACCEPTED = 0
Q_X = codec.resolution(codec.PLANT_SENSORS, "x_L")
Q_P = codec.resolution(codec.PLANT_SENSORS, "P_p")
Q_CMD_AGE = codec.resolution(codec.PLANT_SENSORS, "CmdAge")
Q_XI1 = codec.resolution(codec.ECU_STATUS1, "xi1")
Q_Z4 = codec.resolution(codec.ECU_STATUS1, "z4")
Q_W_OPT = codec.resolution(codec.ECU_STATUS2, "w_opt")
Q_K = codec.resolution(codec.ECU_STATUS2, "k")
K_MAX = codec.signal_maximum(codec.ECU_STATUS2, "k")
U32 = 1 << 32
I32_MAX = 2**31 - 1
I32_MIN = -(2**31)
_COUNTER_FIELDS = RxCounters.field_names()


def _raw(v: float, q: float) -> int:
    return max(-(2**31), min(2**31 - 1, round(v / q)))


class CCanLayer:
    def __init__(self, stale_us: int = 3000, fw: Firmware | None = None) -> None:
        self.fw = fw if fw is not None else load_firmware()
        self.ffi, self.lib = self.fw.ffi, self.fw.lib
        cfg = self.ffi.new("ecu_can_config_t *")
        self.lib.ecu_can_default_config(cfg)
        cfg.stale_timeout_us = stale_us
        self.ecu = self.ffi.new("ecu_can_t *")
        if self.lib.ecu_can_init(self.ecu, cfg) != 0:
            raise RuntimeError("ecu_can_init refused the configuration")
        if self.ecu.cfg.stale_timeout_us != stale_us:  # a cdef that drifted from the library
            raise RuntimeError("ecu_can_t layout of the cdef does not match the library")
        self._out = self.ffi.new("uint8_t[8]")
        self._out_bytes = self.ffi.buffer(self._out)  # [:] is bytes, 5 times faster than bytes(cdata)
        # the arrival of the mailbox's sample: set with each accepted frame, by rx or by a caller
        # that passes frames to ecu_can_rx itself (the bench's C path of the ECU node)
        self.arrival_us = 0
        self._latest: Sample | None = None  # the mailbox as a Sample, built for _latest_seq
        self._latest_seq = 0
        self._read_mailbox = struct_reader(
            self.ffi,
            self.ffi.addressof(self.ecu, "mailbox"),
            ("x_l_raw", "p_p_raw", "p_r_raw", "counter", "cmd_counter", "cmd_age_raw", "seq", "valid"),
        )

    @property
    def counters(self) -> RxCounters:
        c = self.ecu.cnt
        return RxCounters(**{name: int(getattr(c, name)) for name in _COUNTER_FIELDS})

    def rx(self, t_us: int, frame_id: int, data: bytes) -> Sample | None:
        n = len(data)
        buf = data if n == 8 else (data + bytes(8))[:8]  # the C reads 8 bytes (checks the DLC first)
        if self.lib.ecu_can_rx(self.ecu, frame_id, n & 0xFF, buf, t_us % U32) != ACCEPTED:
            return None
        self.arrival_us = t_us
        return self.latest()

    def latest(self) -> Sample | None:
        """The mailbox's sample in SI (None before the first), arrived at ``arrival_us``; built
        once per accepted sample (the mailbox's ``seq`` changes with each)."""
        x, pp, pr, counter, cmd_counter, age, seq, valid = self._read_mailbox()
        if not valid:
            return None
        if seq != self._latest_seq or self._latest is None:
            age_us = None if age >= codec.CMD_AGE_UNKNOWN else int(age * Q_CMD_AGE)  # codec.cmd_age_us, inline
            m = Measurement(x * Q_X, pp * Q_P, pr * Q_P)
            self._latest = Sample(m, counter, self.arrival_us, cmd_counter, age_us)
            self._latest_seq = seq
        return self._latest

    def release(self, t_us: int) -> Sample | None:
        self.lib.ecu_can_note_release(self.ecu, t_us % U32)
        return self.latest()

    def pack_valve(self, u_A: float, mode: int, sensor_counter: int | None = None) -> bytes:
        u_nA = round(u_A * 1e9)  # saturated to int32 (comparisons: cheaper than min/max calls)
        if u_nA > I32_MAX:
            u_nA = I32_MAX
        elif u_nA < I32_MIN:
            u_nA = I32_MIN
        if sensor_counter is not None:
            self.lib.ecu_can_set_sensor_counter(self.ecu, sensor_counter & 0x0F)
        self.lib.ecu_can_pack_valve_command(self.ecu, u_nA, mode, self._out)
        frame: bytes = self._out_bytes[:]
        return frame

    def pack_status(self, mode: int, xi1: float, z4: float, w: float, k: float) -> tuple[bytes, bytes]:
        self.lib.ecu_can_pack_status1(self.ecu, mode, _raw(xi1, Q_XI1), _raw(z4, Q_Z4), self._out)
        s1 = self._out_bytes[:]
        self.lib.ecu_can_pack_status2(self.ecu, _raw(w, Q_W_OPT), _raw(min(k, K_MAX), Q_K), self._out)
        return s1, self._out_bytes[:]
