"""The project's single CAN codec: ``dbc/aseha.dbc`` through cantools, with AUTOSAR E2E Profile 2.

Every frame the plant node and the ECU node put on the bus is built by :func:`encode` (or one of
the typed ``encode_*`` helpers) and read back by :func:`decode` / :class:`Receiver`.

E2E protection (AUTOSAR E2E Profile 2, "E2E_P02"), identical for every message of the DBC:

- byte 0 = CRC-8H2F (polynomial 0x2F, init 0xFF, xor-out 0xFF) over bytes 1..7 followed by one
  Data ID byte; byte 1 bits 0..3 = the alive counter (0..15, +1 per frame, wrapping);
- the Data ID is ``DataIDList[counter]``, a 16-entry list per message stored in the DBC message
  attribute ``E2EDataIDList`` (lists are pairwise disjoint, so a frame can never pass the CRC
  check of another message);
- the receiver accepts a counter that advanced by 1..``E2EMaxDeltaCounter`` (DBC attribute)
  since the last accepted frame, rejects a repeated counter (sender frozen or duplicated frame)
  and a larger jump (lost frames / wrong sequence, after which it re-synchronises on the
  received counter); a CRC mismatch leaves its state unchanged. See :class:`E2EReceiver`.

The CRC itself is computed with ``cantools.autosar.end_to_end`` (``compute_profile2_crc`` with
an explicit Data ID), the independent reference the C implementation ``firmware/src/e2e_p02.c``
is tested against.

Out-of-range physical values: :func:`encode` raises :class:`SignalRangeError` naming the message
and the signal, unless ``saturate=True`` is given, in which case the value is clamped to the
signal's DBC range ``[minimum, maximum]`` (which is exactly the range its raw field can carry).
NaN always raises. The plant node should saturate (a real sensor clips), the ECU should not need
to (its firmware saturates its own outputs).
"""

from __future__ import annotations

import enum
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Final, NamedTuple

import cantools
from cantools.autosar.end_to_end import compute_profile2_crc
from cantools.database.can import Database, Message, Signal

from plant_sim.value_type import value_type

DBC_PATH: Final[Path] = Path(__file__).resolve().parents[2] / "dbc" / "aseha.dbc"

CRC_SIGNAL: Final = "CRC"
COUNTER_SIGNAL: Final = "Counter"
E2E_SIGNALS: Final = frozenset({CRC_SIGNAL, COUNTER_SIGNAL})
COUNTER_MODULO: Final = 16
DATA_ID_LIST_LENGTH: Final = 16

SignalValue = float | int | str


class EcuMode(enum.IntEnum):
    """The ``mode`` signal's VAL_ table (checked against the DBC when it is loaded)."""

    INIT = 0
    RUN = 1
    DEGRADED = 2
    FAULT = 3


class E2EStatus(enum.IntEnum):
    """Result of one Profile-2 check; the values equal ``e2e_p02_status_t`` in ``e2e_p02.h``."""

    OK = 0  # counter advanced by exactly 1
    INITIAL = 1  # first CRC-valid frame since init/reset: no reference counter yet (accepted)
    OK_SOME_LOST = 2  # counter advanced by 2..max_delta_counter: frames lost, data accepted
    REPEATED = 3  # same counter as the last accepted frame: frozen sender / duplicate (rejected)
    WRONG_SEQUENCE = 4  # jump beyond max_delta_counter (rejected; receiver re-synchronises)
    ERROR = 5  # CRC mismatch (rejected; receiver state unchanged)

    @property
    def accepted(self) -> bool:
        return self in (E2EStatus.OK, E2EStatus.INITIAL, E2EStatus.OK_SOME_LOST)


class RxStatus(enum.Enum):
    """Outcome of :func:`decode` for one received frame."""

    OK = "ok"
    INITIAL = "initial"
    OK_SOME_LOST = "ok_some_lost"
    CRC_OK = "crc_ok"  # DLC and CRC right; no E2EReceiver given, counter sequence not checked
    REPEATED = "repeated"
    WRONG_SEQUENCE = "wrong_sequence"
    CRC_ERROR = "crc_error"
    WRONG_DLC = "wrong_dlc"
    UNKNOWN_ID = "unknown_id"

    @property
    def accepted(self) -> bool:
        return self in _ACCEPTED_RX


