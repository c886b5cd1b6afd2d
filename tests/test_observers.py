"""Bandwidth laws (eqs. 7-9, SESO, VBESO) and the smoothing filter (eq. 8)."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from ecu_emulator.config import DEFAULT
from ecu_emulator.ecu.mil.observers import PABESO, SESO, VBESO, gains, make_observer, pabeso_bandwidth
from plant_sim.params import PlantParams
from plant_sim.sensors import Measurement
from plant_sim.third_order import ThirdOrderModel

OP = DEFAULT.observer
P = PlantParams()
T = 1e-3
TERMS = ThirdOrderModel(P).terms(0.0, 3e6, 1e6)


def test_gains_eq9() -> None:
    assert gains((4.0, 6.0, 4.0, 1.0), 10.0) == (40.0, 600.0, 4000.0, 10000.0)


@given(st.floats(-2e7, 4e7))
def test_pabeso_bandwidth_law_eq7(P_L: float) -> None:
    w = pabeso_bandwidth(OP, P_L)
    assert OP.w_min <= w <= OP.w_max
    dev = abs(P_L - OP.P_nom)
    if dev < OP.delta_P:
        assert w == OP.w_min
    else:
        expect = OP.w_min + (OP.w_max - OP.w_min) * math.tanh(OP.eta * (dev - OP.delta_P) / OP.P_max)
        assert w == pytest.approx(expect)


def test_pabeso_law_is_symmetric_and_monotone() -> None:
    ws = [pabeso_bandwidth(OP, OP.P_nom + d) for d in (1.5e6, 3e6, 6e6, 12e6)]
    assert ws == sorted(ws) and ws[0] > OP.w_min
    assert pabeso_bandwidth(OP, OP.P_nom - 3e6) == pabeso_bandwidth(OP, OP.P_nom + 3e6)


def _meas_for_PL(P_L: float) -> Measurement:
    Pr = 1e6
    return Measurement(0.0, P_L + Pr * P.A_r / P.A_p, Pr)


def test_smoothing_filter_eq8_step_response() -> None:
    """A step of w_d passes K_f of its height at once, then closes with time constant tau."""
    obs = PABESO(OP, P, T)
    obs.reset((0.0, 0.0, 0.0, 0.0))
    obs.estimate(_meas_for_PL(OP.P_nom), TERMS)
    obs.propagate(0.0)
    hi = OP.P_nom + 8e6
    w_d = pabeso_bandwidth(OP, hi)
    jump = w_d - OP.w_min
    ws = []
    for _ in range(round(OP.tau / T) + 1):
        ws.append(obs.estimate(_meas_for_PL(hi), TERMS).w)
        obs.propagate(0.0)
    assert ws[0] - OP.w_min == pytest.approx(OP.K_f * jump, rel=1e-9)
    # after tau: K_f + (1 - K_f)(1 - e^-1) of the jump (exact discretization of eq. 8)
    frac = (ws[-1] - OP.w_min) / jump
    assert frac == pytest.approx(OP.K_f + (1 - OP.K_f) * (1 - math.exp(-1.0)), rel=1e-9)


def test_seso_and_vbeso_laws() -> None:
    s = SESO(OP, P, T)
    s.reset((0.0, 0.0, 0.0, 0.0))
    assert s.estimate(Measurement(0.5 * OP.seso_eps, 3e6, 1e6), TERMS).w == OP.w_min
    assert s.estimate(Measurement(2 * OP.seso_eps, 3e6, 1e6), TERMS).w == pytest.approx(OP.w_max)
    v = VBESO(OP, P, T)
    v.reset((0.0, 0.0, 0.0, 0.0))
    assert v.estimate(Measurement(0.5 * OP.vbeso_delta, 3e6, 1e6), TERMS).w == OP.w_min
    big = v.estimate(Measurement(1.0, 3e6, 1e6), TERMS).w
    assert OP.w_max - 0.01 < big <= OP.w_max  # approaches, never exceeds, w_max
    e = OP.vbeso_delta + 1e-4
    mid = v.estimate(Measurement(e, 3e6, 1e6), TERMS).w
    assert mid == pytest.approx(OP.w_min + (OP.w_max - OP.w_min) * 2 / math.pi * math.atan(1.0))


def test_make_observer_rejects_unknown() -> None:
    with pytest.raises(ValueError, match="unknown observer"):
        make_observer("KALMAN", OP, P, T)


def test_observer_converges_to_constant_disturbance_at_its_slowest_pole() -> None:
    """Open loop on the exact model with d_ext = 5: z4 -> 5, e4 decays like exp(lambda_slow t)."""
    import numpy as np

    from ecu_emulator.ecu.mil.observers import error_matrix

    obs = PABESO(OP, P, T)
    x = 0.0
    obs.reset((x, 0.0, 0.0, 0.0))
    # hold the plant still (u balancing d in the model), measurement constant at x
    lam = np.linalg.eigvals(error_matrix(TERMS.alpha_h, TERMS.beta_h, gains(OP.l, OP.w_min)))
    slow = float(np.max(lam.real))
    # with y constant and the disturbance cancelled by u (gamma u + d_phy + d = 0), z4 should go to
    # d only through e; emulate: u = -(d_phy + d) / gamma
    d = 5.0
    u = -(TERMS.d_phy + d) / TERMS.gamma_pos
    assert u > 0
    n = 20000
    for _ in range(n):
        obs.estimate(Measurement(x, 3e6, 1e6), TERMS)
        obs.propagate(u)
    e4 = d - obs.z[3]
    assert 0 < e4 / d < 1.0
    assert e4 / d == pytest.approx(math.exp(slow * n * T), rel=0.1)
