"""``plant_sim.sensors.Sensors``: the noise drawn in blocks is the noise a draw per channel and
sample gives (the same doubles, in the same order, across block boundaries, whichever channels
are noisy), and the quantization rounds to the resolution."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from plant_sim.sensors import _NOISE_BLOCK, Measurement, Sensors, SensorSpec, SensorSuite


def _one_draw_each(suite: SensorSuite, seed: int, states: list[tuple[float, float, float]]) -> list[Measurement]:
    """The reference: one ``standard_normal()`` per noisy channel of each sample, in channel order."""
    rng = np.random.default_rng(seed + 7919)

    def channel(v: float, spec: SensorSpec) -> float:
        if spec.noise_std > 0.0:
            v += spec.noise_std * float(rng.standard_normal())
        return round(v / spec.resolution) * spec.resolution if spec.resolution > 0.0 else v

    return [
        Measurement(channel(x, suite.position), channel(pp, suite.pressure), channel(pr, suite.pressure))
        for x, pp, pr in states
    ]


def _bits(ms: list[Measurement]) -> bytes:
    return b"".join(struct.pack("<3d", m.x_L, m.P_p, m.P_r) for m in ms)


@pytest.mark.parametrize(
    "suite",
    [
        SensorSuite(SensorSpec(1e-6, 2e-6), SensorSpec(1e3, 5e3)),  # all three channels noisy
        SensorSuite(SensorSpec(1e-6, 0.0), SensorSpec(0.0, 5e3)),  # the position noise-free
        SensorSuite(SensorSpec(0.0, 2e-6), SensorSpec(400.0, 0.0)),  # only the position noisy
        SensorSuite(),  # ideal: no draw at all
    ],
)
def test_block_noise_is_one_draw_per_channel(suite: SensorSuite) -> None:
    n = 3 * _NOISE_BLOCK + 7  # samples across several blocks, whatever their draws per sample
    rng = np.random.default_rng(1)
    states = [(float(a), float(b), float(c)) for a, b, c in rng.normal([0.01, 9e6, 4e6], [0.01, 1e6, 1e6], (n, 3))]
    sensors = Sensors(suite, seed=42)
    got = [sensors.sample(*s) for s in states]
    assert _bits(got) == _bits(_one_draw_each(suite, 42, states))


def test_ideal_sensors_give_each_value_as_it_is() -> None:
    """No noise and no quantization: the very doubles, -0.0, NaN and infinities included, and no
    draw from the generator."""
    sensors = Sensors(SensorSuite(), seed=3)
    for v in (0.0123, -0.0, float("nan"), float("inf"), 5e-324):
        m = sensors.sample(v, -v, 2.0 * v)
        assert _bits([m]) == struct.pack("<3d", v, -v, 2.0 * v)
    assert sensors._next == 0 and sensors._noise == []
    ref = np.random.default_rng(3 + 7919).standard_normal()
    assert sensors._rng.standard_normal() == ref  # the generator was not touched


def test_quantization_rounds_to_the_resolution() -> None:
    m = Sensors(SensorSuite(SensorSpec(0.5, 0.0), SensorSpec(400.0, 0.0))).sample(1.26, 1001.0, 1199.0)
    assert (m.x_L, m.P_p, m.P_r) == (1.5, 1200.0, 1200.0)