# a tuple: members compare by identity in C, where a set would hash each through Enum.__hash__
_ACCEPTED_RX: Final = (RxStatus.OK, RxStatus.INITIAL, RxStatus.OK_SOME_LOST, RxStatus.CRC_OK)
_RX_OF_E2E: Final = {
    E2EStatus.OK: RxStatus.OK,
    E2EStatus.INITIAL: RxStatus.INITIAL,
    E2EStatus.OK_SOME_LOST: RxStatus.OK_SOME_LOST,
    E2EStatus.REPEATED: RxStatus.REPEATED,
    E2EStatus.WRONG_SEQUENCE: RxStatus.WRONG_SEQUENCE,
    E2EStatus.ERROR: RxStatus.CRC_ERROR,
}


class CodecError(ValueError):
    """Anything the codec refuses: unknown message or signal, bad counter, bad value."""


class SignalRangeError(CodecError):
    """A physical value outside its signal's DBC range (or NaN)."""

    def __init__(self, message: str, signal: str, value: float, minimum: float, maximum: float, unit: str) -> None:
        self.message = message
        self.signal = signal
        self.value = value
        self.minimum = minimum
        self.maximum = maximum
        super().__init__(
            f"{message}.{signal} = {value!r} {unit} is outside the signal's range "
            f"[{minimum!r}, {maximum!r}] {unit} (pass saturate=True to clamp)"
        )


class FrameRejectedError(CodecError):
    """Raised by the typed ``decode_*`` helpers for a frame that :func:`decode` did not accept."""

    def __init__(self, frame: DecodedFrame) -> None:
        self.frame = frame
        super().__init__(frame.reason)


@dataclass(frozen=True, slots=True)
class E2EConfig:
    """E2E Profile 2 parameters of one message, from its DBC attributes."""

    message: str
    frame_id: int
    data_id_list: tuple[int, ...]  # 16 Data IDs, selected by the alive counter
    data_length: int  # protected bytes (the whole frame, CRC and counter included)
    max_delta_counter: int  # largest accepted counter increment (1..15)

    def data_id(self, counter: int) -> int:
        return self.data_id_list[counter & 0x0F]


# --------------------------------------------------------------------------- database


def _attr(msg: Message, name: str) -> object:
    if msg.dbc is None or name not in msg.dbc.attributes:
        raise CodecError(f"{DBC_PATH.name}: message {msg.name} has no attribute {name}")
    return msg.dbc.attributes[name].value


def _load_e2e(msg: Message) -> E2EConfig:
    profile = _attr(msg, "E2EProfile")
    if profile != "P02":
        raise CodecError(f"{msg.name}: E2EProfile {profile!r}, only 'P02' is supported")
    ids = tuple(int(s, 0) for s in str(_attr(msg, "E2EDataIDList")).split(","))
    if len(ids) != DATA_ID_LIST_LENGTH or not all(0 <= i <= 0xFF for i in ids):
        raise CodecError(f"{msg.name}: E2EDataIDList must hold 16 byte values, got {ids}")
    max_delta = _attr(msg, "E2EMaxDeltaCounter")
    if not isinstance(max_delta, int) or not 1 <= max_delta <= COUNTER_MODULO - 1:
        raise CodecError(f"{msg.name}: E2EMaxDeltaCounter must be an int in 1..15, got {max_delta!r}")
    for sig, start, length in ((CRC_SIGNAL, 0, 8), (COUNTER_SIGNAL, 8, 4)):
        s = msg.get_signal_by_name(sig)
        if (s.start, s.length, s.byte_order, s.is_signed) != (start, length, "little_endian", False):
            raise CodecError(f"{msg.name}.{sig}: not at the Profile-2 position (bit {start}, {length} bits)")
    return E2EConfig(msg.name, msg.frame_id, ids, msg.length, max_delta)


