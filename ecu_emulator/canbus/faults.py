"""CAN fault models and the pipeline that applies them, in any clock (integer microseconds).

One implementation of each fault, two clocks: :class:`FaultPipeline` is a pure, seeded function of
the frames and times it is given (it never reads a clock), so the bench's virtual-time medium and
the wall-time python-can interface :mod:`ecu_emulator.canbus.faultbus` drive the same code.

- ``pipeline.process(msg, t_us) -> [(deliver_t_us, msg), ...]``: what becomes of one frame that
  enters at ``t_us``: nothing (lost), itself, a modified copy, or several (duplicates, a frame held
  back earlier and released behind this one). ``deliver_t_us >= t_us``. The input is never mutated.
- ``pipeline.poll(t_us)`` releases frames a reorder stage held back longer than its limit;
  ``pipeline.next_deadline_us()`` says when the next such release is due (``None``: none).
- ``pipeline.foreign(t0_us, t1_us)`` returns the frames other nodes put on the bus in
  ``[t0_us, t1_us)`` (foreign traffic, babbling idiot), sorted by time. Calls must not go back in
  time; the sequence does not depend on how the time axis is cut into calls.

Models (each with a :class:`Scope`: the arbitration ids it acts on, ``None`` = all, and a window
``[t0_us, t1_us)`` on the time a frame enters, ``None`` = always):
:class:`BusOff`, :class:`Loss`, :class:`BurstLoss` (Gilbert-Elliott), :class:`FrozenCounter`,
:class:`SkippedCounter`, :class:`Corruption`, :class:`Duplicate`, :class:`Latency`,
:class:`Reorder`, and the generators :class:`ForeignTraffic`, :class:`Babble`. The stages run in the
order given; :meth:`FaultPipeline.from_kwargs` uses that order.

Randomness: every model draws from its own ``random.Random`` per arbitration id ("stream"),
seeded from ``(seed, model index, model kind, id)`` (string seeds are hashed with SHA-512 by
``random``, so a seed gives the same sequence on every run and platform), so the faults one stream
sees do not depend on the traffic of the others.

Alive-counter faults use this project's AUTOSAR E2E Profile 2 layout (``codec``): counter = low
nibble of byte 1, CRC-8H2F in byte 0. They leave the CRC stale (a CRC check catches them) unless
``recrc`` is set: then the CRC is recomputed (``codec.protect``, cantools' Profile-2 CRC over
bytes 1..7 and the Data ID the new counter selects) so that only the counter check can catch the
fault; ``recrc`` needs the frame's id in the DBC, frames of other ids keep their stale CRC.
"""

from __future__ import annotations

import math
import random
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Final

import can

from ecu_emulator.canbus import codec

Delivery = tuple[int, can.Message]  # (deliver time in us, frame)

MAX_STD_ID: Final = 0x7FF
MAX_EXT_ID: Final = 0x1FFFFFFF


class FaultConfigError(ValueError):
    """A fault parameter is invalid; the message names the key and the value."""


# --------------------------------------------------------------------------- validation helpers


def _bad(key: str, value: object, why: str) -> FaultConfigError:
    return FaultConfigError(f"fault parameter {key} = {value!r}: {why}")


def _number(key: str, value: object) -> float:
    if isinstance(value, bool):
        raise _bad(key, value, "must be a number")
    if isinstance(value, int | float):
        v = float(value)
    elif isinstance(value, str):
        try:
            v = float(value)
        except ValueError:
            raise _bad(key, value, "must be a number") from None
    else:
        raise _bad(key, value, "must be a number")
    if not math.isfinite(v):
        raise _bad(key, value, "must be finite")
    return v


def check_probability(key: str, value: object) -> float:
    v = _number(key, value)
    if not 0.0 <= v <= 1.0:
        raise _bad(key, value, "must be a probability in [0, 1]")
    return v


def check_nonnegative(key: str, value: object) -> float:
    v = _number(key, value)
    if v < 0.0:
        raise _bad(key, value, "must be >= 0")
    return v


def check_int(key: str, value: object, lo: int, hi: int) -> int:
    if isinstance(value, bool):
        raise _bad(key, value, f"must be an integer in {lo}..{hi}")
    if isinstance(value, str):
        try:
            value = int(value, 0)
        except ValueError:
            raise _bad(key, value, f"must be an integer in {lo}..{hi}") from None
    if isinstance(value, float) and value.is_integer():
        value = int(value)
    if not isinstance(value, int) or not lo <= value <= hi:
        raise _bad(key, value, f"must be an integer in {lo}..{hi}")
    return value


