"""A scheduler paced by the wall clock, with the interface of the virtual-time one (``at``,
``now_us``), so that the bench's nodes run on it unchanged.

Time is CLOCK_REALTIME microseconds since ``epoch_us`` (slot 0's sampling instant). An event is
run at its instant or, when the process was late, as soon as it can; its action gets the instant
it was due (the plant samples its model at that instant, the ECU keeps its grid), and how late
it started is recorded. Between events the loop waits for frames on the medium; frames and events
are handled in the order of their times.

``slowdown`` K >= 1 runs the bench K times slower than real time: a bench microsecond lasts K
wall microseconds. A machine K times slower than the one the loop was designed for (an emulated
guest) then keeps the timing relations of the 1 kHz loop while its wall-clock period is K ms.
Lateness is recorded in wall microseconds.
"""

from __future__ import annotations

import heapq
import threading
import time
from typing import Protocol

from ecu_emulator.canbus.vtime import PRIO_ARB, PRIO_TASK, Action, Scheduler


def realtime_us() -> int:
    """CLOCK_REALTIME in integer microseconds since the Unix epoch."""
    return time.time_ns() // 1000


class WallScheduler(Scheduler):
    def __init__(self, epoch_us: int, slowdown: float = 1.0) -> None:
        super().__init__()
        if not slowdown >= 1.0:
            raise ValueError(f"slowdown must be >= 1, got {slowdown}")
        self.epoch_us = epoch_us
        self.slowdown = slowdown
        self.lateness_us: list[int] = []  # per task event (sampling, release deadline): start - due

    def bench_us(self, wall_us: int) -> int:
        """Bench time of a CLOCK_REALTIME instant (us since the Unix epoch)."""
        return round((wall_us - self.epoch_us) / self.slowdown)

    def clock_us(self) -> int:
        return self.bench_us(realtime_us())

    def at(self, t_us: int, action: Action, prio: int = PRIO_TASK) -> None:
        """Run ``action(t_us)`` at ``t_us``; an instant already past runs at the next chance."""
        heapq.heappush(self._heap, (t_us, prio, next(self._seq), action))

    def at_reserved(self, t_us: int, action: Action, prio: int, key: int) -> None:
        """``at`` with an insertion-order key from ``reserve``; an instant already past runs at
        the next chance."""
        heapq.heappush(self._heap, (t_us, prio, key, action))

    def after_instant(self, action: Action) -> None:
        """An event of the lowest priority at the current instant (run_wall has no instants to close)."""
        self.at(self.now_us, action, PRIO_ARB)

    def run_until(self, t_end_us: int) -> None:  # the virtual-time entry point does not apply
        raise TypeError("WallScheduler runs with run_wall(end, medium)")

    def run_wall(self, t_end_us: int, medium: FrameSource, stop: threading.Event | None = None) -> None:
        """Run the events due before ``t_end_us`` and the frames ``medium`` receives, in the order
        of their times (a frame received before an event's instant is handled before it, even
        when the process got to both late), until ``stop``."""
        h = self._heap
        while stop is None or not stop.is_set():
            now = self.clock_us()
            medium.drain()
            te = h[0][0] if h and h[0][0] <= min(now, t_end_us - 1) else None
            tf = medium.next_frame_us()
            if tf is not None and (te is None or tf <= te):
                medium.deliver_next()
                continue
            if te is not None:
                t, prio, _, action = heapq.heappop(h)
                self.now_us = now
                if prio == PRIO_TASK:
                    self.lateness_us.append(round((now - t) * self.slowdown))
                action(t)
                continue
            if now >= t_end_us:
                break
            nxt = h[0][0] if h else t_end_us
            self.now_us = now
            medium.receive(max(0, min(nxt, t_end_us) - now) * 1e-6 * self.slowdown)


class FrameSource(Protocol):
    """What ``run_wall`` needs of the medium (``medium.WallMedium``)."""

    def drain(self) -> None: ...

    def receive(self, timeout_s: float) -> bool: ...

    def next_frame_us(self) -> int | None: ...

    def deliver_next(self) -> None: ...
