"""Position and pressure sensors: sampling with a resolution (quantization) and Gaussian noise."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from plant_sim.value_type import value_type


@dataclass(frozen=True, slots=True)
class SensorSpec:
    """One channel: ``resolution`` (LSB, 0 = ideal) and ``noise_std`` (same unit, 0 = none)."""

    resolution: float = 0.0
    noise_std: float = 0.0

    def __post_init__(self) -> None:
        if self.resolution < 0.0 or self.noise_std < 0.0:
            raise ValueError("sensor resolution and noise must be >= 0")


@dataclass(frozen=True, slots=True)
class SensorSuite:
    position: SensorSpec = SensorSpec()
    pressure: SensorSpec = SensorSpec()


@value_type
class Measurement:
    x_L: float  # m
    P_p: float  # Pa
    P_r: float  # Pa


_NOISE_BLOCK = 256  # standard normal draws taken from the generator at a time


class Sensors:
    """Samples the plant state; noise from a seeded generator, then rounding to the resolution.

    The noise is drawn ``_NOISE_BLOCK`` values at a time and used in order: numpy's ``Generator``
    fills an array with the values that as many single draws give, in the same order, so each
    sample gets the noise a draw per channel would give it (tests/test_sensors.py), for a
    fraction of the cost of a draw."""

    def __init__(self, suite: SensorSuite, seed: int = 0) -> None:
        self.suite = suite
        self._rng = np.random.default_rng(seed + 7919)
        self._noise: list[float] = []  # drawn, not yet used from _next on
        self._next = 0
        ideal = SensorSpec()
        self._ideal = suite.position == ideal and suite.pressure == ideal  # each value as it is

    @staticmethod
    def _quantize(v: float, q: float) -> float:
        return round(v / q) * q if q > 0.0 else v

    def _standard_normal(self) -> float:
        i = self._next
        if i == len(self._noise):
            self._noise = self._rng.standard_normal(_NOISE_BLOCK).tolist()
            i = 0
        self._next = i + 1
        return self._noise[i]

    def _channel(self, v: float, spec: SensorSpec) -> float:
        if spec.noise_std > 0.0:
            v += spec.noise_std * self._standard_normal()
        return self._quantize(v, spec.resolution)

    def sample(self, x_L: float, P_p: float, P_r: float) -> Measurement:
        if self._ideal:  # no noise, no quantization: what _channel returns, without its calls
            return Measurement(x_L, P_p, P_r)
        s = self.suite
        return Measurement(
            self._channel(x_L, s.position),
            self._channel(P_p, s.pressure),
            self._channel(P_r, s.pressure),
        )