def check_bool(key: str, value: object) -> bool:
    if isinstance(value, bool):
        return value
    if isinstance(value, int) and value in (0, 1):
        return bool(value)
    if isinstance(value, str) and value.strip().lower() in ("true", "false", "1", "0", "yes", "no"):
        return value.strip().lower() in ("true", "1", "yes")
    raise _bad(key, value, "must be a boolean")


def check_pair(key: str, value: object) -> tuple[float, float]:
    """Two numbers ``(a, b)`` with ``a <= b``, from a sequence or a ``"a,b"`` string."""
    items: Sequence[object]
    if isinstance(value, str):
        items = [s for s in value.replace(";", ",").split(",") if s.strip()]
    elif isinstance(value, Sequence):
        items = value
    else:
        raise _bad(key, value, "must be a pair (a, b)")
    if len(items) != 2:
        raise _bad(key, value, "must be a pair (a, b)")
    a, b = _number(key, items[0]), _number(key, items[1])
    if a > b:
        raise _bad(key, value, "needs a <= b")
    return a, b


def check_ids(key: str, value: object) -> frozenset[int]:
    """Arbitration ids: one int, a sequence of ints or a ``"0x100,0x110"`` string."""
    raw: Iterable[object]
    if isinstance(value, str):
        raw = [s.strip() for s in value.split(",") if s.strip()]
    elif isinstance(value, int) and not isinstance(value, bool):
        raw = [value]
    elif isinstance(value, Iterable):
        raw = list(value)
    else:
        raise _bad(key, value, "must be an arbitration id or a list of them")
    ids = frozenset(check_int(key, v, 0, MAX_EXT_ID) for v in raw)
    if not ids:
        raise _bad(key, value, "must name at least one arbitration id")
    return ids


# --------------------------------------------------------------------------- scope and frames


@dataclass(frozen=True, slots=True)
class Scope:
    """Where a model acts: ``ids`` (``None``: every id) and the window ``[t0_us, t1_us)``."""

    ids: frozenset[int] | None = None
    window_us: tuple[int, int] | None = None

    def __post_init__(self) -> None:
        if self.window_us is not None and not 0 <= self.window_us[0] <= self.window_us[1]:
            raise FaultConfigError(f"fault window {self.window_us} us: needs 0 <= t0 <= t1")

    def selects(self, arbitration_id: int) -> bool:
        return self.ids is None or arbitration_id in self.ids

    def active(self, t_us: int) -> bool:
        w = self.window_us
        return w is None or w[0] <= t_us < w[1]

    def covers(self, arbitration_id: int, t_us: int) -> bool:
        return self.selects(arbitration_id) and self.active(t_us)


ALL: Final = Scope()


def copy_frame(msg: can.Message, data: bytes | bytearray | None = None) -> can.Message:
    """A copy of ``msg`` with its own data buffer (``can.Message.__copy__`` shares it)."""
    return can.Message(
        timestamp=msg.timestamp,
        arbitration_id=msg.arbitration_id,
        is_extended_id=msg.is_extended_id,
        is_remote_frame=msg.is_remote_frame,
        is_error_frame=msg.is_error_frame,
        channel=msg.channel,
        dlc=msg.dlc,
        data=bytearray(msg.data if data is None else data),
        is_fd=msg.is_fd,
        is_rx=msg.is_rx,
        bitrate_switch=msg.bitrate_switch,
        error_state_indicator=msg.error_state_indicator,
    )


# --------------------------------------------------------------------------- models (parameters)


@dataclass(frozen=True, slots=True)
class BusOff:
    """The wrapped node is bus-off: no frame in scope passes (give the window)."""

    scope: Scope = ALL


@dataclass(frozen=True, slots=True)
class Loss:
    """Independent (Bernoulli) loss with probability ``p`` per frame."""

    p: float
    scope: Scope = ALL

    def __post_init__(self) -> None:
        check_probability("loss", self.p)


@dataclass(frozen=True, slots=True)
class BurstLoss:
    """Gilbert-Elliott two-state loss per stream. Each frame is lost with ``loss_good`` /
    ``loss_bad`` in the current state, then the state moves good->bad with ``p_gb`` and bad->good
    with ``p_bg``. With ``loss_bad = 1, loss_good = 0`` a burst is one stay in the bad state, of
    geometric length with mean ``1 / p_bg``; the long-run loss rate is
    ``(p_bg loss_good + p_gb loss_bad) / (p_gb + p_bg)``. The chain starts in the good state."""

    p_gb: float
    p_bg: float
    loss_good: float = 0.0
    loss_bad: float = 1.0
    scope: Scope = ALL

    def __post_init__(self) -> None:
        check_probability("burst_p_gb", self.p_gb)
        check_probability("burst_p_bg", self.p_bg)
        check_probability("burst_loss_good", self.loss_good)
        check_probability("burst_loss_bad", self.loss_bad)
        if self.p_bg == 0.0:
            raise _bad("burst_p_bg", self.p_bg, "must be > 0 (the bad state would never end)")


