"""Extended state observers SESO, VBESO and PABESO (paper eqs. 7-10), discrete-time float reference.

All three share the observer of eq. 10 on the third-order model (eq. 6),

    z1' = z2 + l1 w e
    z2' = z3 + l2 w^2 e
    z3' = alpha_h z2 + beta_h z3 + z4 + gamma_u u + d_phy + l3 w^3 e
    z4' = l4 w^4 e,            e = y - z1,

and differ only in how the bandwidth w is scheduled (section 5.1). Discretization: the innovation
e_k = y_k - z1_k is formed at the sample and held, with u_k, the model terms and w_k, over the
period; z then advances by one classical RK4 step. (Holding y instead of e biases the estimate by
about g * v * T / 2 while the piston moves: 1e-4 m/s of velocity error per period at 0.16 m/s.)
The error then obeys e_{k+1} = M e_k with M = R(TA) - T S(TA) K C (``sampled_error_transition``);
forward Euler in the same place is unstable (spectral radius 1.0023 at w = 15; docs/reconstruction.md, section 2).
``tests/test_observer_discretization.py`` proves rho(M) < 1 over x_L in +-0.05 m and w in
[w_min, w_max] for both parameter sets.

Step order at tick k (what the firmware does): ``estimate(meas, terms)`` returns z_k, e1_k and
the bandwidth w_k used by the controller; ``propagate(u_k)`` then advances z to k+1 with the
command actually applied over [kT, (k+1)T].
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np

from ecu_emulator.config import ObserverParams
from plant_sim.params import PlantParams
from plant_sim.sensors import Measurement
from plant_sim.third_order import ModelTerms
from plant_sim.value_type import value_type


@value_type
class Estimate:
    z: tuple[float, float, float, float]  # x_L (m), v (m/s), a (m/s^2), d_ext (m/s^3)
    e1: float  # y - z1, m
    w: float  # bandwidth used this period, rad/s
    w_d: float  # desired (unsmoothed) bandwidth, rad/s
    gains: tuple[float, float, float, float]  # l_i w^i
    P_L: float  # load pressure P_p - P_r A_r/A_p, Pa


class Observer(Protocol):
    name: str

    def reset(self, z0: tuple[float, float, float, float]) -> None: ...

    def estimate(self, meas: Measurement, terms: ModelTerms) -> Estimate: ...

    def propagate(self, u: float) -> None: ...


def gains(l: tuple[float, float, float, float], w: float) -> tuple[float, float, float, float]:
    """Bandwidth parameterization of eq. 9: K(w) = [l1 w, l2 w^2, l3 w^3, l4 w^4]."""
    w2 = w * w
    return l[0] * w, l[1] * w2, l[2] * w2 * w, l[3] * w2 * w2


def error_matrix(alpha: float, beta: float, g: tuple[float, float, float, float]) -> np.ndarray:
    """A_e = A_h - K C of eq. 28 (frozen coefficients): e' = A_e e + B_e d_ext'."""
    return np.array(
        [
            [-g[0], 1.0, 0.0, 0.0],
            [-g[1], 0.0, 1.0, 0.0],
            [-g[2], alpha, beta, 1.0],
            [-g[3], 0.0, 0.0, 0.0],
        ]
    )


def rk4_transition(A: np.ndarray, T: float) -> np.ndarray:
    """Transition matrix of one RK4 step of x' = A x: I + TA + (TA)^2/2 + (TA)^3/6 + (TA)^4/24."""
    M = T * A
    eye = np.eye(A.shape[0])
    return np.asarray(eye + M @ (eye + M @ (eye + M @ (eye + M / 4.0) / 3.0) / 2.0))


def sampled_error_transition(alpha: float, beta: float, g: tuple[float, float, float, float], T: float) -> np.ndarray:
    """Error transition e_{k+1} = M e_k of the discrete observer (innovation held over a period).

    The RK4 step of z' = A z + c with c constant is z+ = R(TA) z + T S(TA) c, with R the degree-4
    and S = I + TA/2 + (TA)^2/6 + (TA)^3/24 the degree-3 Taylor polynomials of exp and
    (exp(M) - I)/M. The plant follows the same model exactly, so e+ = (R - T S G C) e.
    """
    A = error_matrix(alpha, beta, (0.0, 0.0, 0.0, 0.0))
    M = T * A
    eye = np.eye(4)
    R = rk4_transition(A, T)
    S = eye + M @ (eye + M @ (eye + M / 4.0) / 3.0) / 2.0
    G = np.array(g).reshape(4, 1)
    C = np.array([[1.0, 0.0, 0.0, 0.0]])
    return np.asarray(R - T * (S @ G @ C))


