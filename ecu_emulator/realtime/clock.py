"""A scheduler paced by the wall clock, with the interface of the virtual-time one (``at``,
``now_us``), so that the bench's nodes run on it unchanged.

Time is CLOCK_REALTIME microseconds since ``epoch_us`` (slot 0's sampling instant). An event is
run at its instant or, when the process was late, as soon as it can; its action gets the instant
it was due (the plant samples its model at that instant, the ECU keeps its grid), and how late
it started is recorded. Between events the loop waits for frames on the medium, so a frame is
handled when it arrives.
"""

from __future__ import annotations

import heapq
import itertools
import threading
import time
from collections.abc import Callable

from ecu_emulator.canbus.vtime import PRIO_TASK, Action, Scheduler


def realtime_us() -> int:
    """CLOCK_REALTIME in integer microseconds since the Unix epoch."""
    return time.time_ns() // 1000


class WallScheduler(Scheduler):
    def __init__(self, epoch_us: int) -> None:
        super().__init__()
        self.epoch_us = epoch_us
        self._wheap: list[tuple[int, int, int, Action]] = []
        self._wseq = itertools.count()
        self.lateness_us: list[int] = []  # per task event (sampling, release deadline): start - due

    def clock_us(self) -> int:
        return realtime_us() - self.epoch_us

    def at(self, t_us: int, action: Action, prio: int = PRIO_TASK) -> None:
        """Run ``action(t_us)`` at ``t_us``; an instant already past runs at the next chance."""
        heapq.heappush(self._wheap, (t_us, prio, next(self._wseq), action))

    def run_until(self, t_end_us: int) -> None:  # the virtual-time entry point does not apply
        raise TypeError("WallScheduler runs with run_wall(end, wait)")

    def run_wall(
        self, t_end_us: int, wait: Callable[[float], None], stop: threading.Event | None = None
    ) -> None:
        """Run the events due before ``t_end_us`` (until ``stop``); ``wait(timeout_s)`` waits for (and handles) at
        most one frame, returning at its arrival or after the timeout."""
        h = self._wheap
        while stop is None or not stop.is_set():
            now = self.clock_us()
            if h and h[0][0] <= min(now, t_end_us - 1):  # every event due before the end runs
                t, prio, _, action = heapq.heappop(h)
                self.now_us = now
                if prio == PRIO_TASK:
                    self.lateness_us.append(now - t)
                action(t)
                continue
            if now >= t_end_us:
                break
            nxt = h[0][0] if h else t_end_us
            self.now_us = now
            wait(max(0, min(nxt, t_end_us) - now) * 1e-6)
