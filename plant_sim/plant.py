"""The nonlinear two-chamber ASEHA plant (paper eqs. 1-5) with a fixed-step integrator.

State ``s = [x_L, v, P_p, P_r, i_sv]``: piston position (m), velocity (m/s), cap- and rod-side
pressures (Pa) and the current that positions the spool (A; equals the saturated command when the
spool lag ``tau_sv`` is 0, as in the paper).

    m x''  = P_p A_p - P_r A_r - m g - B x' - F_f                               (eq. 1)
    P_p'   = beta_e / V_p (-A_p x' - q_li + Q_p + w_p)                           (eq. 2)
    P_r'   = beta_e / V_r ( A_r x' + q_li - c_ep P_r - Q_r + w_r)                (eq. 3)
    Q_p    = k_t k_sv u Psi_1,  Q_r = k_t k_sv u Psi_2                           (eqs. 4-5)

``q_li`` is the internal leakage: Remark 2's form ``2 c_ip (P_p A_p - P_r A_r)/(A_p + A_r)``
(default: eq. 6 is then exact) or the physical ``c_ip (P_p - P_r)``. The valve's square root
keeps the sign of the pressure drop (back-flow when a chamber exceeds supply), so it is continuous
and defined at zero drop. The jerk-channel disturbance is realised as the chamber flow
``w_p = d m V_p / (beta_e A_p)``, which adds exactly ``d`` to x_L''' (eq. 6).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

from scipy.optimize import fsolve

from plant_sim.disturbance import Disturbances, Zero
from plant_sim.params import PlantParams

Method = Literal["rk4", "euler"]
State = list[float]


def _ssqrt(v: float) -> float:
    """Signed square root: sqrt(|v|) with the sign of v (0 at 0)."""
    return math.sqrt(v) if v >= 0.0 else -math.sqrt(-v)


@dataclass(frozen=True, slots=True)
class Derivatives:
    """Everything the plant knows at one instant (for tests and the true-disturbance metric)."""

    dx: float
    dv: float
    dPp: float
    dPr: float
    di: float
    Q_p: float
    Q_r: float


class Plant:
    """ASEHA plant integrated with fixed steps under a zero-order-held valve command."""

    def __init__(self, p: PlantParams, dist: Disturbances | None = None, method: Method = "rk4") -> None:
        if method not in ("rk4", "euler"):
            raise ValueError(f"unknown integration method {method!r} (rk4 | euler)")
        self.p = p
        self.dist = dist if dist is not None else Disturbances()
        self.method = method
        self.t = 0.0
        self.s: State = [0.0, 0.0, 0.0, 0.0, 0.0]
        # derivative at the start of the last advance() (its first RK4 stage), reused by the bench
        self.start_rate: tuple[float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0)
        self._remark2 = p.leakage == "remark2"
        if p.leakage not in ("remark2", "physical"):
            raise ValueError(f"unknown leakage form {p.leakage!r} (remark2 | physical)")
        self._c_li = 2.0 * p.c_ip / (p.A_p + p.A_r)
        self._jerk_flow = p.m_L / p.A_p  # beta_e/V_p * w_p for a unit jerk disturbance
        # constants of the hot path, read once; absent disturbances cost nothing
        self._force = None if isinstance(self.dist.force, Zero) else self.dist.force.value
        self._jerk = None if isinstance(self.dist.jerk, Zero) else self.dist.jerk.value
        self._tau, self._umax, self._kq = p.tau_sv, p.u_max, p.k_q
        self._Ps, self._P0, self._Ap, self._Ar = p.P_s, p.P_0, p.A_p, p.A_r
        self._cip, self._cep, self._be, self._B = p.c_ip, p.c_ep, p.beta_e, p.B
        self._mg, self._inv_m, self._Vp0, self._Vr0 = p.m_L * p.g, 1.0 / p.m_L, p.V_p0, p.V_r0

    # -- the right-hand side ------------------------------------------------------------------
    def rhs(self, t: float, s: Sequence[float], u_cmd: float) -> tuple[float, float, float, float, float]:
        """d/dt of the state under command ``u_cmd`` (A) at time ``t`` (eqs. 1-5)."""
        x, v, Pp, Pr, i_sv = s[0], s[1], s[2], s[3], s[4]
        if self._tau > 0.0:
            u = i_sv
            di = (min(max(u_cmd, -self._umax), self._umax) - i_sv) / self._tau
        else:
            u = u_cmd if -self._umax <= u_cmd <= self._umax else math.copysign(self._umax, u_cmd)
            di = 0.0
        kq_u = self._kq * u
        if u >= 0.0:
            d1 = self._Ps - Pp
            d2 = Pr - self._P0
        else:
            d1 = Pp - self._P0
            d2 = self._Ps - Pr
        Qp = kq_u * (math.sqrt(d1) if d1 >= 0.0 else -math.sqrt(-d1))
        Qr = kq_u * (math.sqrt(d2) if d2 >= 0.0 else -math.sqrt(-d2))
        q_li = self._c_li * (Pp * self._Ap - Pr * self._Ar) if self._remark2 else self._cip * (Pp - Pr)
        Ff = self._force(t) if self._force is not None else 0.0
        dv = (Pp * self._Ap - Pr * self._Ar - self._mg - self._B * v - Ff) * self._inv_m
        dPp = self._be / (self._Vp0 + self._Ap * x) * (-self._Ap * v - q_li + Qp)
        if self._jerk is not None:
            dPp += self._jerk_flow * self._jerk(t)
        dPr = self._be / (self._Vr0 - self._Ar * x) * (self._Ar * v + q_li - self._cep * Pr - Qr)
        return v, dv, dPp, dPr, di

    def derivatives(self, t: float, s: Sequence[float], u_cmd: float) -> Derivatives:
        dx, dv, dPp, dPr, di = self.rhs(t, s, u_cmd)
        p = self.p
        u = s[4] if p.tau_sv > 0.0 else min(max(u_cmd, -p.u_max), p.u_max)
        kq_u = p.k_q * u
        Pp, Pr = s[2], s[3]
        if u >= 0.0:
            Qp, Qr = kq_u * _ssqrt(p.P_s - Pp), kq_u * _ssqrt(Pr - p.P_0)
        else:
            Qp, Qr = kq_u * _ssqrt(Pp - p.P_0), kq_u * _ssqrt(p.P_s - Pr)
        return Derivatives(dx, dv, dPp, dPr, di, Qp, Qr)

    def jerk_from_rate(self, t: float, rate: Sequence[float]) -> float:
        """Jerk (m/s^3) from the state derivative rate at time t (differentiating eq. 1)."""
        p = self.p
        return (p.A_p * rate[2] - p.A_r * rate[3] - p.B * rate[1] - self.dist.force.rate(t)) / p.m_L

    def jerk(self, t: float, s: Sequence[float], u_cmd: float) -> tuple[float, float]:
        """(acceleration, jerk) of the plant; the jerk differentiates eq. 1: (A_p dP_p - A_r dP_r - B a - dF_f)/m."""
        p = self.p
        _, dv, dPp, dPr, _ = self.rhs(t, s, u_cmd)
        return dv, (p.A_p * dPp - p.A_r * dPr - p.B * dv - self.dist.force.rate(t)) / p.m_L

    # -- integration --------------------------------------------------------------------------
    def advance(self, u_cmd: float, period: float, substeps: int) -> None:
        """Advance by ``period`` seconds in ``substeps`` fixed steps with u held constant."""
        h = period / substeps
        s = self.s
        t = self.t
        f = self.rhs
        if self.method == "rk4":
            h2 = 0.5 * h
            h6 = h / 6.0
            for j in range(substeps):
                k1 = f(t, s, u_cmd)
                if j == 0:
                    self.start_rate = k1
                a1, b1, c1, d1, e1 = k1
                x0, v0, p0, r0, i0 = s
                a2, b2, c2, d2, e2 = f(
                    t + h2, (x0 + h2 * a1, v0 + h2 * b1, p0 + h2 * c1, r0 + h2 * d1, i0 + h2 * e1), u_cmd
                )
                a3, b3, c3, d3, e3 = f(
                    t + h2, (x0 + h2 * a2, v0 + h2 * b2, p0 + h2 * c2, r0 + h2 * d2, i0 + h2 * e2), u_cmd
                )
                a4, b4, c4, d4, e4 = f(t + h, (x0 + h * a3, v0 + h * b3, p0 + h * c3, r0 + h * d3, i0 + h * e3), u_cmd)
                s = [
                    x0 + h6 * (a1 + 2.0 * (a2 + a3) + a4),
                    v0 + h6 * (b1 + 2.0 * (b2 + b3) + b4),
                    p0 + h6 * (c1 + 2.0 * (c2 + c3) + c4),
                    r0 + h6 * (d1 + 2.0 * (d2 + d3) + d4),
                    i0 + h6 * (e1 + 2.0 * (e2 + e3) + e4),
                ]
                t += h
        else:
            for j in range(substeps):
                k1 = f(t, s, u_cmd)
                if j == 0:
                    self.start_rate = k1
                s = [s[i] + h * k1[i] for i in range(5)]
                t += h
        self.s = s
        self.t = t
        if abs(s[0]) > self.p.x_stroke:
            raise PlantLimitError(f"piston left its stroke: x_L = {s[0]:.4f} m at t = {t:.4f} s")

    def set_state(self, s: Sequence[float], t: float = 0.0) -> None:
        self.s = [float(v) for v in s]
        self.t = t


class PlantLimitError(RuntimeError):
    """The simulated piston hit its end stop (the run diverged)."""


def equilibrium_state(p: PlantParams, x: float, v: float, a: float = 0.0) -> State:
    """Chamber pressures and valve current that hold velocity ``v`` and acceleration ``a`` at ``x``.

    Solves P_p' = P_r' = 0 and the force balance m a = P_p A_p - P_r A_r - m g - B v for
    (P_p, P_r, u), with no disturbance. This is the start "on the trajectory" of docs/reconstruction.md, section 1.
    """
    plant = Plant(p.with_(tau_sv=0.0, u_max=math.inf))
    F = p.m_L * (a + p.g) + p.B * v
    ratio = (p.A_p / p.A_r) ** 2
    Pr0 = (p.P_s * p.A_p - F) / (ratio * p.A_p + p.A_r)
    Pp0 = (F + Pr0 * p.A_r) / p.A_p
    u0 = p.A_p * v / (p.k_q * math.sqrt(max(p.P_s - Pp0, 1.0))) if v != 0.0 else 0.0

    def residual(z: Sequence[float]) -> list[float]:
        Pp, Pr, u = z[0], z[1], z[2] * 1e-3
        _, dv, dPp, dPr, _ = plant.rhs(0.0, [x, v, Pp, Pr, u], u)
        return [dPp / 1e6, dPr / 1e6, dv - a]

    sol, _, ier, msg = fsolve(residual, [Pp0, Pr0, u0 * 1e3], full_output=True, xtol=1e-13)
    if ier != 1:
        raise RuntimeError(f"no equilibrium at x={x}, v={v}: {msg}")
    Pp, Pr, u = float(sol[0]), float(sol[1]), float(sol[2]) * 1e-3
    return [x, v, Pp, Pr, u]