@dataclass(frozen=True, slots=True)
class Corruption:
    """With probability ``p`` flip exactly ``bits`` distinct random bits (1..3) of the data field
    (frames without data pass untouched; id, DLC and flags are never changed)."""

    p: float
    bits: int = 1
    scope: Scope = ALL

    def __post_init__(self) -> None:
        check_probability("corrupt", self.p)
        check_int("corrupt_bits", self.bits, 1, 3)


@dataclass(frozen=True, slots=True)
class Duplicate:
    """With probability ``p`` the frame is delivered twice (the copy right behind it)."""

    p: float
    scope: Scope = ALL

    def __post_init__(self) -> None:
        check_probability("duplicate", self.p)


@dataclass(frozen=True, slots=True)
class Reorder:
    """With probability ``p`` a frame is held back and delivered right behind the next frame of
    its stream; if none comes within ``max_hold_us`` it is released then (:meth:`FaultPipeline.poll`).
    One frame per stream is held at a time."""

    p: float
    max_hold_us: int = 100_000
    scope: Scope = ALL

    def __post_init__(self) -> None:
        check_probability("reorder", self.p)
        check_int("reorder_max_ms (in us)", self.max_hold_us, 0, 2**62)


@dataclass(frozen=True, slots=True)
class Latency:
    """Delay ``fixed_us`` plus jitter: uniform in ``uniform_us = (a, b)``, or normal with
    ``sigma_us`` (the total delay is then N(fixed, sigma) truncated to >= 0, by rejection).
    Delivery times are rounded to whole microseconds. Frames with different delays can overtake
    each other (as through a gateway)."""

    fixed_us: float = 0.0
    uniform_us: tuple[float, float] | None = None
    sigma_us: float = 0.0
    scope: Scope = ALL

    def __post_init__(self) -> None:
        check_nonnegative("latency_ms (in us)", self.fixed_us)
        check_nonnegative("latency_sigma_ms (in us)", self.sigma_us)
        if self.uniform_us is not None:
            a, _ = check_pair("latency_uniform_ms (in us)", self.uniform_us)
            if a < 0:
                raise _bad("latency_uniform_ms (in us)", self.uniform_us, "needs 0 <= a <= b")
            if self.sigma_us > 0:
                raise FaultConfigError("fault parameters latency_uniform_ms and latency_sigma_ms exclude each other")


@dataclass(frozen=True, slots=True)
class FrozenCounter:
    """With probability ``p`` (1 = a frozen sender over the window) the frame carries the alive
    counter of the previous frame of its stream (E2E check: REPEATED)."""

    p: float = 1.0
    recrc: bool = False
    scope: Scope = ALL

    def __post_init__(self) -> None:
        check_probability("freeze", self.p)


@dataclass(frozen=True, slots=True)
class SkippedCounter:
    """With probability ``p`` the frame's alive counter becomes the previous frame's counter plus
    ``s``, ``s`` uniform in ``2..max_skip`` (E2E check: OK_SOME_LOST with ``s - 1`` lost, or
    WRONG_SEQUENCE beyond E2EMaxDeltaCounter). Only that frame is changed, so the next one steps
    back to the sender's own sequence."""

    p: float
    max_skip: int = 3
    recrc: bool = False
    scope: Scope = ALL

    def __post_init__(self) -> None:
        check_probability("skip", self.p)
        check_int("skip_max", self.max_skip, 2, codec.COUNTER_MODULO - 1)


@dataclass(frozen=True, slots=True)
class ForeignTraffic:
    """Frames of other nodes: random standard ids in ``id_range``, DLC uniform in 0..8, random
    payloads, at a bus-load fraction ``load`` of ``bitrate`` (bits from ``codec.frame_bits``,
    exact stuffing). Each frame comes ``bits / (load * bitrate) * E`` after the previous one,
    ``E`` exponential with mean 1, so the long-run load is ``load``."""

    load: float
    bitrate: int = codec.BITRATE
    id_range: tuple[int, int] = (0, MAX_STD_ID)
    scope: Scope = ALL

    def __post_init__(self) -> None:
        v = check_probability("foreign_load", self.load)
        if v == 0.0:
            raise _bad("foreign_load", self.load, "must be > 0")
        check_int("foreign_bitrate", self.bitrate, 1, 10**9)
        lo, hi = self.id_range
        check_int("foreign_id_range", lo, 0, MAX_STD_ID)
        check_int("foreign_id_range", hi, lo, MAX_STD_ID)


