"""The third-order form of the ASEHA (paper eq. 6) from measured x_L, P_p, P_r.

Derived by differentiating the force balance (eq. 1) and substituting eqs. 2-3 with Remark 2's
leakage approximation ``(P_p - P_r)(A_p + A_r) ~ 2 (P_p A_p - P_r A_r)``. With

    cl = 2 beta_e c_ip / (A_p + A_r) * (A_p / V_p + A_r / V_r)

the terms are (docs/reconstruction.md, section 1; the printed ``A_p/V_r`` twice in gamma_u is a typo):

    alpha_h = -(beta_e / m)(A_p^2 / V_p + A_r^2 / V_r) - cl * B / m
    beta_h  = -B / m - cl
    gamma_u = (beta_e / m) k_t k_sv (A_p Psi_1 / V_p + A_r Psi_2 / V_r)
    d_phy   = -cl * g + (beta_e / m)(A_r / V_r) c_ep P_r

so that  x3' = alpha_h x2 + beta_h x3 + gamma_u u + d_phy + d_ext  with x3 = x_L''.
This module is the float reference of the firmware's ``aseha_model`` and is shared by the plant
tests, the observers and the controllers.
"""

from __future__ import annotations

import math

from plant_sim.params import PlantParams
from plant_sim.value_type import value_type


def _sqrt0(v: float) -> float:
    """Square root guarded at zero pressure drop (the model keeps gamma_u >= 0)."""
    return math.sqrt(v) if v > 0.0 else 0.0


def psi(p: PlantParams, P_p: float, P_r: float, positive: bool) -> tuple[float, float]:
    """Direction-dependent pressure-flow terms (Psi_1, Psi_2) of eq. 4 for sign(u)."""
    if positive:
        return _sqrt0(p.P_s - P_p), _sqrt0(P_r - p.P_0)
    return _sqrt0(P_p - p.P_0), _sqrt0(p.P_s - P_r)


@value_type
class ModelTerms:
    alpha_h: float  # s^-2
    beta_h: float  # s^-1
    gamma_pos: float  # m/s^3 per A, for u >= 0
    gamma_neg: float  # m/s^3 per A, for u < 0
    d_phy: float  # m/s^3

    def gamma(self, u: float) -> float:
        return self.gamma_pos if u >= 0.0 else self.gamma_neg


class ThirdOrderModel:
    """Eq. 6 coefficients for a nominal parameter set, evaluated from measurements."""

    def __init__(self, p: PlantParams) -> None:
        self.p = p
        self._bm = p.beta_e / p.m_L
        self._cl0 = 2.0 * p.beta_e * p.c_ip / (p.A_p + p.A_r)
        self._gq = self._bm * p.k_q
        self._beta0 = -p.B / p.m_L  # beta_h without the leakage term

    def derived_constants(self) -> tuple[float, float, float, float]:
        """The doubles ``terms`` uses beside ``p``'s own, as this constructor computed them:
        (beta_e / m_L, 2 beta_e c_ip / (A_p + A_r), that first one times k_q, -B / m_L); a twin of
        ``terms`` elsewhere takes these to compute the same doubles."""
        return self._bm, self._cl0, self._gq, self._beta0

    def cl(self, x: float) -> float:
        p = self.p
        return self._cl0 * (p.A_p / p.V_p(x) + p.A_r / p.V_r(x))

    def terms(self, x: float, P_p: float, P_r: float) -> ModelTerms:
        p = self.p
        A_p, A_r = p.A_p, p.A_r
        ApVp = A_p / (p.V_p0 + A_p * x)
        ArVr = A_r / (p.V_r0 - A_r * x)
        cl = self._cl0 * (ApVp + ArVr)
        bm = self._bm
        alpha = -bm * (A_p * ApVp + A_r * ArVr) - cl * p.B / p.m_L
        beta = self._beta0 - cl
        gq = self._gq
        # Psi_1, Psi_2 of eq. 4 for u >= 0 and for u < 0, guarded at zero pressure drop
        # (max(d, 0.0) written out)
        sq = math.sqrt
        P_s, P_0 = p.P_s, p.P_0
        d1p, d2p, d1n, d2n = P_s - P_p, P_r - P_0, P_p - P_0, P_s - P_r
        s1p, s2p = sq(0.0 if d1p < 0.0 else d1p), sq(0.0 if d2p < 0.0 else d2p)
        s1n, s2n = sq(0.0 if d1n < 0.0 else d1n), sq(0.0 if d2n < 0.0 else d2n)
        gpos = gq * (ApVp * s1p + ArVr * s2p)
        gneg = gq * (ApVp * s1n + ArVr * s2n)
        dphy = -cl * p.g + bm * ArVr * p.c_ep * P_r
        return ModelTerms(alpha, beta, gpos, gneg, dphy)