def load_database(path: Path = DBC_PATH) -> Database:
    """Load and check the DBC (strict); the module loads :data:`DBC_PATH` once into :data:`DB`."""
    db = cantools.database.load_file(str(path), strict=True)
    if not isinstance(db, Database):
        raise CodecError(f"{path}: not a CAN database")
    for msg in db.messages:
        if msg.is_extended_frame or msg.is_fd or msg.length != 8:
            raise CodecError(f"{msg.name}: every frame must be a classic 11-bit frame with DLC 8")
        for sig in msg.signals:
            if sig.choices is not None and sig.name == "mode":
                table = {int(k): str(v) for k, v in sig.choices.items()}
                if table != {m.value: m.name for m in EcuMode}:
                    raise CodecError(f"{msg.name}.mode: VAL_ table {table} differs from EcuMode")
    return db


DB: Final[Database] = load_database()
E2E: Final[Mapping[str, E2EConfig]] = {m.name: _load_e2e(m) for m in DB.messages}
_BY_NAME: Final[dict[str, Message]] = {m.name: m for m in DB.messages}
_BY_ID: Final[dict[int, Message]] = {m.frame_id: m for m in DB.messages}
BITRATE: Final[int] = int(DB.buses[0].baudrate or 500_000) if DB.buses else 500_000

PLANT_SENSORS: Final = "PlantSensors"
VALVE_COMMAND: Final = "ValveCommand"
ECU_STATUS1: Final = "EcuStatus1"
ECU_STATUS2: Final = "EcuStatus2"


def message(name_or_id: str | int) -> Message:
    """The cantools message by name or frame id; :class:`CodecError` if there is none."""
    found = _BY_NAME.get(name_or_id) if isinstance(name_or_id, str) else _BY_ID.get(name_or_id)
    if found is None:
        known = ", ".join(f"{m.name} (0x{m.frame_id:03X})" for m in DB.messages)
        shown = name_or_id if isinstance(name_or_id, str) else f"0x{name_or_id:03X}"
        raise CodecError(f"unknown CAN message {shown}; the DBC has {known}")
    return found


def payload_signals(name: str) -> tuple[Signal, ...]:
    """The signals of a message that the caller supplies (all but CRC and Counter)."""
    return tuple(s for s in message(name).signals if s.name not in E2E_SIGNALS)


def resolution(name: str, signal: str) -> float:
    """Quantization step ``q`` (the DBC scale) of a signal, in its physical unit."""
    return float(message(name).get_signal_by_name(signal).scale)


def signal_maximum(name: str, signal: str) -> float:
    """The DBC maximum of a signal, in its physical unit."""
    hi = message(name).get_signal_by_name(signal).maximum
    if hi is None:
        raise CodecError(f"{name}.{signal} has no maximum in the DBC")
    return float(hi)


def raw_maximum(name: str, signal: str) -> int:
    """The largest raw value of an unsigned signal (2^length - 1)."""
    return (1 << message(name).get_signal_by_name(signal).length) - 1


CMD_AGE_UNKNOWN = 15  # PlantSensors.CmdAge raw value: unknown (1856 us or more, or no command yet)
_Q_CMD_AGE: Final = resolution(PLANT_SENSORS, "CmdAge")  # us, read once (both nodes use it every frame)


def cmd_age_raw(age_us: float | None) -> int:
    """PlantSensors.CmdAge of a command in effect for ``age_us`` (None: no command yet):
    rounded to its 128 us step; 1856 us or more is the 'unknown' value 15."""
    if age_us is None:
        return CMD_AGE_UNKNOWN
    return min(CMD_AGE_UNKNOWN, int(max(age_us, 0.0) / _Q_CMD_AGE + 0.5))


def cmd_age_us(raw: int) -> int | None:
    """The age a CmdAge raw value stands for, us (None for 'unknown')."""
    if raw >= CMD_AGE_UNKNOWN:
        return None
    return int(raw * _Q_CMD_AGE)


# --------------------------------------------------------------------------- E2E Profile 2


def _check_counter(counter: int) -> int:
    if isinstance(counter, bool) or not isinstance(counter, int) or not 0 <= counter < COUNTER_MODULO:
        raise CodecError(f"E2E alive counter must be an int in 0..15, got {counter!r}")
    return counter


def compute_crc(name: str, data: bytes | bytearray) -> int:
    """Profile-2 CRC of a frame of message ``name`` (byte 0 ignored), by cantools."""
    cfg = E2E[message(name).name]
    crc = compute_profile2_crc(bytes(data[: cfg.data_length]), cfg.data_id(data[1]))
    assert crc is not None
    return crc