@dataclass(frozen=True, slots=True)
class Babble:
    """A babbling idiot: the same ``dlc``-byte frame (seeded payload) with high-priority id
    ``arbitration_id`` every ``1 / rate_hz`` s from the window start (or 0)."""

    rate_hz: float
    arbitration_id: int = 0x000
    dlc: int = 8
    scope: Scope = ALL

    def __post_init__(self) -> None:
        if _number("babble_hz", self.rate_hz) <= 0:
            raise _bad("babble_hz", self.rate_hz, "must be > 0")
        check_int("babble_id", self.arbitration_id, 0, MAX_STD_ID)
        check_int("babble_dlc", self.dlc, 0, 8)


StageModel = BusOff | Loss | BurstLoss | Corruption | Duplicate | Reorder | Latency | FrozenCounter | SkippedCounter
SourceModel = ForeignTraffic | Babble
FaultModel = StageModel | SourceModel


# --------------------------------------------------------------------------- stages (state)


class _Rngs:
    """One ``random.Random`` per stream of one model."""

    def __init__(self, seed: int, index: int, kind: str) -> None:
        self._prefix = f"aseha-fault/{seed}/{index}/{kind}"
        self._by_stream: dict[int, random.Random] = {}

    def __call__(self, stream: int) -> random.Random:
        rng = self._by_stream.get(stream)
        if rng is None:
            rng = self._by_stream[stream] = random.Random(f"{self._prefix}/{stream}")
        return rng


class _Stage:
    def __init__(self, model: StageModel, rngs: _Rngs) -> None:
        self.scope = model.scope
        self.rng = rngs

    def process(self, items: list[Delivery], t_us: int) -> list[Delivery]:
        out: list[Delivery] = []
        for item in items:
            out.extend(self.one(item, t_us))
        return out

    def one(self, item: Delivery, t_us: int) -> list[Delivery]:
        raise NotImplementedError

    def poll(self, t_us: int) -> list[Delivery]:
        return []

    def next_deadline_us(self) -> int | None:
        return None


class _BusOffStage(_Stage):
    def one(self, item: Delivery, t_us: int) -> list[Delivery]:
        return [] if self.scope.covers(item[1].arbitration_id, t_us) else [item]


class _LossStage(_Stage):
    def __init__(self, model: Loss, rngs: _Rngs) -> None:
        super().__init__(model, rngs)
        self.p = model.p

    def one(self, item: Delivery, t_us: int) -> list[Delivery]:
        sid = item[1].arbitration_id
        if self.scope.covers(sid, t_us) and self.rng(sid).random() < self.p:
            return []
        return [item]


class _BurstStage(_Stage):
    def __init__(self, model: BurstLoss, rngs: _Rngs) -> None:
        super().__init__(model, rngs)
        self.m = model
        self.bad: dict[int, bool] = {}

    def one(self, item: Delivery, t_us: int) -> list[Delivery]:
        sid = item[1].arbitration_id
        if not self.scope.covers(sid, t_us):
            return [item]
        rng, m = self.rng(sid), self.m
        bad = self.bad.get(sid, False)
        lost = rng.random() < (m.loss_bad if bad else m.loss_good)
        self.bad[sid] = (rng.random() >= m.p_bg) if bad else (rng.random() < m.p_gb)
        return [] if lost else [item]