class _ESO:
    """Eq. 10 with an RK4 step; subclasses supply the bandwidth law."""

    name = "ESO"

    def __init__(self, op: ObserverParams, plant: PlantParams, T: float) -> None:
        self.op = op
        self.T = T
        self.A_ratio = plant.A_r / plant.A_p
        self.z = (0.0, 0.0, 0.0, 0.0)
        # the last estimate (``Estimate``'s fields but z) and the terms of its sample; None: no
        # sample since the reset
        self.terms: ModelTerms | None = None
        self.e1 = 0.0
        self.w = 0.0
        self.w_d = 0.0
        self.gains = (0.0, 0.0, 0.0, 0.0)
        self.P_L = 0.0

    def reset(self, z0: tuple[float, float, float, float]) -> None:
        self.z = z0
        self.terms = None
        self._reset_law()

    def _reset_law(self) -> None:
        pass

    def _bandwidth(self, e1: float, P_L: float) -> tuple[float, float]:
        raise NotImplementedError

    def estimate(self, meas: Measurement, terms: ModelTerms) -> Estimate:
        self.update(meas.x_L, meas.P_p, meas.P_r, terms)
        return self.current()

    def update(self, x_L: float, P_p: float, P_r: float, terms: ModelTerms) -> None:
        """``estimate`` without the record: the innovation e1 = y - z1, the load pressure, the
        bandwidth law and the gains K(w) of this sample, kept in the attributes."""
        e1 = x_L - self.z[0]
        P_L = P_p - P_r * self.A_ratio
        w, w_d = self._bandwidth(e1, P_L)
        self.e1, self.w, self.w_d, self.gains, self.P_L = e1, w, w_d, gains(self.op.l, w), P_L
        self.terms = terms

    def current(self) -> Estimate:
        """The last estimate (at the last sample or bridged slot) with the current z."""
        return Estimate(self.z, self.e1, self.w, self.w_d, self.gains, self.P_L)

    def propagate(self, u: float) -> None:
        """One period with u held (ideal sampling: the command acts from the sample on)."""
        t = self.terms
        if t is None:
            raise RuntimeError("propagate() before estimate()")
        self.advance(t.gamma(u) * u + t.d_phy)

    def bridge(self) -> Estimate:
        """No sample for this slot: the last terms and bandwidth are kept, the innovation is 0."""
        self.hold()
        return self.current()

    def hold(self) -> None:
        """``bridge`` without the record."""
        if self.terms is None:
            raise RuntimeError("bridge() before estimate()")
        self.e1 = 0.0

    def advance(self, b: float, held: bool = True) -> None:
        """One period of eq. 10 with the effective input b = gamma_u u + d_phy (the applied command,
        averaged over the period), the terms and gains of the last estimate, and its innovation
        (``held``) or none (a period after a missing sample)."""
        t = self.terms
        if t is None:
            raise RuntimeError("advance() before estimate()")
        al, be, g, h, e = t.alpha_h, t.beta_h, self.gains, self.T, (self.e1 if held else 0.0)
        z1, z2, z3, z4 = self.z
        # RK4 on the right-hand side of eq. 10, written out per stage: (z2 + l1 w e, z3 + l2 w^2 e,
        # alpha_h z2 + beta_h z3 + z4 + b + l3 w^3 e, l4 w^4 e); the innovation terms are the same
        # in all four stages
        g1e, g2e, g3e, g4e = g[0] * e, g[1] * e, g[2] * e, g[3] * e
        k11, k12, k13 = z2 + g1e, z3 + g2e, al * z2 + be * z3 + z4 + b + g3e
        h2 = 0.5 * h
        y2, y3, y4 = z2 + h2 * k12, z3 + h2 * k13, z4 + h2 * g4e
        k21, k22, k23 = y2 + g1e, y3 + g2e, al * y2 + be * y3 + y4 + b + g3e
        y2, y3, y4 = z2 + h2 * k22, z3 + h2 * k23, z4 + h2 * g4e
        k31, k32, k33 = y2 + g1e, y3 + g2e, al * y2 + be * y3 + y4 + b + g3e
        y2, y3, y4 = z2 + h * k32, z3 + h * k33, z4 + h * g4e
        k41, k42, k43 = y2 + g1e, y3 + g2e, al * y2 + be * y3 + y4 + b + g3e
        h6 = h / 6.0
        self.z = (
            z1 + h6 * (k11 + 2.0 * (k21 + k31) + k41),
            z2 + h6 * (k12 + 2.0 * (k22 + k32) + k42),
            z3 + h6 * (k13 + 2.0 * (k23 + k33) + k43),
            z4 + h6 * (g4e + 2.0 * (g4e + g4e) + g4e),
        )