def protect(name: str, data: bytes | bytearray, counter: int) -> bytes:
    """Write ``counter`` into byte 1 bits 0..3 and the Profile-2 CRC into byte 0."""
    buf = bytearray(data)
    buf[1] = (buf[1] & 0xF0) | _check_counter(counter)
    buf[0] = compute_crc(name, buf)
    return bytes(buf)


@dataclass(slots=True)
class E2EReceiver:
    """Receive-side state of one message (the Python twin of ``e2e_p02_rx_t`` + ``e2e_p02_check``).

    :meth:`check_frame` does the complete check of one received frame (CRC, then the counter),
    :meth:`check_counter` only the sequence part for a frame whose CRC is already verified.
    Counter rule, with ``delta = (counter - last_valid_counter) mod 16``:
    first frame → INITIAL; 0 → REPEATED; 1 → OK; 2..max_delta_counter → OK_SOME_LOST
    (``lost_data = delta - 1``); larger → WRONG_SEQUENCE and ``last_valid_counter = counter``
    (re-synchronisation: the next frame with delta 1 is OK again). REPEATED and ERROR leave the
    state unchanged. This is AUTOSAR's E2E_P02Check without the NONEWDATA and SYNC phases.
    """

    message: str
    max_delta_counter: int = -1  # -1: the message's E2EMaxDeltaCounter from the DBC
    last_valid_counter: int | None = field(default=None, init=False)
    lost_data: int = field(default=0, init=False)
    status: E2EStatus | None = field(default=None, init=False)

    def __post_init__(self) -> None:
        cfg = E2E[message(self.message).name]
        if self.max_delta_counter == -1:
            self.max_delta_counter = cfg.max_delta_counter
        if not 1 <= self.max_delta_counter <= COUNTER_MODULO - 1:
            raise CodecError(f"max_delta_counter must be in 1..15, got {self.max_delta_counter}")

    @property
    def config(self) -> E2EConfig:
        return E2E[self.message]

    def reset(self) -> None:
        self.last_valid_counter = None
        self.lost_data = 0
        self.status = None

    def check_counter(self, counter: int) -> E2EStatus:
        _check_counter(counter)
        if self.last_valid_counter is None:
            self.last_valid_counter, self.lost_data, st = counter, 0, E2EStatus.INITIAL
        else:
            delta = (counter - self.last_valid_counter) % COUNTER_MODULO
            if delta == 0:
                st = E2EStatus.REPEATED
            elif delta <= self.max_delta_counter:
                self.last_valid_counter, self.lost_data = counter, delta - 1
                st = E2EStatus.OK if delta == 1 else E2EStatus.OK_SOME_LOST
            else:
                self.last_valid_counter, self.lost_data = counter, 0
                st = E2EStatus.WRONG_SEQUENCE
        self.status = st
        return st

    def check_frame(self, data: bytes | bytearray) -> E2EStatus:
        if len(data) < self.config.data_length or data[0] != compute_crc(self.message, data):
            self.status = E2EStatus.ERROR
            return E2EStatus.ERROR
        return self.check_counter(data[1] & 0x0F)


@dataclass(slots=True)
class E2ESender:
    """Send-side state of one message: like AUTOSAR E2E_P02Protect the counter is incremented
    (mod 16) *before* each frame, so the first frame after construction carries ``counter + 1``."""

    message: str
    counter: int = 0

    def next_counter(self) -> int:
        self.counter = (self.counter + 1) % COUNTER_MODULO
        return self.counter

    def encode(self, signals: Mapping[str, SignalValue], *, saturate: bool = False) -> bytes:
        return encode(self.message, signals, self.next_counter(), saturate=saturate)


# --------------------------------------------------------------------------- encode / decode


