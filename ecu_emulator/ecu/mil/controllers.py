"""Controllers: DBLF-CFBC (eqs. 11-27), FBLF, ABLF and CNISMC, discrete-time float reference.

All controllers take the same inputs at tick k (``ControlInput``): the reference and its
derivatives, the measurement, the eq. 6 model terms and the observer estimate; they return the
valve command u_k and the signals the ECU reports.
"""

from __future__ import annotations

import math
from typing import Protocol

from ecu_emulator.config import ControllerParams
from ecu_emulator.ecu.filters import CommandFilter, Compensator
from ecu_emulator.ecu.interface import Reference
from ecu_emulator.ecu.mil.observers import Estimate
from plant_sim.sensors import Measurement
from plant_sim.third_order import ModelTerms
from plant_sim.value_type import value_type

HALF_PI = 0.5 * math.pi


@value_type
class ControlInput:
    t: float  # s, the sampling instant s_k of the slot
    ref: Reference  # at t + h
    meas: Measurement  # x_L measured at t, or predicted at t + h
    terms: ModelTerms
    est: Estimate
    h: float = 0.0  # s, prediction horizon: the command takes effect at t + h


@value_type
class ControlOutput:
    u: float  # A, after saturation
    u_raw: float  # A, before saturation
    xi1: float  # m, y - x_d
    k: float  # m, barrier boundary (inf for controllers without one)
    barrier_clamped: bool  # theta hit theta_max (|xi1| too close to k)
    saturated: bool


Z = tuple[float, float, float, float]
# ControlOutput's fields as a tuple: (u, u_raw, xi1, k, barrier_clamped, saturated)
Control = tuple[float, float, float, float, bool, bool]


class Controller(Protocol):
    name: str

    def reset(self) -> None: ...

    def restart_barrier(self, t: float, xi1_abs: float) -> None: ...

    def step(self, ci: ControlInput) -> ControlOutput: ...

    def control(
        self, t: float, ref: Reference, y: float, terms: ModelTerms, z: Z, e1: float, gains: Z, h: float
    ) -> Control: ...


def _divide_by_gamma(num: float, terms: ModelTerms) -> float:
    """u = num / gamma_u(sign u): gamma_u > 0 for both directions, so sign(u) = sign(num)."""
    g = terms.gamma_pos if num >= 0.0 else terms.gamma_neg
    return num / g if g > 0.0 else 0.0


