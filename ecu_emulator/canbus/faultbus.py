"""``aseha_fault``: a python-can interface that wraps another bus and injects faults in wall time.

Registered under the ``can.interface`` entry point (pyproject.toml), so any python-can program can
open it::

    bus = can.Bus(interface="aseha_fault", channel="x", inner="virtual", loss=0.01, latency_ms=2, seed=1)

``channel`` is the inner bus's channel; ``inner`` its interface; ``inner_kwargs`` (a dict) and
``inner_<key>=...`` keywords go to the inner bus, and so do python-can's generic keys in
:data:`FORWARDED`. Every other keyword is a fault parameter of :mod:`ecu_emulator.canbus.faults`
(an unknown or bad one raises :class:`~ecu_emulator.canbus.faults.FaultConfigError` naming it).
``direction`` says where the faults act: ``"rx"`` (default, on what this bus receives), ``"tx"``
(on what it sends) or ``"both"`` (two independent pipelines). Foreign traffic and the babbling idiot
are received (``rx``, ``both``) or sent on the inner bus (``tx``).

Wall time: the fault pipeline's clock is ``time.monotonic_ns()`` in microseconds since the bus was
opened (fault windows count from there). ``recv(timeout)`` keeps python-can's semantics: a delayed
frame becomes receivable at its due time, and the timestamp of a delayed frame is its inner
timestamp plus the delay. Delayed transmissions wait in a heap served by one daemon thread (started
on the first delayed frame, or at open for transmitted foreign traffic) that sleeps on a condition
until the next due time; ``shutdown()`` stops and joins it, frames still pending are dropped (as in
a controller that is switched off). With no fault configured the bus is a pass-through.
"""

from __future__ import annotations

import heapq
import itertools
import logging
import threading
import time
from collections.abc import Mapping
from typing import Any, Final

import can

from ecu_emulator.canbus.faults import Babble, FaultConfigError, FaultPipeline, ForeignTraffic

LOG = logging.getLogger(__name__)

#: python-can's generic bus keywords that are handed to the inner bus unchanged
FORWARDED: Final = frozenset(
    {
        "bitrate",
        "data_bitrate",
        "fd",
        "receive_own_messages",
        "preserve_timestamps",
        "rx_queue_size",
        "single_handle",  # python -m can.logger / can.viewer pass it to every bus
        "timing",
    }
)
DIRECTIONS: Final = ("rx", "tx", "both")
FOREIGN_HORIZON_US: Final = 20_000  # foreign frames are generated this far ahead of the clock


def _split_kwargs(
    kwargs: Mapping[str, Any], inner_kwargs: Mapping[str, Any] | None
) -> tuple[dict[str, Any], dict[str, Any]]:
    inner: dict[str, Any] = dict(inner_kwargs or {})
    faults: dict[str, Any] = {}
    for key, value in kwargs.items():
        if key.startswith("inner_"):
            inner[key.removeprefix("inner_")] = value
        elif key in FORWARDED:
            inner.setdefault(key, value)
        else:
            faults[key] = value
    return inner, faults


class _Queue:
    """Frames waiting for their due time: a heap of ``(due_us, seq, t_in_us, msg)``."""

    def __init__(self) -> None:
        self.heap: list[tuple[int, int, int, can.Message]] = []
        self._seq = itertools.count()

    def push(self, due_us: int, t_in_us: int, msg: can.Message) -> None:
        heapq.heappush(self.heap, (due_us, next(self._seq), t_in_us, msg))

    def due(self, now_us: int) -> tuple[int, int, can.Message] | None:
        if self.heap and self.heap[0][0] <= now_us:
            due, _, t_in, msg = heapq.heappop(self.heap)
            return due, t_in, msg
        return None

    def next_us(self) -> int | None:
        return self.heap[0][0] if self.heap else None


