"""The plant node's side of the DBC codec: ``PlantSensors`` out (saturated, E2E-protected) and
``ValveCommand`` in (checked, with the E2E receiver's counter state), behind one small protocol.

- ``PyPlantCodec``: the project's codec (``canbus.codec``: cantools + ``cantools.autosar``), the
  reference;
- ``CPlantCodec``: the generated C codec (``firmware/generated/aseha.c``) and the firmware's E2E
  (``firmware/src/e2e_p02.c``) through the SIL's one loader (``ecu.sil.ffi``), called by the
  host-only helpers of ``firmware/host/bench_can.c``. The scaling, rounding and saturation of
  each signal are cantools' own formulas on the DBC's numbers (read here, applied in C:
  clamp, then round half to even of the same double, ``bench_plant_sensors_encode_si``; a NaN
  goes to the reference's check, which names the signal), the alive-counter
  sequence is the same ``codec.E2EReceiver``, and any frame the C does not accept (unknown id,
  DLC, CRC) is decoded by the reference itself, so its status and reason are the reference's.
  ``tests/test_plant_codec.py`` shows both byte for byte identical.
"""

from __future__ import annotations

import math
from typing import Any, Protocol

from ecu_emulator.canbus import codec
from ecu_emulator.ecu.sil.ffi import Firmware

_SENSORS = codec.message(codec.PLANT_SENSORS)
_VALVE = codec.message(codec.VALVE_COMMAND)
VALVE_ID = _VALVE.frame_id
SENSORS_ID = _SENSORS.frame_id
_OK = codec.RxStatus.OK
_E2E_OK = codec.E2EStatus.OK
_Q_CMD_AGE = codec.resolution(codec.PLANT_SENSORS, "CmdAge")  # us, as codec.cmd_age_raw uses it


class PlantCodec(Protocol):
    def encode_sensors(self, x_L: float, P_p: float, P_r: float, cmd_counter: int, cmd_age_us: float | None) -> bytes:
        """The next ``PlantSensors`` frame (alive counter + 1), every value saturated to its range."""
        ...

    @property
    def counter(self) -> int:
        """The alive counter of the last frame encoded (0 before the first)."""
        ...

    def decode(self, frame_id: int, data: bytes) -> codec.DecodedFrame:
        """One received frame, checked as ``codec.Receiver.decode`` does (E2E state kept)."""
        ...

    def decode_command(self, frame_id: int, data: bytes) -> Command | codec.DecodedFrame:
        """``decode``, with an accepted ``ValveCommand`` given as its ``Command`` (what the valve
        needs, without the record); any other outcome as ``decode``'s record."""
        ...


Command = tuple[float, int, int, int]
"""An accepted ``ValveCommand``: (u in A, mode, SensorCounter, frames lost before it)."""


def command_of(f: codec.DecodedFrame) -> Command | codec.DecodedFrame:
    """``decode_command``'s answer from ``decode``'s."""
    if not f.accepted:
        return f
    s = f.signals
    return float(s["u"]), int(s["mode"]), int(s["SensorCounter"]), f.lost


class PyPlantCodec:
    """The reference: ``codec.encode_plant_sensors`` and ``codec.Receiver``."""

    def __init__(self) -> None:
        self.tx = codec.E2ESender(codec.PLANT_SENSORS)
        self.rx = codec.Receiver()

    @property
    def counter(self) -> int:
        return self.tx.counter

    def encode_sensors(self, x_L: float, P_p: float, P_r: float, cmd_counter: int, cmd_age_us: float | None) -> bytes:
        return codec.encode_plant_sensors(
            x_L, P_p, P_r, self.tx.next_counter(), cmd_counter=cmd_counter, cmd_age_us=cmd_age_us, saturate=True
        )

    def decode_command(self, frame_id: int, data: bytes) -> Command | codec.DecodedFrame:
        return command_of(self.decode(frame_id, data))

    def decode(self, frame_id: int, data: bytes) -> codec.DecodedFrame:
        return self.rx.decode(frame_id, data)


class _Scaling:
    """cantools' physical -> raw of one signal, saturated to the DBC range (``codec.encode``'s
    ``saturate=True``): clamp, then round((v - offset) / scale), ties to even."""

    def __init__(self, msg: Any, name: str) -> None:
        sig = msg.get_signal_by_name(name)
        self.name = name
        self.lo = float(sig.minimum)
        self.hi = float(sig.maximum)
        self.scale: float = sig.scale  # cantools' own numbers (an int for an integer scale)
        self.offset: float = sig.offset
        self.unit = sig.unit or ""

    def raw(self, value: float) -> int:
        v = float(value)
        if math.isnan(v):
            raise codec.SignalRangeError(codec.PLANT_SENSORS, self.name, v, self.lo, self.hi, self.unit)
        v = self.lo if v < self.lo else (self.hi if v > self.hi else v)
        return round((v - self.offset) / self.scale)


