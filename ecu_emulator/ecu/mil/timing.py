"""The ECU's knowledge of its own commands in time: which valve command was in effect when, and
when the next one will take effect (the float reference of the firmware's ``ecu_timing``).

Time base: the plant's sample slots k, s_k = k T. Every delay is a duration in integer
microseconds relative to a slot, so the ECU needs no clock shared with the plant: its own
release times r appear only as differences of two of them. ``docs/delay-compensation.md``
derives the estimate below; in short, for a command c computed for slot src_c at release r_c and
found in effect, by the plant's echo, ``age`` us before the sample of slot k:

    d_c  = (k - src_c) T - age                        measured delay from s_src to actuation
    dhat(src, r) = d_m + (r - r_m) - (src - src_m) T   the delay of a command released at r for
                                                       slot src, m the newest measured command

(the sampling-to-release part changes with r, the release-to-actuation part is taken from m).
Commands take effect in the order they were sent.
"""

from __future__ import annotations

from bisect import bisect_right
from dataclasses import dataclass

RING = 16  # commands remembered (the firmware's ring has the same length)


@dataclass(slots=True)
class Command:
    src: int  # slot it was computed for
    u: float  # A
    r_us: int  # release time, ECU clock
    d_us: int  # delay from s_src to actuation, us (measured or predicted)
    measured: bool


class CommandHistory:
    """The last ``RING`` commands with their (measured or predicted) actuation delays.

    Alongside the commands it keeps three things, so that a release need not pass over the ring:
    their apply times on the slot grid (``apply_times``), which ``segments`` bisects for the
    command in effect at an instant (the firmware's ``ecu_timing_prepare`` keeps the same times for
    a slot); how many are not measured yet; whether their slots ascend (the ECU's do), in which
    case a slot has one command at most and the echoed one is looked up from the newest. Change
    the commands only through ``add``, ``note_echo`` and ``clear``, which keep these right."""

    def __init__(self, T_us: int, d0_us: int, compensate: bool) -> None:
        self.T_us = T_us
        self.d0_us = d0_us
        self.compensate = compensate
        self.cmds: list[Command] = []
        self._at: list[int] | None = []  # apply_times(); None: to be recomputed
        self._pending = 0  # commands not measured
        self._ascending = True  # each command's slot after its predecessor's

    def clear(self) -> None:
        self.cmds.clear()
        self._at = []
        self._pending = 0
        self._ascending = True

    def apply_times(self) -> list[int]:
        """When each command takes effect, us from s_0: s_src + d_us, raised to its predecessor's
        where a command predicted earlier waits for it (they take effect in the order sent), so
        the list is non-decreasing."""
        at = self._at
        if at is None or len(at) != len(self.cmds):
            T = self.T_us
            at = []
            prev = None
            for c in self.cmds:
                p = c.src * T + c.d_us
                if prev is not None and p < prev:
                    p = prev
                at.append(p)
                prev = p
            self._at = at
        return at

    def find(self, src: int) -> Command | None:
        """The first command computed for slot src (None: none)."""
        if self._ascending:  # one at most, most often among the newest
            for c in reversed(self.cmds):
                if c.src <= src:
                    return c if c.src == src else None
            return None
        for c in self.cmds:
            if c.src == src:
                return c
        return None

    def newest_measured(self) -> Command | None:
        for c in reversed(self.cmds):
            if c.measured:
                return c
        return None

    def dhat(self, src: int, r_us: int) -> int:
        """Predicted delay from s_src to actuation of a command released at r_us (>= 0)."""
        if not self.compensate:
            return 0
        m = self.newest_measured()
        if m is None:
            return self.d0_us
        return max(0, m.d_us + (r_us - m.r_us) - (src - m.src) * self.T_us)

    def note_echo(self, k: int, src: int | None, age_us: int | None) -> None:
        """The sample of slot k says command ``src`` was in effect, applied ``age_us`` before it
        (None: age unknown). Measures it and re-predicts the commands not yet applied."""
        if not self.compensate:
            return
        T = self.T_us
        cmds = self.cmds
        if src is not None and age_us is not None:
            e = self.find(src)
            if e is not None:
                d = (k - src) * T - age_us
                if d != e.d_us:
                    e.d_us = d
                    self._at = None
                if not e.measured:
                    e.measured = True
                    self._pending -= 1
        if not self._pending:
            return
        m = self.newest_measured()  # dhat's m: the loop below measures none
        for c in cmds:
            if not c.measured:
                # dhat(c.src, c.r_us)
                d = self.d0_us if m is None else max(0, m.d_us + (c.r_us - m.r_us) - (c.src - m.src) * T)
                if src is not None and c.src > src:  # not in effect at s_k yet
                    d = max(d, (k - c.src) * T + 1)
                if d != c.d_us:
                    c.d_us = d
                    self._at = None

    def add(self, src: int, u: float, r_us: int, d_us: int) -> None:
        cmds = self.cmds
        c = Command(src, u, r_us, d_us if self.compensate else 0, not self.compensate)
        if cmds and src <= cmds[-1].src:
            self._ascending = False
        if not c.measured:
            self._pending += 1
        cmds.append(c)
        at = self._at
        if at is not None:
            p = src * self.T_us + c.d_us
            at.append(at[-1] if at and p < at[-1] else p)
        if len(cmds) > RING:
            if not cmds[0].measured:
                self._pending -= 1
            del cmds[0]
            if at is not None:
                # the times stay those of the remaining commands unless the dropped one held the
                # next one back
                if at[0] <= cmds[0].src * self.T_us + cmds[0].d_us:
                    del at[0]
                else:
                    self._at = None

    def segments(self, k: int, t0_us: int, t1_us: int) -> list[tuple[int, float]]:
        """The applied command over [t0, t1] (us relative to s_k) as (length_us, u) pieces."""
        cmds = self.cmds
        if not cmds:
            return [(t1_us - t0_us, 0.0)]
        at = self.apply_times()
        s_k = k * self.T_us
        # the commands in effect by t0 are a prefix (the times are non-decreasing); the last of
        # them, or before the first command its value, is the input at t0
        i = bisect_right(at, s_k + t0_us)
        u_cur = cmds[i - 1].u if i > 0 else cmds[0].u
        out: list[tuple[int, float]] = []
        ta = t0_us
        n = len(at)
        while i < n and at[i] - s_k < t1_us:
            p = at[i] - s_k
            if p > ta:
                out.append((p - ta, u_cur))
            u_cur = cmds[i].u
            ta = p
            i += 1
        out.append((t1_us - ta, u_cur))
        return out