class FaultBus(can.BusABC):
    """A ``can.BusABC`` around another bus, with the faults of a :class:`FaultPipeline` per direction."""

    def __init__(
        self,
        channel: Any = None,
        can_filters: Any = None,
        *,
        inner: str = "virtual",
        inner_kwargs: Mapping[str, Any] | None = None,
        direction: str = "rx",
        seed: int = 0,
        **kwargs: Any,
    ) -> None:
        if direction not in DIRECTIONS:
            raise FaultConfigError(f"fault parameter direction = {direction!r}: must be one of {', '.join(DIRECTIONS)}")
        if not isinstance(inner, str) or inner == "":
            raise FaultConfigError(f"fault parameter inner = {inner!r}: must name a python-can interface")
        inner_kw, fault_kw = _split_kwargs(kwargs, inner_kwargs)
        # build (and so validate) the pipelines before anything is opened
        rx_seed, tx_seed = (seed, seed) if direction != "both" else (seed, seed + 1)
        self._rx = FaultPipeline.from_kwargs(fault_kw, rx_seed) if direction in ("rx", "both") else FaultPipeline()
        self._tx = FaultPipeline.from_kwargs(fault_kw, tx_seed) if direction in ("tx", "both") else FaultPipeline()
        if direction == "both" and self._tx.has_sources:  # other nodes' frames are received once, not sent too
            self._tx = FaultPipeline([m for m in self._tx.models if not _is_source(m)], tx_seed)
        self.direction = direction
        self._inner = can.Bus(channel=channel, interface=inner, ignore_config=True, **inner_kw)
        self.channel = channel
        self.channel_info = f"aseha_fault({direction}) on {self._inner.channel_info}"
        self._can_protocol = self._inner.protocol
        self._t0_ns = time.monotonic_ns()
        self._wall0 = time.time()
        self._rxq = _Queue()
        self._rx_gen_us = 0  # foreign frames are generated up to here
        self._txq = _Queue()
        self._tx_gen_us = 0
        self._cond = threading.Condition()
        self._send_lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self._closing = False
        super().__init__(channel=channel, can_filters=can_filters)
        if self._tx.has_sources:
            self._start_thread()

    # ------------------------------------------------------------------ clock

    def now_us(self) -> int:
        """Microseconds since the bus was opened: the time axis of the fault windows."""
        return (time.monotonic_ns() - self._t0_ns) // 1000

    def _wall(self, t_us: int) -> float:
        return self._wall0 + t_us * 1e-6

    # ------------------------------------------------------------------ receive

    def _refill_rx(self, now: int) -> None:
        p = self._rx
        for due, msg in p.poll(now):
            self._rxq.push(due, due, msg)
        if p.has_sources and self._rx_gen_us <= now:
            t1 = now + FOREIGN_HORIZON_US
            for t, msg in p.foreign(self._rx_gen_us, t1):
                msg.timestamp = self._wall(t)
                msg.channel = self.channel
                self._rxq.push(t, t, msg)
            self._rx_gen_us = t1

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        if not self._rx.active:
            return self._inner.recv(timeout), False
        deadline = None if timeout is None else self.now_us() + max(0, round(timeout * 1e6))
        while True:
            now = self.now_us()
            self._refill_rx(now)
            got = self._rxq.due(now)
            if got is not None:
                due, t_in, msg = got
                if due != t_in:
                    msg.timestamp += (due - t_in) * 1e-6
                return msg, False
            wake = [t for t in (self._rxq.next_us(), self._rx.next_deadline_us(), deadline) if t is not None]
            if self._rx.has_sources:
                wake.append(self._rx_gen_us)
            wait = None if not wake else max(0.0, (min(wake) - now) * 1e-6)
            msg_in = self._inner.recv(wait)
            if msg_in is not None:
                t_in = self.now_us()
                for due, out in self._rx.process(msg_in, t_in):
                    self._rxq.push(due, t_in, out)
                continue
            if deadline is not None and self.now_us() >= deadline:
                now = self.now_us()
                self._refill_rx(now)
                got = self._rxq.due(now)
                if got is None:
                    return None, False
                due, t_in, msg = got
                if due != t_in:
                    msg.timestamp += (due - t_in) * 1e-6
                return msg, False

    # ------------------------------------------------------------------ transmit

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if not self._tx.active:
            self._inner.send(msg, timeout)
            return
        now = self.now_us()
        with self._cond:
            out = self._tx.process(msg, now)
            now_frames = [m for due, m in out if due <= now]
            later = [(due, m) for due, m in out if due > now]
            for due, m in later:
                self._txq.push(due, now, m)
            if later:
                self._start_thread()
                self._cond.notify()
            if self._tx.next_deadline_us() is not None:
                self._start_thread()
                self._cond.notify()
        with self._send_lock:
            for m in now_frames:
                self._inner.send(m, timeout)

    def _start_thread(self) -> None:
        if self._thread is None and not self._closing:
            self._thread = threading.Thread(target=self._tx_loop, name="aseha_fault-tx", daemon=True)
            self._thread.start()

    def _tx_loop(self) -> None:
        while True:
            with self._cond:
                if self._closing:
                    return
                now = self.now_us()
                for due, m in self._tx.poll(now):
                    self._txq.push(due, due, m)
                if self._tx.has_sources and self._tx_gen_us <= now:
                    t1 = now + FOREIGN_HORIZON_US
                    for t, m in self._tx.foreign(self._tx_gen_us, t1):
                        self._txq.push(t, t, m)
                    self._tx_gen_us = t1
                ready: list[can.Message] = []
                while (got := self._txq.due(now)) is not None:
                    ready.append(got[2])
                if not ready:
                    wake = [t for t in (self._txq.next_us(), self._tx.next_deadline_us()) if t is not None]
                    if self._tx.has_sources:
                        wake.append(self._tx_gen_us)
                    self._cond.wait(None if not wake else max(0.0, (min(wake) - now) * 1e-6))
                    continue
            with self._send_lock:
                for m in ready:
                    try:
                        self._inner.send(m)
                    except can.CanError as exc:  # the inner bus refused: log, keep serving
                        LOG.warning("aseha_fault: delayed frame 0x%X not sent: %s", m.arbitration_id, exc)

    def flush_tx_buffer(self) -> None:
        with self._cond:
            self._txq = _Queue()
        self._inner.flush_tx_buffer()

    # ------------------------------------------------------------------ state and lifetime

    @property
    def inner(self) -> can.BusABC:
        """The wrapped bus."""
        return self._inner

    @property
    def state(self) -> can.BusState:
        return self._inner.state

    @state.setter
    def state(self, new_state: can.BusState) -> None:
        self._inner.state = new_state

    def shutdown(self) -> None:
        if self._is_shutdown:
            return
        with self._cond:
            self._closing = True
            self._cond.notify_all()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        super().shutdown()
        self._inner.shutdown()


def _is_source(model: object) -> bool:
    return isinstance(model, ForeignTraffic | Babble)


__all__ = ["DIRECTIONS", "FORWARDED", "FaultBus"]
