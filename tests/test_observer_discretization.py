"""The discrete observer is stable over the whole envelope (x_L in +-0.05 m, w in [w_min, w_max])."""

from __future__ import annotations

import numpy as np
import pytest

from ecu_emulator.config import DEFAULT, PRINTED, ParamSet
from ecu_emulator.ecu.mil.observers import PABESO, error_matrix, gains, sampled_error_transition
from plant_sim.params import PlantParams
from plant_sim.sensors import Measurement
from plant_sim.third_order import ThirdOrderModel

P = PlantParams()
MODEL = ThirdOrderModel(P)


def _rho(M: np.ndarray) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(M))))


@pytest.mark.parametrize("ps", [PRINTED, DEFAULT], ids=lambda p: p.name)
def test_spectral_radius_below_one_over_envelope(ps: ParamSet) -> None:
    op, T = ps.observer, ps.ecu.T
    worst = 0.0
    for x in np.linspace(-0.05, 0.05, 21):
        t = MODEL.terms(float(x), 3e6, 1e6)
        for w in np.linspace(op.w_min, op.w_max, 26):
            g = gains(op.l, float(w))
            M = sampled_error_transition(t.alpha_h, t.beta_h, g, T)
            rho = _rho(M)
            # the discrete spectrum is the continuous one mapped by exp(T lambda), to 1e-6
            lam = np.linalg.eigvals(error_matrix(t.alpha_h, t.beta_h, g))
            assert np.all(lam.real < 0), "continuous error dynamics must be Hurwitz"
            assert rho == pytest.approx(float(np.max(np.abs(np.exp(T * lam)))), abs=2e-6)
            worst = max(worst, rho)
    assert worst < 1.0


def test_forward_euler_would_be_unstable() -> None:
    """The reason for RK4: forward Euler of the same error dynamics has rho > 1 at w = 15
    (docs/reconstruction.md, section 2)."""
    t = MODEL.terms(0.0, 3e6, 1e6)
    A = error_matrix(t.alpha_h, t.beta_h, gains((4.0, 6.0, 4.0, 1.0), 15.0))
    assert _rho(np.eye(4) + 1e-3 * A) == pytest.approx(1.0023, abs=3e-4)


def test_slowest_error_pole_is_about_minus_0_05_per_second() -> None:
    """Binomial gains with alpha_h inside A_h leave a pole near -0.05 s^-1 at w = 15
    (docs/reconstruction.md, section 2)."""
    t = MODEL.terms(0.0, 3e6, 1e6)
    lam = np.linalg.eigvals(error_matrix(t.alpha_h, t.beta_h, gains((4.0, 6.0, 4.0, 1.0), 15.0)))
    assert -0.08 < float(np.max(lam.real)) < -0.03


def test_implementation_follows_the_analysed_transition() -> None:
    """Drive the observer class with a 'plant' that obeys the same discrete model: e+ = M e exactly."""
    op, T = DEFAULT.observer, DEFAULT.ecu.T
    obs = PABESO(op, P, T)
    x, Pp, Pr = 0.01, 2.8e6, 0.9e6
    terms = MODEL.terms(x, Pp, Pr)
    z_true = np.array([x, 0.0, 0.0, 3.0])
    obs.reset((x - 2e-5, 1e-3, -0.02, 0.0))
    u = 0.0
    # the true state follows z' = A z + b with the same RK4 step (no innovation)
    A = error_matrix(terms.alpha_h, terms.beta_h, (0.0, 0.0, 0.0, 0.0))
    b = np.array([0.0, 0.0, terms.gamma(u) * u + terms.d_phy, 0.0])
    M = T * A
    eye = np.eye(4)
    R = eye + M @ (eye + M @ (eye + M @ (eye + M / 4.0) / 3.0) / 2.0)
    S = eye + M @ (eye + M @ (eye + M / 4.0) / 3.0) / 2.0
    for _ in range(20):
        est = obs.estimate(Measurement(float(z_true[0]), Pp, Pr), terms)
        e = z_true - np.array(est.z)
        obs.propagate(u)
        z_true = R @ z_true + T * S @ b
        e_next = z_true - np.array(obs.z)
        Md = sampled_error_transition(terms.alpha_h, terms.beta_h, est.gains, T)
        assert np.allclose(e_next, Md @ e, rtol=1e-9, atol=1e-12)
