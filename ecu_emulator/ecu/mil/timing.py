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

from dataclasses import dataclass

RING = 16  # commands remembered (the firmware's ring has the same length)


@dataclass
class Command:
    src: int  # slot it was computed for
    u: float  # A
    r_us: int  # release time, ECU clock
    d_us: int  # delay from s_src to actuation, us (measured or predicted)
    measured: bool


class CommandHistory:
    """The last ``RING`` commands with their (measured or predicted) actuation delays."""

    def __init__(self, T_us: int, d0_us: int, compensate: bool) -> None:
        self.T_us = T_us
        self.d0_us = d0_us
        self.compensate = compensate
        self.cmds: list[Command] = []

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
        if src is not None and age_us is not None:
            for c in self.cmds:
                if c.src == src:
                    c.d_us = (k - c.src) * T - age_us
                    c.measured = True
                    break
        for c in self.cmds:
            if not c.measured:
                c.d_us = self.dhat(c.src, c.r_us)
                if src is not None and c.src > src:  # not in effect at s_k yet
                    c.d_us = max(c.d_us, (k - c.src) * T + 1)

    def add(self, src: int, u: float, r_us: int, d_us: int) -> None:
        self.cmds.append(Command(src, u, r_us, d_us if self.compensate else 0, not self.compensate))
        if len(self.cmds) > RING:
            del self.cmds[0]

    def segments(self, k: int, t0_us: int, t1_us: int) -> list[tuple[int, float]]:
        """The applied command over [t0, t1] (us relative to s_k) as (length_us, u) pieces."""
        out: list[tuple[int, float]] = []
        if not self.cmds:
            return [(t1_us - t0_us, 0.0)]
        T = self.T_us
        u_cur = self.cmds[0].u  # before the first command: taken as the first one
        ta = t0_us
        prev = None
        for c in self.cmds:
            p = (c.src - k) * T + c.d_us
            if prev is not None and p < prev:
                p = prev  # in the order they were sent
            prev = p
            if p <= t0_us:
                u_cur = c.u
                continue
            if p >= t1_us:
                break
            if p > ta:
                out.append((p - ta, u_cur))
            u_cur = c.u
            ta = p
        out.append((t1_us - ta, u_cur))
        return out