class SESO(_ESO):
    """Switching ESO (ref. 36): w = h w_min while |e1| > eps, else w_min (a square wave)."""

    name = "SESO"

    def _bandwidth(self, e1: float, P_L: float) -> tuple[float, float]:
        op = self.op
        w = min(op.seso_h * op.w_min, op.w_max) if abs(e1) > op.seso_eps else op.w_min
        return w, w


class VBESO(_ESO):
    """Variable-bandwidth ESO (ref. 31): w = w_min + (w_max - w_min)(2/pi) atan(k(|e1| - delta)).

    The printed law lost its 2/pi; without it w would exceed w_max, contradicting "approaching the
    maximum".
    """

    name = "VBESO"

    def _bandwidth(self, e1: float, P_L: float) -> tuple[float, float]:
        op = self.op
        a = abs(e1)
        if a <= op.vbeso_delta:
            return op.w_min, op.w_min
        w = op.w_min + (op.w_max - op.w_min) * (2.0 / math.pi) * math.atan(op.vbeso_k * (a - op.vbeso_delta))
        return w, w


def pabeso_bandwidth(op: ObserverParams, P_L: float) -> float:
    """Eq. 7: w_min inside the deadzone |P_L - P_nom| < delta_P, else
    w_min + (w_max - w_min) tanh(eta (|P_L - P_nom| - delta_P) / P_max)."""
    dev = abs(P_L - op.P_nom)
    if dev < op.delta_P:
        return op.w_min
    return op.w_min + (op.w_max - op.w_min) * math.tanh(op.eta * (dev - op.delta_P) / op.P_max)


class PABESO(_ESO):
    """Pressure-adaptive-bandwidth ESO: eq. 7 scheduled by P_L, smoothed by eq. 8.

    Eq. 8, w_opt' = (w_d - w_opt)/tau + K_f w_d', is discretized exactly: with the state
    s = w_opt - K_f w_d it reads s' = -s/tau + (1 - K_f) w_d/tau, so for w_d held over a period
    s+ = a s + (1 - a)(1 - K_f) w_d with a = exp(-T/tau), and w_opt = s + K_f w_d. No derivative of
    the noisy w_d is formed; w_d's jumps pass through with weight K_f, as eq. 8 prescribes. The result
    is clipped to [w_min, w_max] (section 4.1 assumes it stays there).
    """

    name = "PABESO"

    def __init__(self, op: ObserverParams, plant: PlantParams, T: float) -> None:
        super().__init__(op, plant, T)
        self._a = math.exp(-T / op.tau)
        self._s: float | None = None

    def _reset_law(self) -> None:
        self._s = None

    def _bandwidth(self, e1: float, P_L: float) -> tuple[float, float]:
        op = self.op
        w_d = pabeso_bandwidth(op, P_L)
        if self._s is None:  # start settled: w_opt(0) = w_d(0)
            self._s = (1.0 - op.K_f) * w_d
        w = min(max(self._s + op.K_f * w_d, op.w_min), op.w_max)
        self._s = self._a * self._s + (1.0 - self._a) * (1.0 - op.K_f) * w_d
        return w, w_d


OBSERVERS: dict[str, type[_ESO]] = {"SESO": SESO, "VBESO": VBESO, "PABESO": PABESO}


def make_observer(name: str, op: ObserverParams, plant: PlantParams, T: float) -> _ESO:
    try:
        cls = OBSERVERS[name.upper()]
    except KeyError:
        raise ValueError(f"unknown observer {name!r} (one of {', '.join(OBSERVERS)})") from None
    return cls(op, plant, T)