def _physical(msg: Message, sig: Signal, value: SignalValue, saturate: bool) -> float | int:
    if isinstance(value, str):
        inverse = {str(v): int(k) for k, v in (sig.choices or {}).items()}
        if value not in inverse:
            raise CodecError(f"{msg.name}.{sig.name}: {value!r} is not one of {sorted(inverse)}")
        return inverse[value]
    v = float(value)
    lo = float(sig.minimum) if sig.minimum is not None else -math.inf
    hi = float(sig.maximum) if sig.maximum is not None else math.inf
    if math.isnan(v) or (not lo <= v <= hi and not saturate):
        raise SignalRangeError(msg.name, sig.name, v, lo, hi, sig.unit or "")
    v = min(max(v, lo), hi)
    return round(v) if sig.scale == 1 and sig.offset == 0 else v


def encode(name: str, signals: Mapping[str, SignalValue], counter: int, *, saturate: bool = False) -> bytes:
    """Encode and E2E-protect one frame of message ``name``.

    ``signals`` maps every payload signal (all but CRC and Counter) to its physical value (an
    enum signal also takes its VAL_ name or an :class:`EcuMode`). Missing or unknown signals,
    a counter outside 0..15 and (without ``saturate``) values outside the DBC range raise
    :class:`CodecError` / :class:`SignalRangeError`. Unused bits are 0.
    """
    msg = message(name)
    _check_counter(counter)
    wanted = {s.name for s in payload_signals(msg.name)}
    given = set(signals)
    if given != wanted:
        parts = []
        if wanted - given:
            parts.append(f"missing {sorted(wanted - given)}")
        if given - wanted:
            parts.append(f"unknown {sorted(given - wanted)}")
        raise CodecError(f"{msg.name}: {'; '.join(parts)} signal(s); it carries {sorted(wanted)}")
    values: dict[str, float | int] = {CRC_SIGNAL: 0, COUNTER_SIGNAL: counter}
    for sig in msg.signals:
        if sig.name not in E2E_SIGNALS:
            values[sig.name] = _physical(msg, sig, signals[sig.name], saturate)
    # The checks above are those of cantools' strict mode (exact signal set, DBC ranges), done
    # once here with clear messages; strict=False saves a second pass (7 of 11 µs per frame).
    data = msg.encode(values, scaling=True, padding=False, strict=False)
    return protect(msg.name, data, counter)


@value_type
class DecodedFrame:
    """One received frame. ``signals`` (physical values, enums as ints, without CRC and Counter)
    is filled only when the frame is accepted (``status.accepted``); ``counter`` whenever the CRC
    was right; ``reason`` says in words why a frame was rejected."""

    frame_id: int
    name: str | None
    status: RxStatus
    signals: Mapping[str, float | int]
    counter: int | None = None
    lost: int = 0  # frames lost before this one (OK_SOME_LOST)
    reason: str = ""

    @property
    def accepted(self) -> bool:
        return self.status.accepted


def sequence_status(name: str, counter: int, receiver: E2EReceiver | None) -> tuple[RxStatus, int, str]:
    """The alive-counter part of :func:`decode` for a frame of message ``name`` whose DLC and CRC
    are right: (status, frames lost, reason); ``receiver`` (None: not checked) is updated."""
    if receiver is None:
        return RxStatus.CRC_OK, 0, ""
    last = receiver.last_valid_counter
    if last is not None and type(counter) is int and counter == (last + 1) % COUNTER_MODULO:
        # the usual case, delta 1, as check_counter takes it (an int in range), without its
        # two calls
        receiver.last_valid_counter, receiver.lost_data, receiver.status = counter, 0, E2EStatus.OK
        return RxStatus.OK, 0, ""
    e2e = receiver.check_counter(counter)
    lost = receiver.lost_data
    if e2e is E2EStatus.OK:  # the usual case, without hashing an enum
        return RxStatus.OK, lost, ""
    if e2e is E2EStatus.INITIAL:
        return RxStatus.INITIAL, lost, ""
    reason = {
        E2EStatus.OK_SOME_LOST: f"{name}: counter {last} -> {counter}, {lost} frame(s) lost",
        E2EStatus.REPEATED: f"{name}: counter {counter} repeated (frozen sender or duplicate)",
        E2EStatus.WRONG_SEQUENCE: (
            f"{name}: counter {last} -> {counter} jumps by more than {receiver.max_delta_counter}; re-synchronised"
        ),
    }[e2e]
    return _RX_OF_E2E[e2e], lost, reason