class CPlantCodec:
    """The same frames through the generated C codec and the firmware's E2E (see module doc)."""

    def __init__(self, fw: Firmware) -> None:
        self.ffi, self.lib = fw.ffi, fw.lib
        self._encode = fw.lib.bench_plant_sensors_encode_si
        self._decode = fw.lib.bench_valve_command_decode
        self._ok = fw.macros["BENCH_VALVE_OK"]
        self._out = self.ffi.new("uint8_t[8]")
        self._out_bytes = self.ffi.buffer(self._out)  # [:] is bytes, 5 times faster than bytes(cdata)
        self._u = self.ffi.new("int32_t *")
        # mode, SensorCounter and the alive counter, side by side: read as one bytes object
        self._small = self.ffi.new("uint8_t[3]")
        self._mode, self._sc, self._ctr = self._small + 0, self._small + 1, self._small + 2
        self._small_bytes = self.ffi.buffer(self._small)
        self._x = _Scaling(_SENSORS, "x_L")
        self._pp = _Scaling(_SENSORS, "P_p")
        self._pr = _Scaling(_SENSORS, "P_r")
        self._cc = _Scaling(_SENSORS, "CmdCounter")
        self._scalings = self.ffi.new(
            "bench_scaling_t[4]", [(c.lo, c.hi, c.scale, c.offset) for c in (self._x, self._pp, self._pr, self._cc)]
        )
        u = _VALVE.get_signal_by_name("u")
        self._u_scale, self._u_offset = u.scale, u.offset
        # the alive counter of the last frame encoded (0 before the first), kept as
        # codec.E2ESender keeps it: a plain attribute, read by the plant node every sample
        self.counter = 0
        self.rx = codec.Receiver()
        self._valve_rx = self.rx[codec.VALVE_COMMAND]

    def encode_sensors(self, x_L: float, P_p: float, P_r: float, cmd_counter: int, cmd_age_us: float | None) -> bytes:
        # E2ESender.next_counter and codec.cmd_age_raw, inline (once per period; the frames
        # equal PyPlantCodec's, which calls them: tests/test_plant_codec.py)
        self.counter = counter = (self.counter + 1) % codec.COUNTER_MODULO
        if cmd_age_us is None:
            age = codec.CMD_AGE_UNKNOWN
        else:
            age = int(max(cmd_age_us, 0.0) / _Q_CMD_AGE + 0.5)
            if age > codec.CMD_AGE_UNKNOWN:
                age = codec.CMD_AGE_UNKNOWN
        if self._encode(self._scalings, x_L, P_p, P_r, cmd_counter, age, counter, self._out):
            for sc, v in ((self._x, x_L), (self._pp, P_p), (self._pr, P_r), (self._cc, cmd_counter)):
                sc.raw(v)  # a NaN: the reference's error names the signal
        frame: bytes = self._out_bytes[:]
        return frame

    def _check(self, frame_id: int, data: bytes) -> tuple[codec.RxStatus, int, str] | codec.DecodedFrame:
        """The C's checks (id, DLC, CRC) and the E2E counter of one frame: (status, lost, reason)
        for an accepted ValveCommand, whose values the C left in its buffers; else the record of a
        refusal (a frame the C does not accept: the reference's own words)."""
        if frame_id != VALVE_ID or self._decode(data, len(data), self._u, self._mode, self._sc, self._ctr) != self._ok:
            return self.rx.decode(frame_id, data)  # not a ValveCommand, or rejected: the reference's words
        ctr = self._small_bytes[:][2]  # (a buffer item is a bytes object; of bytes, an int)
        status, lost, reason = codec.sequence_status(codec.VALVE_COMMAND, ctr, self._valve_rx)
        if status is not _OK and not status.accepted:
            return codec.DecodedFrame(frame_id, codec.VALVE_COMMAND, status, {}, ctr, 0, reason)
        return status, lost, reason

    def decode(self, frame_id: int, data: bytes) -> codec.DecodedFrame:
        r = self._check(frame_id, data)
        if not isinstance(r, tuple):
            return r
        status, lost, reason = r
        mode, sc, ctr = self._small_bytes[:]
        signals = {"SensorCounter": sc, "u": self._u[0] * self._u_scale + self._u_offset, "mode": mode}
        return codec.DecodedFrame(frame_id, codec.VALVE_COMMAND, status, signals, ctr, lost, reason)

    def decode_command(self, frame_id: int, data: bytes) -> Command | codec.DecodedFrame:
        """``decode``'s outcome without its record for an accepted command (the same numbers:
        ``u`` is the same double, the integers the same); ``_check`` inline (once per period)."""
        if frame_id != VALVE_ID or self._decode(data, len(data), self._u, self._mode, self._sc, self._ctr) != self._ok:
            return self.rx.decode(frame_id, data)
        mode, sc, ctr = self._small_bytes[:]
        rx = self._valve_rx
        last = rx.last_valid_counter
        if last is not None and ctr == (last + 1) % codec.COUNTER_MODULO:
            # sequence_status's usual case (delta 1: OK, nothing lost), inline
            rx.last_valid_counter, rx.lost_data, rx.status = ctr, 0, _E2E_OK
            return float(self._u[0] * self._u_scale + self._u_offset), mode, sc, 0
        status, lost, reason = codec.sequence_status(codec.VALVE_COMMAND, ctr, rx)
        if status is not _OK and not status.accepted:
            return codec.DecodedFrame(frame_id, codec.VALVE_COMMAND, status, {}, ctr, 0, reason)
        return float(self._u[0] * self._u_scale + self._u_offset), mode, sc, lost
