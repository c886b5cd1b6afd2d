"""Disturbance profiles of time: step, sine, noise and sums of them.

A profile maps time (s) to a value and knows its time derivative (needed for the true jerk-channel
disturbance of a force input, ``-dF/dt / m``). Noise is Gaussian, seeded, and held over a fixed
period (zero-order hold), so a run is reproducible and RK4 stages inside one hold see one value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np


class Profile(Protocol):
    def value(self, t: float) -> float: ...

    def rate(self, t: float) -> float: ...


@dataclass(frozen=True, slots=True)
class Zero:
    def value(self, t: float) -> float:
        return 0.0

    def rate(self, t: float) -> float:
        return 0.0


@dataclass(frozen=True, slots=True)
class Step:
    """``amplitude`` for ``t_on <= t < t_off``, else 0 (the paper's d_ext1 = 10 for 1 <= t < 5 s)."""

    amplitude: float
    t_on: float = 0.0
    t_off: float = math.inf

    def value(self, t: float) -> float:
        return self.amplitude if self.t_on <= t < self.t_off else 0.0

    def rate(self, t: float) -> float:
        return 0.0


@dataclass(frozen=True, slots=True)
class Sine:
    """``amplitude * sin(2 pi f t + phase)`` (the paper's 3 sin(0.4 pi t) has f = 0.2 Hz)."""

    amplitude: float
    freq_hz: float
    phase: float = 0.0

    def value(self, t: float) -> float:
        return self.amplitude * math.sin(2.0 * math.pi * self.freq_hz * t + self.phase)

    def rate(self, t: float) -> float:
        w = 2.0 * math.pi * self.freq_hz
        return self.amplitude * w * math.cos(w * t + self.phase)


@dataclass(frozen=True)
class Noise:
    """``sigma * n(t)``, n ~ N(0, 1) drawn every ``hold`` seconds from ``seed``, for ``duration`` s."""

    sigma: float
    seed: int = 0
    hold: float = 1e-3
    duration: float = 60.0
    _samples: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.hold <= 0.0:
            raise ValueError("noise hold must be > 0")
        n = math.ceil(self.duration / self.hold) + 2
        rng = np.random.default_rng(self.seed)
        object.__setattr__(self, "_samples", self.sigma * rng.standard_normal(n))

    def value(self, t: float) -> float:
        i = int(t / self.hold + 1e-9)
        if i < 0:
            return 0.0
        s = self._samples
        return float(s[i]) if i < len(s) else float(s[-1])

    def rate(self, t: float) -> float:
        return 0.0


@dataclass(frozen=True)
class Sum:
    """The parts added in order from +0.0, one rounding per part. On Python 3.11 these are the
    doubles of ``sum()``, which starts from the int 0 (0 + x is x, but 0 + -0.0 is +0.0, as
    +0.0 + -0.0 is); the loop keeps them on later versions, whose ``sum()`` of floats compensates
    its roundings. The bench's C twin (firmware/host/bench_plant.c) adds in the same order."""

    parts: tuple[Profile, ...]

    def value(self, t: float) -> float:
        acc = 0.0
        for p in self.parts:
            acc += p.value(t)
        return acc

    def rate(self, t: float) -> float:
        acc = 0.0
        for p in self.parts:
            acc += p.rate(t)
        return acc


@dataclass(frozen=True)
class Disturbances:
    """Everything that acts on the plant from outside the control loop.

    ``jerk`` is in m/s^3 and enters eq. 6's jerk channel exactly: the plant realises it as the
    cap-side chamber flow ``w_p = jerk * m_L * V_p / (beta_e * A_p)`` (eq. 2). ``force`` is the
    external force F_f on the sprung mass in N (eq. 1, opposing the hydraulic force).
    """

    jerk: Profile = field(default_factory=Zero)
    force: Profile = field(default_factory=Zero)


def paper_step(amplitude: float = 10.0, t_on: float = 1.0, t_off: float = 5.0) -> Step:
    """Case 1 of the paper: d_ext1 = 10 for 1 <= t < 5 s."""
    return Step(amplitude, t_on, t_off)


def paper_compound(seed: int = 0, duration: float = 60.0, hold: float = 1e-3) -> Sum:
    """Case 2 of the paper: d_ext2 = 3 sin(0.4 pi t) + 0.1 n(t), n ~ N(0, 1)."""
    return Sum((Sine(3.0, 0.2), Noise(0.1, seed=seed, hold=hold, duration=duration)))
