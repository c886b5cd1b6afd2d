"""Discretizations of the linear filters inside the controller.

- ``CommandFilter``: the second-order command filter of eqs. 15 and 22,
  chi1' = chi2, chi2' = -2 zeta wn chi2 - wn^2 (chi1 - alpha).
- ``Compensator``: the first-order error compensation of eqs. 16 and 23,
  v' = -rho v + (alpha_f - alpha).

Both are LTI, so they are discretized exactly for an assumed shape of the input between samples:
``zoh`` holds it, ``pfoh`` (predictive first-order hold) extrapolates it linearly from the last two
samples, which removes most of the half-period lag of the hold (docs/reconstruction.md, section 3: with ZOH the
1 ms loop is marginal, with the predictive FOH it stays close to a fast ECU). ``euler`` is forward
Euler, kept for comparison. The coefficients are computed once (the firmware stores them in its
config), with the augmented-matrix exponential of Van Loan, computed in plain Python floats
(``ecu.matexp``: the same coefficients on every machine, where a BLAS-based exponential rounds by
CPU).
"""

from __future__ import annotations

import math

import numpy as np

from ecu_emulator.config import FilterDisc
from ecu_emulator.ecu.matexp import expm


def _discretize(A: np.ndarray, b: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Phi, G0, G1 with x+ = Phi x + G0 u_k + G1 (u_k - u_{k-1}) for a linearly extrapolated input."""
    n = A.shape[0]
    M = np.zeros((n + 2, n + 2))
    M[:n, :n] = A * T
    M[:n, n] = b * T
    M[n, n + 1] = 1.0  # u(t) = u_k + (u_k - u_{k-1}) * s/T, s in [0, T]
    E = np.array(expm(M.tolist()))
    return E[:n, :n], E[:n, n], E[:n, n + 1]


class CommandFilter:
    """Second-order command filter; state (alpha_f, alpha_f')."""

    def __init__(self, zeta: float, wn: float, T: float, disc: FilterDisc) -> None:
        self.disc = disc
        self.T = T
        A = np.array([[0.0, 1.0], [-wn * wn, -2.0 * zeta * wn]])
        b = np.array([0.0, wn * wn])
        if disc == "euler":
            phi = np.eye(2) + T * A
            g0, g1 = T * b, np.zeros(2)
        else:
            phi, g0, g1 = _discretize(A, b, T)
            if disc == "zoh":
                g1 = np.zeros(2)
        self.phi = tuple(float(v) for v in phi.ravel())
        self.g0 = (float(g0[0]), float(g0[1]))
        self.g1 = (float(g1[0]), float(g1[1]))
        self.x1 = 0.0
        self.x2 = 0.0
        self._u_prev: float | None = None
        self.started = False

    def start(self, alpha0: float) -> None:
        """Lemma 1's initial condition: chi1(0) = alpha(0), chi2(0) = 0."""
        self.x1, self.x2 = alpha0, 0.0
        self._u_prev = alpha0
        self.started = True

    def update_prev(self, alpha_prev: float) -> None:
        """Set the sample before the first one (the predictive hold extrapolates from it)."""
        self._u_prev = alpha_prev

    def update(self, alpha: float) -> None:
        """Advance one period with the input sample alpha_k."""
        du = alpha - (self._u_prev if self._u_prev is not None else alpha)
        p, g0, g1 = self.phi, self.g0, self.g1
        x1, x2 = self.x1, self.x2
        self.x1 = p[0] * x1 + p[1] * x2 + g0[0] * alpha + g1[0] * du
        self.x2 = p[2] * x1 + p[3] * x2 + g0[1] * alpha + g1[1] * du
        self._u_prev = alpha


class Compensator:
    """First-order compensation v' = -rho v + input, exact for the chosen input hold."""

    def __init__(self, rho: float, T: float, disc: FilterDisc) -> None:
        self.rho = rho
        if disc == "euler":
            self.a, self.b0, self.b1 = 1.0 - rho * T, T, 0.0
        else:
            a = math.exp(-rho * T)
            b0 = (1.0 - a) / rho
            # integral of exp(-rho (T - s)) * s/T ds over [0, T]
            b1 = (T - b0) / (rho * T) if disc == "pfoh" else 0.0
            self.a, self.b0, self.b1 = a, b0, b1
        self.v = 0.0
        self._in_prev: float | None = None

    def reset(self) -> None:
        self.v = 0.0
        self._in_prev = None

    def update_prev(self, inp_prev: float) -> None:
        """Set the sample before the first one (the predictive hold extrapolates from it)."""
        self._in_prev = inp_prev

    def rate(self, inp: float) -> float:
        """v' at the current sample (the controller uses it in eq. 27)."""
        return -self.rho * self.v + inp

    def update(self, inp: float) -> None:
        d = inp - (self._in_prev if self._in_prev is not None else inp)
        self.v = self.a * self.v + self.b0 * inp + self.b1 * d
        self._in_prev = inp