class _CorruptStage(_Stage):
    def __init__(self, model: Corruption, rngs: _Rngs) -> None:
        super().__init__(model, rngs)
        self.p, self.bits = model.p, model.bits

    def one(self, item: Delivery, t_us: int) -> list[Delivery]:
        t, msg = item
        sid = msg.arbitration_id
        nbits = 8 * len(msg.data)
        if msg.is_remote_frame or nbits == 0 or not self.scope.covers(sid, t_us):
            return [item]
        rng = self.rng(sid)
        if rng.random() >= self.p:
            return [item]
        data = bytearray(msg.data)
        for pos in rng.sample(range(nbits), min(self.bits, nbits)):
            data[pos // 8] ^= 1 << (pos % 8)
        return [(t, copy_frame(msg, data))]


class _DuplicateStage(_Stage):
    def __init__(self, model: Duplicate, rngs: _Rngs) -> None:
        super().__init__(model, rngs)
        self.p = model.p

    def one(self, item: Delivery, t_us: int) -> list[Delivery]:
        sid = item[1].arbitration_id
        if self.scope.covers(sid, t_us) and self.rng(sid).random() < self.p:
            return [item, (item[0], copy_frame(item[1]))]
        return [item]


class _LatencyStage(_Stage):
    def __init__(self, model: Latency, rngs: _Rngs) -> None:
        super().__init__(model, rngs)
        self.m = model

    def delay_us(self, rng: random.Random) -> float:
        m = self.m
        if m.uniform_us is not None:
            return m.fixed_us + rng.uniform(*m.uniform_us)
        if m.sigma_us > 0:
            while True:
                d = rng.gauss(m.fixed_us, m.sigma_us)
                if d >= 0.0:
                    return d
        return m.fixed_us

    def one(self, item: Delivery, t_us: int) -> list[Delivery]:
        t, msg = item
        sid = msg.arbitration_id
        if not self.scope.covers(sid, t_us):
            return [item]
        return [(t + round(self.delay_us(self.rng(sid))), msg)]


class _ReorderStage(_Stage):
    def __init__(self, model: Reorder, rngs: _Rngs) -> None:
        super().__init__(model, rngs)
        self.p, self.max_hold_us = model.p, model.max_hold_us
        self.held: dict[int, tuple[Delivery, int]] = {}  # stream -> (held frame, release deadline)

    def one(self, item: Delivery, t_us: int) -> list[Delivery]:
        sid = item[1].arbitration_id
        held = self.held.pop(sid, None)
        if held is not None:
            (ht, hmsg), _ = held
            return [item, (max(ht, item[0]), hmsg)]
        if self.scope.covers(sid, t_us) and self.rng(sid).random() < self.p:
            self.held[sid] = (item, item[0] + self.max_hold_us)
            return []
        return [item]

    def poll(self, t_us: int) -> list[Delivery]:
        due = sorted((dl, sid) for sid, (_, dl) in self.held.items() if dl <= t_us)
        return [(dl, self.held.pop(sid)[0][1]) for dl, sid in due]

    def next_deadline_us(self) -> int | None:
        return min((dl for _, dl in self.held.values()), default=None)


class _CounterStage(_Stage):
    def __init__(self, model: FrozenCounter | SkippedCounter, rngs: _Rngs) -> None:
        super().__init__(model, rngs)
        self.m = model
        self.last: dict[int, int] = {}  # stream -> counter of the previous frame passed on

    def one(self, item: Delivery, t_us: int) -> list[Delivery]:
        t, msg = item
        sid = msg.arbitration_id
        if msg.is_remote_frame or len(msg.data) < 2 or not self.scope.selects(sid):
            return [item]
        counter = msg.data[1] & 0x0F
        prev = self.last.get(sid)
        if prev is not None and self.scope.active(t_us) and self.rng(sid).random() < self.m.p:
            if isinstance(self.m, SkippedCounter):
                counter = (prev + self.rng(sid).randint(2, self.m.max_skip)) % codec.COUNTER_MODULO
            else:
                counter = prev
            data = bytearray(msg.data)
            data[1] = (data[1] & 0xF0) | counter
            if self.m.recrc and len(data) >= 8 and not msg.is_extended_id and sid in _DBC_NAMES:
                data[: len(data)] = codec.protect(_DBC_NAMES[sid], bytes(data), counter)
            msg = copy_frame(msg, data)
        self.last[sid] = counter
        return [(t, msg)]


_DBC_NAMES: Final[Mapping[int, str]] = {m.frame_id: m.name for m in codec.DB.messages}


def _stage(model: StageModel, rngs: _Rngs) -> _Stage:
    if isinstance(model, BusOff):
        return _BusOffStage(model, rngs)
    if isinstance(model, Loss):
        return _LossStage(model, rngs)
    if isinstance(model, BurstLoss):
        return _BurstStage(model, rngs)
    if isinstance(model, Corruption):
        return _CorruptStage(model, rngs)
    if isinstance(model, Duplicate):
        return _DuplicateStage(model, rngs)
    if isinstance(model, Latency):
        return _LatencyStage(model, rngs)
    if isinstance(model, Reorder):
        return _ReorderStage(model, rngs)
    return _CounterStage(model, rngs)


# --------------------------------------------------------------------------- sources


class _Source:
    """Generator state of one foreign-traffic or babble model."""

    def __init__(self, model: SourceModel, rng: random.Random) -> None:
        self.m = model
        self.rng = rng
        w = model.scope.window_us
        self.start_us: int = w[0] if w is not None else 0
        self.end_us: int | None = w[1] if w is not None else None
        self.next: tuple[float, int, bytes] | None = None  # next frame: (time, id, data)
        self.k = 0  # babble: index of the next frame
        if isinstance(model, Babble):
            self.data = bytes(rng.randrange(256) for _ in range(model.dlc))

    def _draw(self, after_us: float) -> tuple[float, int, bytes]:
        m = self.m
        assert isinstance(m, ForeignTraffic)
        rng = self.rng
        fid = rng.randint(*m.id_range)
        data = bytes(rng.randrange(256) for _ in range(rng.randint(0, 8)))
        gap = codec.frame_bits(fid, data) * 1e6 / (m.load * m.bitrate) * rng.expovariate(1.0)
        return after_us + gap, fid, data

    def generate(self, t0_us: int, t1_us: int) -> list[tuple[int, int, bytes]]:
        hi = t1_us if self.end_us is None else min(t1_us, self.end_us)
        out: list[tuple[int, int, bytes]] = []
        m = self.m
        if isinstance(m, Babble):
            period = 1e6 / m.rate_hz
            while True:
                t = round(self.start_us + self.k * period)
                if t >= hi:
                    break
                if t >= t0_us:
                    out.append((t, m.arbitration_id, self.data))
                self.k += 1
            return out
        if self.next is None:
            self.next = self._draw(self.start_us)
        while True:
            t_f, fid, data = self.next
            t = math.floor(t_f)
            if t >= hi:
                break
            if t >= t0_us:
                out.append((t, fid, data))
            self.next = self._draw(t_f)
        return out


# --------------------------------------------------------------------------- pipeline


class FaultPipeline:
    """The fault models of one direction of one node, applied in the order given."""

    def __init__(self, models: Sequence[FaultModel] = (), seed: int = 0) -> None:
        self.models = tuple(models)
        self.seed = check_int("seed", seed, -(2**63), 2**64 - 1)
        self._stages: list[_Stage] = []
        self._sources: list[_Source] = []
        self._until_us = 0
        for i, m in enumerate(self.models):
            kind = type(m).__name__
            if isinstance(m, ForeignTraffic | Babble):
                if m.scope.ids is not None:
                    raise FaultConfigError(f"{kind}: generates its own ids, it takes no ids scope")
                self._sources.append(_Source(m, random.Random(f"aseha-fault/{self.seed}/{i}/{kind}")))
            elif isinstance(m, StageModel):
                self._stages.append(_stage(m, _Rngs(self.seed, i, kind)))
            else:
                raise FaultConfigError(f"not a fault model: {m!r}")

    def __repr__(self) -> str:
        return f"FaultPipeline({list(self.models)!r}, seed={self.seed})"

    @classmethod
    def from_kwargs(cls, kwargs: Mapping[str, object], seed: int = 0) -> FaultPipeline:
        """Build a pipeline from the keyword arguments of the ``aseha_fault`` interface (units ms
        and s, see docs/fault-injection.md); an unknown key or a bad value raises
        :class:`FaultConfigError` naming it."""
        return cls(parse_fault_kwargs(kwargs), seed)

    @property
    def active(self) -> bool:
        return bool(self._stages or self._sources)

    @property
    def has_sources(self) -> bool:
        return bool(self._sources)

    def _run(self, items: list[Delivery], t_us: int, first: int = 0) -> list[Delivery]:
        for stage in self._stages[first:]:
            if not items:
                break
            items = stage.process(items, t_us)
        return items

    def process(self, msg: can.Message, t_us: int) -> list[Delivery]:
        """The deliveries of one frame entering at ``t_us`` (``[(t_us, msg)]`` with no faults)."""
        return self._run([(t_us, msg)], t_us)

    def poll(self, t_us: int) -> list[Delivery]:
        """Frames held back (reorder) whose release time is ``<= t_us``, through the later stages."""
        out: list[Delivery] = []
        for i, stage in enumerate(self._stages):
            released = stage.poll(t_us)
            if released:
                out.extend(self._run(released, t_us, i + 1))
        return out

    def next_deadline_us(self) -> int | None:
        return min((d for s in self._stages if (d := s.next_deadline_us()) is not None), default=None)

    def foreign(self, t0_us: int, t1_us: int) -> list[Delivery]:
        """Frames of other nodes (foreign traffic, babbling idiot) in ``[t0_us, t1_us)``, by time.
        ``t0_us`` must not be before the previous call's ``t1_us``."""
        if t0_us < self._until_us or t1_us < t0_us:
            raise ValueError(f"foreign({t0_us}, {t1_us}): time went back (last call ended at {self._until_us} us)")
        self._until_us = t1_us
        rows: list[tuple[int, int, int, bytes]] = []
        for i, src in enumerate(self._sources):
            rows.extend((t, i, fid, data) for t, fid, data in src.generate(t0_us, t1_us))
        rows.sort(key=lambda r: (r[0], r[1]))
        return [
            (t, can.Message(timestamp=t * 1e-6, arbitration_id=fid, data=data, is_extended_id=False))
            for t, _, fid, data in rows
        ]


# --------------------------------------------------------------------------- keyword arguments

_SCOPED: Final = ("latency", "loss", "burst", "corrupt", "duplicate", "reorder", "freeze", "skip", "busoff")
_SOURCES: Final = ("foreign", "babble")

#: every fault keyword of the ``aseha_fault`` interface and its default (``None``: off / unset)
FAULT_KEYWORDS: Final[Mapping[str, object]] = {
    "latency_ms": 0.0,
    "latency_uniform_ms": None,
    "latency_sigma_ms": 0.0,
    "loss": 0.0,
    "burst_p_gb": None,
    "burst_p_bg": None,
    "burst_loss_good": 0.0,
    "burst_loss_bad": 1.0,
    "corrupt": 0.0,
    "corrupt_bits": 1,
    "duplicate": 0.0,
    "reorder": 0.0,
    "reorder_max_ms": 100.0,
    "freeze": 0.0,
    "skip": 0.0,
    "skip_max": 3,
    "recrc": False,
    "busoff_window_s": None,
    "foreign_load": 0.0,
    "foreign_bitrate": codec.BITRATE,
    "foreign_id_range": (0, MAX_STD_ID),
    "foreign_window_s": None,
    "babble_hz": 0.0,
    "babble_id": 0x000,
    "babble_dlc": 8,
    "babble_window_s": None,
    **{f"{p}_ids": None for p in _SCOPED},
    **{f"{p}_window_s": None for p in _SCOPED if p != "busoff"},
}

# keys that only mean something when their model is on
_COMPANION: Final[Mapping[str, str]] = {
    "latency_sigma_ms": "latency",
    "burst_loss_good": "burst",
    "burst_loss_bad": "burst",
    "corrupt_bits": "corrupt",
    "reorder_max_ms": "reorder",
    "skip_max": "skip",
    "foreign_bitrate": "foreign",
    "foreign_id_range": "foreign",
    "babble_id": "babble",
    "babble_dlc": "babble",
}


def _window_us(key: str, value: object) -> tuple[int, int]:
    a, b = check_pair(key, value)
    if a < 0:
        raise _bad(key, value, "needs 0 <= t0 <= t1 (seconds)")
    return round(a * 1e6), round(b * 1e6)


def parse_fault_kwargs(kwargs: Mapping[str, object]) -> list[FaultModel]:
    """The models the ``aseha_fault`` keywords describe, in the order they are applied:
    bus-off, loss, burst loss, frozen counter, skipped counter, corruption, duplicate, latency,
    reorder, then the foreign-traffic and babble sources."""
    unknown = sorted(set(kwargs) - set(FAULT_KEYWORDS))
    if unknown:
        raise FaultConfigError(
            f"unknown fault parameter {unknown[0]} = {kwargs[unknown[0]]!r}; known: {', '.join(sorted(FAULT_KEYWORDS))}"
        )
    kw = {k: v for k, v in kwargs.items() if v is not None}

    def scope(prefix: str) -> Scope:
        ids_key, win_key = f"{prefix}_ids", f"{prefix}_window_s"
        ids = check_ids(ids_key, kw[ids_key]) if ids_key in kw else None
        win = _window_us(win_key, kw[win_key]) if win_key in kw else None
        return Scope(ids, win)

    on: dict[str, bool] = {
        "latency": check_nonnegative("latency_ms", kw.get("latency_ms", 0.0)) > 0
        or "latency_uniform_ms" in kw
        or check_nonnegative("latency_sigma_ms", kw.get("latency_sigma_ms", 0.0)) > 0,
        "loss": check_probability("loss", kw.get("loss", 0.0)) > 0,
        "burst": "burst_p_gb" in kw or "burst_p_bg" in kw,
        "corrupt": check_probability("corrupt", kw.get("corrupt", 0.0)) > 0,
        "duplicate": check_probability("duplicate", kw.get("duplicate", 0.0)) > 0,
        "reorder": check_probability("reorder", kw.get("reorder", 0.0)) > 0,
        "freeze": check_probability("freeze", kw.get("freeze", 0.0)) > 0,
        "skip": check_probability("skip", kw.get("skip", 0.0)) > 0,
        "busoff": "busoff_window_s" in kw,
        "foreign": check_probability("foreign_load", kw.get("foreign_load", 0.0)) > 0,
        "babble": check_nonnegative("babble_hz", kw.get("babble_hz", 0.0)) > 0,
    }
    for key, owner in _COMPANION.items():
        if key in kw and not on[owner]:
            raise _bad(key, kw[key], f"has no effect: the {owner} fault is off")
    for prefix in (*_SCOPED, *_SOURCES):
        for key in (f"{prefix}_ids", f"{prefix}_window_s"):
            if key in kw and not on[prefix]:
                raise _bad(key, kw[key], f"has no effect: the {prefix} fault is off")
    if "recrc" in kw and not (on["freeze"] or on["skip"]):
        raise _bad("recrc", kw["recrc"], "has no effect: neither freeze nor skip is on")
    if on["burst"] and not ("burst_p_gb" in kw and "burst_p_bg" in kw):
        missing = "burst_p_bg" if "burst_p_gb" in kw else "burst_p_gb"
        raise FaultConfigError(f"fault parameter {missing} is missing: burst loss needs burst_p_gb and burst_p_bg")
    recrc = check_bool("recrc", kw.get("recrc", False))

    models: list[FaultModel] = []
    if on["busoff"]:
        models.append(BusOff(Scope(scope("busoff").ids, _window_us("busoff_window_s", kw["busoff_window_s"]))))
    if on["loss"]:
        models.append(Loss(float(_number("loss", kw["loss"])), scope("loss")))
    if on["burst"]:
        models.append(
            BurstLoss(
                _number("burst_p_gb", kw["burst_p_gb"]),
                _number("burst_p_bg", kw["burst_p_bg"]),
                _number("burst_loss_good", kw.get("burst_loss_good", 0.0)),
                _number("burst_loss_bad", kw.get("burst_loss_bad", 1.0)),
                scope("burst"),
            )
        )
    if on["freeze"]:
        models.append(FrozenCounter(_number("freeze", kw["freeze"]), recrc, scope("freeze")))
    if on["skip"]:
        max_skip = check_int("skip_max", kw.get("skip_max", 3), 2, codec.COUNTER_MODULO - 1)
        models.append(SkippedCounter(_number("skip", kw["skip"]), max_skip, recrc, scope("skip")))
    if on["corrupt"]:
        bits = check_int("corrupt_bits", kw.get("corrupt_bits", 1), 1, 3)
        models.append(Corruption(_number("corrupt", kw["corrupt"]), bits, scope("corrupt")))
    if on["duplicate"]:
        models.append(Duplicate(_number("duplicate", kw["duplicate"]), scope("duplicate")))
    if on["latency"]:
        uniform = kw.get("latency_uniform_ms")
        sigma = check_nonnegative("latency_sigma_ms", kw.get("latency_sigma_ms", 0.0))
        if uniform is not None and sigma > 0:
            raise FaultConfigError("fault parameters latency_uniform_ms and latency_sigma_ms exclude each other")
        u_us = None
        if uniform is not None:
            a, b = check_pair("latency_uniform_ms", uniform)
            if a < 0:
                raise _bad("latency_uniform_ms", uniform, "needs 0 <= a <= b")
            u_us = (a * 1e3, b * 1e3)
        fixed = check_nonnegative("latency_ms", kw.get("latency_ms", 0.0)) * 1e3
        models.append(Latency(fixed, u_us, sigma * 1e3, scope("latency")))
    if on["reorder"]:
        hold_ms = check_nonnegative("reorder_max_ms", kw.get("reorder_max_ms", 100.0))
        models.append(Reorder(_number("reorder", kw["reorder"]), round(hold_ms * 1e3), scope("reorder")))
    if on["foreign"]:
        lo, hi = check_pair("foreign_id_range", kw.get("foreign_id_range", (0, MAX_STD_ID)))
        id_range = (
            check_int("foreign_id_range", lo, 0, MAX_STD_ID),
            check_int("foreign_id_range", hi, 0, MAX_STD_ID),
        )
        bitrate = check_int("foreign_bitrate", kw.get("foreign_bitrate", codec.BITRATE), 1, 10**9)
        win = _window_us("foreign_window_s", kw["foreign_window_s"]) if "foreign_window_s" in kw else None
        models.append(ForeignTraffic(_number("foreign_load", kw["foreign_load"]), bitrate, id_range, Scope(None, win)))
    if on["babble"]:
        win = _window_us("babble_window_s", kw["babble_window_s"]) if "babble_window_s" in kw else None
        models.append(
            Babble(
                _number("babble_hz", kw["babble_hz"]),
                check_int("babble_id", kw.get("babble_id", 0), 0, MAX_STD_ID),
                check_int("babble_dlc", kw.get("babble_dlc", 8), 0, 8),
                Scope(None, win),
            )
        )
    return models


__all__ = [
    "ALL",
    "FAULT_KEYWORDS",
    "Babble",
    "BurstLoss",
    "BusOff",
    "Corruption",
    "Delivery",
    "Duplicate",
    "FaultConfigError",
    "FaultModel",
    "FaultPipeline",
    "ForeignTraffic",
    "FrozenCounter",
    "Latency",
    "Loss",
    "Reorder",
    "Scope",
    "SkippedCounter",
    "copy_frame",
    "parse_fault_kwargs",
]