def decode(frame_id: int, data: bytes | bytearray, receiver: E2EReceiver | None = None) -> DecodedFrame:
    """Check and decode one received frame: known id, DLC, CRC, and with ``receiver`` (the
    :class:`E2EReceiver` of that message) the alive-counter sequence. Never raises for a bad
    frame: the status and reason say what was wrong."""
    msg = _BY_ID.get(frame_id)
    if msg is None:
        return DecodedFrame(frame_id, None, RxStatus.UNKNOWN_ID, {}, reason=f"unknown frame id 0x{frame_id:03X}")
    if receiver is not None and receiver.message != msg.name:
        raise CodecError(f"E2EReceiver of {receiver.message} given for a {msg.name} frame")
    cfg = E2E[msg.name]
    if len(data) != msg.length:
        return DecodedFrame(
            frame_id, msg.name, RxStatus.WRONG_DLC, {}, reason=f"{msg.name}: DLC {len(data)}, expected {msg.length}"
        )
    crc = compute_crc(msg.name, data)
    counter = data[1] & 0x0F
    if data[0] != crc:
        if receiver is not None:
            receiver.status = E2EStatus.ERROR
        return DecodedFrame(
            frame_id,
            msg.name,
            RxStatus.CRC_ERROR,
            {},
            reason=(
                f"{msg.name}: CRC 0x{data[0]:02X} received, 0x{crc:02X} computed "
                f"(counter {counter}, data ID 0x{cfg.data_id(counter):02X})"
            ),
        )
    status, lost, reason = sequence_status(msg.name, counter, receiver)
    if not status.accepted:
        return DecodedFrame(frame_id, msg.name, status, {}, counter, 0, reason)
    raw = msg.decode(bytes(data), decode_choices=False, scaling=True)
    assert isinstance(raw, dict)
    values: dict[str, float | int] = {}
    for key, val in raw.items():
        if key not in E2E_SIGNALS:
            assert isinstance(val, int | float)
            values[key] = val
    return DecodedFrame(frame_id, msg.name, status, values, counter, lost, reason)


class Receiver:
    """A node's receive side: one :class:`E2EReceiver` per message, created on first use."""

    def __init__(self, max_delta_counter: Mapping[str, int] | None = None) -> None:
        self._max_delta = dict(max_delta_counter or {})
        self._rx: dict[str, E2EReceiver] = {}

    def __getitem__(self, name: str) -> E2EReceiver:
        if name not in self._rx:
            self._rx[name] = E2EReceiver(message(name).name, self._max_delta.get(name, -1))
        return self._rx[name]

    def decode(self, frame_id: int, data: bytes | bytearray) -> DecodedFrame:
        msg = _BY_ID.get(frame_id)
        return decode(frame_id, data, self[msg.name] if msg is not None else None)

    def reset(self) -> None:
        for rx in self._rx.values():
            rx.reset()


# --------------------------------------------------------------------------- typed helpers


class PlantSensorsFrame(NamedTuple):
    x_L: float  # m
    P_p: float  # Pa
    P_r: float  # Pa
    counter: int
    cmd_counter: int = 0  # SensorCounter of the ValveCommand in effect at the sampling instant
    cmd_age_us: int | None = None  # how long it had been in effect (None: unknown / none yet)


class ValveCommandFrame(NamedTuple):
    u: float  # A
    mode: EcuMode
    sensor_counter: int  # alive counter of the PlantSensors frame it was computed from
    counter: int


class EcuStatus1Frame(NamedTuple):
    mode: EcuMode
    xi1: float  # m
    z4: float  # m/s^3
    counter: int


class EcuStatus2Frame(NamedTuple):
    w_opt: float  # rad/s
    k: float  # m
    rx_crc_errors: int
    rx_counter_errors: int
    rx_dlc_errors: int
    rx_stale: int
    rx_range: int
    counter: int


def _accepted(name: str, data: bytes | bytearray, receiver: E2EReceiver | None) -> DecodedFrame:
    frame = decode(message(name).frame_id, data, receiver)
    if not frame.accepted:
        raise FrameRejectedError(frame)
    assert frame.counter is not None
    return frame