class DBLFCFBC:
    """Disturbance-adaptive barrier-Lyapunov command-filtered backstepping (eqs. 11-27).

    Per tick, in this order (every symbol as in the paper):
      k      = k0 exp(-lambda_c t) + mu_c |z4| + k_inf                          (eq. 12)
      k'     = -lambda_c k0 exp(-lambda_c t) + mu_c sign(z4) z4',  z4' = l4 w^4 e1
      theta  = pi xi1^2 / (2 k^2),   Xi = pi / (2 k^2 cos^2 theta)              (eq. 18)
      alpha1 = x_d' - K1 xi1 (2 k^2 / pi) cos^2 theta + xi1 k' / k               (eq. 14)
      xi2    = z2 - alpha1f - v1                                                 (eq. 17)
      alpha2 = alpha1f' - rho1 v1 + (alpha1f - alpha1) - Xi xi1 - l2 w^2 e1 - K2 xi2   (eq. 21)
      xi3    = z3 - alpha2f - v2
      v2'    = -rho2 v2 + (alpha2f - alpha2)                                     (eq. 23)
      u      = (-K3 xi3 - alpha_h z2 - beta_h z3 - d_phy - z4 + alpha2f' + v2' - xi2
                - l3 w^3 e1) / gamma_u                                           (eq. 27)
    then the command filters (eqs. 15, 22) and compensators (eqs. 16, 23) advance one period.
    The absolute value on z4 in eq. 12 is a reconstruction: the boundary must "expand under
    large disturbances" of either sign and stay >= k_inf. theta is clamped at theta_max < pi/2
    (flagged), so Xi stays finite if the barrier is ever reached.

    ``adaptive=False`` gives FBLF (static k = k_fixed); ``use_dphy=False`` gives ABLF.
    """

    name = "DBLF-CFBC"

    def __init__(
        self, cp: ControllerParams, T: float, *, adaptive: bool = True, use_dphy: bool = True, name: str = ""
    ) -> None:
        self.cp = cp
        self.T = T
        self.adaptive = adaptive
        self.use_dphy = use_dphy
        if name:
            self.name = name
        self.reset()

    def reset(self) -> None:
        cp, T = self.cp, self.T
        self.k0, self.t0 = cp.k0, 0.0  # eq. 12's k0 and the start of its decay (restart_barrier)
        self.f1 = CommandFilter(cp.zeta1, cp.wn1, T, cp.filter_disc)
        self.f2 = CommandFilter(cp.zeta2, cp.wn2, T, cp.filter_disc)
        self.c1 = Compensator(cp.rho1, T, cp.filter_disc)
        self.c2 = Compensator(cp.rho2, T, cp.filter_disc)

    def restart_barrier(self, t: float, xi1_abs: float) -> None:
        """Restart eq. 12 at t around the current error (after FAULT: the reference moved on
        while the valve was safe-stated): k0 becomes max(k0, 2 |xi1|), its decay starts at t, so
        that theta = pi xi1^2 / (2 k^2) <= pi/8 at the restart and the constraint holds from then on."""
        self.k0 = max(self.cp.k0, 2.0 * xi1_abs)
        self.t0 = t

    def boundary(self, t: float, z4: float, z4_rate: float, h: float = 0.0) -> tuple[float, float]:
        """k and k' of eq. 12 at t + h; exp(-lambda_c (t + h)) is taken as exp(-lambda_c t)
        (1 - lambda_c h), as the firmware computes it."""
        cp = self.cp
        if not self.adaptive:
            return cp.k_fixed, 0.0
        decay = self.k0 * math.exp(-cp.lambda_c * (t - self.t0))
        if h != 0.0:
            decay *= 1.0 - cp.lambda_c * h
        sgn = 1.0 if z4 > 0.0 else (-1.0 if z4 < 0.0 else 0.0)
        return decay + cp.mu_c * abs(z4) + cp.k_inf, -cp.lambda_c * decay + cp.mu_c * sgn * z4_rate

    def step(self, ci: ControlInput) -> ControlOutput:
        est = ci.est
        return ControlOutput(*self.control(ci.t, ci.ref, ci.meas.x_L, ci.terms, est.z, est.e1, est.gains, ci.h))

    def control(
        self, t: float, ref: Reference, y: float, terms: ModelTerms, z: Z, e1: float, gains: Z, h: float
    ) -> Control:
        """``step`` on its inputs taken apart (the ECU task's call, no records built): t, the
        reference, y (``meas.x_L``), the terms, the estimate's z, e1 and gains, h; returns
        ControlOutput's fields."""
        cp = self.cp
        _z1, z2, z3, z4 = z
        _g1, g2, g3, g4 = gains
        xi1 = y - ref.x
        k, k_rate = self.boundary(t, z4, g4 * e1, h)
        kk = k * k
        theta = HALF_PI * xi1 * xi1 / kk
        clamped = theta > cp.theta_max
        if clamped:
            theta = cp.theta_max
        c2 = math.cos(theta) ** 2
        xi_gain = HALF_PI / (kk * c2)  # Xi
        alpha1 = ref.v - cp.K1 * xi1 / xi_gain + xi1 * k_rate / k
        f1, f2, comp1, comp2 = self.f1, self.f2, self.c1, self.c2
        if not f1.started:
            f1.start(alpha1)
        a1f, a1f_d = f1.x1, f1.x2
        v1 = comp1.v
        xi2 = z2 - a1f - v1
        alpha2 = a1f_d - cp.rho1 * v1 + (a1f - alpha1) - xi_gain * xi1 - g2 * e1 - cp.K2 * xi2
        if not f2.started:
            f2.start(alpha2)
        a2f, a2f_d = f2.x1, f2.x2
        v2 = comp2.v
        xi3 = z3 - a2f - v2
        v2_rate = comp2.rate(a2f - alpha2)
        d_phy = terms.d_phy if self.use_dphy else 0.0
        num = -cp.K3 * xi3 - terms.alpha_h * z2 - terms.beta_h * z3 - d_phy - z4 + a2f_d + v2_rate - xi2 - g3 * e1
        u_raw = _divide_by_gamma(num, terms)
        u = min(max(u_raw, -cp.u_max), cp.u_max)
        # advance the filters and compensators to the next tick
        comp1.update(a1f - alpha1)
        comp2.update(a2f - alpha2)
        f1.update(alpha1)
        f2.update(alpha2)
        return u, u_raw, xi1, k, clamped, u != u_raw


def _fal(x: float, a: float, d: float) -> float:
    """Han's fal(): |x|^a sign(x) outside |x| <= d, linear x / d^(1-a) inside (continuous)."""
    if abs(x) <= d:
        return x / math.pow(d, 1.0 - a)
    return math.copysign(abs(x) ** a, x)


class CNISMC:
    """Cascaded nonlinear integral sliding mode control (ref. 37 is only named by the paper).

    Our reconstruction, with the printed c1 = 300, c2 = 160, k1 = k2 = 1e4, alpha = 0.5,
    beta = 0.05, on the observer's states (xi1 = y - x_d, xi2 = z2 - x_d', xi3 = z3 - x_d''):

      s1 = xi2 + c1 xi1                         (first surface)
      S  = s1' + c2 s1 + k2 zeta                 (cascaded surface with nonlinear integral)
         = xi3 + (c1 + c2) xi2 + c1 c2 xi1 + k2 zeta,   zeta' = fal(xi1, alpha, beta)
      s  = S / (c1 c2)                           (the same surface in metres)
      s' = -k1 |s|^alpha sat(s / beta)           (variable-speed power reaching law, m/s)

    Solving s' with eq. 6 for u gives the control below. On s = 0 the error obeys
    xi1''' + 460 xi1'' + 48000 xi1' + k2 beta^(alpha-1) xi1 = 0 (Hurwitz: 460 * 48000 >
    1e4 * 4.47), poles near -300, -160 and -0.93 s^-1 (the integral). sat(.) replaces sign(.) in a
    boundary layer beta so that the discrete loop does not chatter without bound.
    """

    name = "CNISMC"

    def __init__(self, cp: ControllerParams, T: float) -> None:
        self.cp = cp
        self.T = T
        self.reset()

    def reset(self) -> None:
        self.zeta = 0.0

    def restart_barrier(self, t: float, xi1_abs: float) -> None:
        """CNISMC has no barrier."""

    def step(self, ci: ControlInput) -> ControlOutput:
        est = ci.est
        return ControlOutput(*self.control(ci.t, ci.ref, ci.meas.x_L, ci.terms, est.z, est.e1, est.gains, ci.h))

    def control(
        self, t: float, ref: Reference, y: float, terms: ModelTerms, z: Z, e1: float, gains: Z, h: float
    ) -> Control:
        """``step`` on its inputs taken apart (as ``DBLFCFBC.control``; t and h are not used)."""
        cp = self.cp
        _, z2, z3, z4 = z
        _, g2, g3, _ = gains
        xi1 = y - ref.x
        xi2 = z2 - ref.v
        xi3 = z3 - ref.a
        c1, c2 = cp.c1, cp.c2
        cc = c1 * c2
        fal = _fal(xi1, cp.smc_alpha, cp.smc_beta)
        # surface scaled to metres: s = xi1 + (c1+c2)/(c1 c2) xi2 + xi3/(c1 c2) + (k2/(c1 c2)) zeta
        s = xi1 + ((c1 + c2) * xi2 + xi3 + cp.smc_k2 * self.zeta) / cc
        sat = max(-1.0, min(1.0, s / cp.smc_beta))
        reach = -cp.smc_k1 * abs(s) ** cp.smc_alpha * sat  # m/s
        xi2_rate = z3 + g2 * e1 - ref.a
        xi1_rate = z2 - ref.v
        num = (
            cc * reach
            - terms.alpha_h * z2
            - terms.beta_h * z3
            - terms.d_phy
            - z4
            - g3 * e1
            + ref.j
            - (c1 + c2) * xi2_rate
            - cc * xi1_rate
            - cp.smc_k2 * fal
        )
        u_raw = _divide_by_gamma(num, terms)
        u = min(max(u_raw, -cp.u_max), cp.u_max)
        self.zeta += self.T * fal
        return u, u_raw, xi1, math.inf, False, u != u_raw


CONTROLLERS = ("DBLF-CFBC", "FBLF", "ABLF", "CNISMC")


def make_controller(name: str, cp: ControllerParams, T: float) -> DBLFCFBC | CNISMC:
    key = name.upper()
    if key in ("DBLF-CFBC", "DBLF", "PROPOSED"):
        return DBLFCFBC(cp, T)
    if key == "FBLF":
        return DBLFCFBC(cp, T, adaptive=False, name="FBLF")
    if key == "ABLF":
        return DBLFCFBC(cp, T, use_dphy=False, name="ABLF")
    if key == "CNISMC":
        return CNISMC(cp, T)
    raise ValueError(f"unknown controller {name!r} (one of {', '.join(CONTROLLERS)})")