def encode_plant_sensors(
    x_L: float,
    P_p: float,
    P_r: float,
    counter: int,
    *,
    cmd_counter: int = 0,
    cmd_age_us: float | None = None,
    saturate: bool = False,
) -> bytes:
    """PlantSensors; the echo defaults to 'no command in effect yet'."""
    age = cmd_age_raw(cmd_age_us) * resolution(PLANT_SENSORS, "CmdAge")
    sig = {"x_L": x_L, "P_p": P_p, "P_r": P_r, "CmdCounter": cmd_counter, "CmdAge": age}
    return encode(PLANT_SENSORS, sig, counter, saturate=saturate)


def decode_plant_sensors(data: bytes | bytearray, receiver: E2EReceiver | None = None) -> PlantSensorsFrame:
    f = _accepted(PLANT_SENSORS, data, receiver)
    s = f.signals
    age = cmd_age_us(round(float(s["CmdAge"]) / resolution(PLANT_SENSORS, "CmdAge")))
    return PlantSensorsFrame(
        float(s["x_L"]), float(s["P_p"]), float(s["P_r"]), int(f.counter or 0), int(s["CmdCounter"]), age
    )


def encode_valve_command(
    u: float, counter: int, *, mode: EcuMode | int | str = EcuMode.RUN, sensor_counter: int = 0, saturate: bool = False
) -> bytes:
    return encode(VALVE_COMMAND, {"u": u, "mode": mode, "SensorCounter": sensor_counter}, counter, saturate=saturate)


def decode_valve_command(data: bytes | bytearray, receiver: E2EReceiver | None = None) -> ValveCommandFrame:
    f = _accepted(VALVE_COMMAND, data, receiver)
    s = f.signals
    return ValveCommandFrame(float(s["u"]), EcuMode(int(s["mode"])), int(s["SensorCounter"]), int(f.counter or 0))


def encode_ecu_status1(
    mode: EcuMode | int | str, xi1: float, z4: float, counter: int, *, saturate: bool = False
) -> bytes:
    return encode(ECU_STATUS1, {"mode": mode, "xi1": xi1, "z4": z4}, counter, saturate=saturate)


def decode_ecu_status1(data: bytes | bytearray, receiver: E2EReceiver | None = None) -> EcuStatus1Frame:
    f = _accepted(ECU_STATUS1, data, receiver)
    s = f.signals
    return EcuStatus1Frame(EcuMode(int(s["mode"])), float(s["xi1"]), float(s["z4"]), int(f.counter or 0))


def encode_ecu_status2(
    w_opt: float,
    k: float,
    counter: int,
    *,
    rx_crc_errors: int = 0,
    rx_counter_errors: int = 0,
    rx_dlc_errors: int = 0,
    rx_stale: int = 0,
    rx_range: int = 0,
    saturate: bool = False,
) -> bytes:
    """The rx_* fault counters saturate at 15 on the wire; pass ``saturate=True`` to clamp them
    (and w_opt, k) instead of raising."""
    return encode(
        ECU_STATUS2,
        {
            "w_opt": w_opt,
            "k": k,
            "rx_crc_errors": rx_crc_errors,
            "rx_counter_errors": rx_counter_errors,
            "rx_dlc_errors": rx_dlc_errors,
            "rx_stale": rx_stale,
            "rx_range": rx_range,
        },
        counter,
        saturate=saturate,
    )


def decode_ecu_status2(data: bytes | bytearray, receiver: E2EReceiver | None = None) -> EcuStatus2Frame:
    f = _accepted(ECU_STATUS2, data, receiver)
    s = f.signals
    return EcuStatus2Frame(
        float(s["w_opt"]),
        float(s["k"]),
        int(s["rx_crc_errors"]),
        int(s["rx_counter_errors"]),
        int(s["rx_dlc_errors"]),
        int(s["rx_stale"]),
        int(s["rx_range"]),
        int(f.counter or 0),
    )


# --------------------------------------------------------------------------- bus timing


def frame_bits_worst_case(dlc: int, *, extended: bool = False) -> int:
    """Bits on the wire of a classic CAN data frame with ``dlc`` data bytes and worst-case bit
    stuffing, interframe space included (Davis, Burns, Bril, Lukkien 2007):
    standard ``47 + 8 n + floor((34 + 8 n - 1) / 4)``, extended ``67 + 8 n + floor((54 + 8 n - 1) / 4)``.
    For n = 8, standard: 47 + 64 + 24 = 135 bits."""
    if not 0 <= dlc <= 8:
        raise CodecError(f"classic CAN DLC must be 0..8, got {dlc}")
    g, h = (67, 54) if extended else (47, 34)
    return g + 8 * dlc + (h + 8 * dlc - 1) // 4


def _crc15_table() -> tuple[int, ...]:
    tab = []
    for byte in range(256):
        crc = byte << 7
        for _ in range(8):
            crc = ((crc << 1) ^ 0x4599) if crc & 0x4000 else (crc << 1)
            crc &= 0x7FFF
        tab.append(crc)
    return tuple(tab)


_CRC15 = _crc15_table()


def _crc15(value: int, nbits: int) -> int:
    """CAN's CRC-15 (polynomial 0x4599, init 0) of the ``nbits`` low bits of ``value``, MSB first.
    Leading zero bits do not change a zero-initialised CRC, so the message is left-padded to whole
    bytes and processed a byte at a time."""
    nbytes = (nbits + 7) // 8
    crc = 0
    for byte in value.to_bytes(nbytes, "big"):
        crc = ((crc << 8) & 0x7FFF) ^ _CRC15[((crc >> 7) ^ byte) & 0xFF]
    return crc


_LONG_RUNS = re.compile(r"0{4,}|1{4,}")


def _stuff_bits(bitstr: str) -> int:
    """Stuff bits a CAN transmitter inserts into ``bitstr`` ('0'/'1', SOF to CRC end): after five
    equal bits one complementary bit, which itself starts the next run. Per run of equal bits with
    effective length E (its length, plus 1 when the previous run ended with a stuff bit, which has
    this run's value): floor(E / 5) stuff bits, and one carried on when E is a multiple of 5. Only
    runs of 4 or more bits can reach 5, and a carry only reaches the run that starts where the
    previous one ended, so only those runs are visited."""
    count = carry = 0
    prev_end = -1
    for m in _LONG_RUNS.finditer(bitstr):
        e = m.end() - m.start() + (carry if m.start() == prev_end else 0)
        k = e // 5
        count += k
        carry = 1 if k and e % 5 == 0 else 0
        prev_end = m.end()
    return count


def frame_bits(frame_id: int, data: bytes | bytearray) -> int:
    """Exact bits on the wire of one standard (11-bit) data frame, with its real stuff bits
    (CRC-15 computed) and the 3-bit interframe space: ``47 + 8 n + stuff``."""
    if not 0 <= frame_id <= 0x7FF or len(data) > 8:
        raise CodecError("frame_bits: standard 11-bit id and at most 8 data bytes")
    n = len(data)
    # SOF(0), 11-bit id, RTR(0), IDE(0), r0(0), 4-bit DLC, data
    head = (frame_id << 7) | n
    value = (head << (8 * n)) | int.from_bytes(bytes(data), "big") if n else head
    nbits = 19 + 8 * n
    crc = _crc15(value, nbits)
    bitstr = format(value, f"0{nbits}b") + format(crc, "015b")
    return nbits + 15 + _stuff_bits(bitstr) + 13  # + CRC delimiter, ACK slot + delimiter, EOF (7), IFS (3)


def frame_time_us(frame_id: int, data: bytes | bytearray, bitrate: int = BITRATE) -> float:
    """Transmission time of one frame (exact stuffing, interframe space included), in µs."""
    return frame_bits(frame_id, data) * 1e6 / bitrate


def bus_load_pct(bitrate: int = BITRATE) -> dict[str, float]:
    """Bus load in percent per message and ``"total"``, from the DBC cycle times (GenMsgCycleTime,
    ms) and :func:`frame_bits_worst_case`: ``100 * bits * (1000 / cycle_ms) / bitrate``."""
    load: dict[str, float] = {}
    for msg in DB.messages:
        if not msg.cycle_time:
            raise CodecError(f"{msg.name}: no GenMsgCycleTime in the DBC")
        bits = frame_bits_worst_case(msg.length, extended=msg.is_extended_frame)
        load[msg.name] = 100.0 * bits * (1000.0 / msg.cycle_time) / bitrate
    load["total"] = sum(load.values())
    return load
