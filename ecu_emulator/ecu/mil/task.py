"""``MilEcu``: the float64 reference of the ECU task behind ``EcuAlgorithm``.

One release of the task (``task(TaskInput)``), in this order, the firmware's ``ecu_step`` doing
the same in fixed point (docs/delay-compensation.md):

1. the sample's echo measures the actuation delay of the command it names; the commands not yet
   applied are re-predicted (``timing.CommandHistory``);
2. the ESO and the delay compensator's estimator advance from the previous slot to this one with
   the input actually applied in between (time-weighted over the commands that took effect);
3. the measurement of this slot (or none: the slot is bridged) gives the ESO's innovation,
   bandwidth and model terms, and the estimator's innovation;
4. the horizon H = predicted delay of the command computed now; for H > 0 the estimator's state
   is predicted across it with the commands already sent, and the controller acts at s_k + H on
   that prediction (the reference extrapolated to it); for H = 0 (ideal sampling) the controller
   acts on the ESO's estimate at s_k, as in the paper;
5. the mode machine: RUN, DEGRADED while slots are bridged (no sample, or one outside the
   accepted ranges), FAULT (the safe command) after N
   missed slots, back to RUN after M consecutive samples with the controller restarted and the
   barrier restarted around the current error.
"""

from __future__ import annotations

import math

from ecu_emulator.config import ParamSet
from ecu_emulator.ecu.interface import EcuMode, EcuOutput, Reference, TaskInput
from ecu_emulator.ecu.mil import fast_estimator as fe
from ecu_emulator.ecu.mil.controllers import make_controller
from ecu_emulator.ecu.mil.observers import gains, make_observer
from ecu_emulator.ecu.mil.timing import CommandHistory
from plant_sim.params import PlantParams
from plant_sim.sensors import Measurement
from plant_sim.third_order import ModelTerms, ThirdOrderModel

Z = tuple[float, float, float, float]

# A sample outside these ranges is not used: the slot is bridged (the firmware's x_max_nm, p_max_pa).
X_MAX_M = 0.1  # m, accepted |x_L|
P_MAX_PA = 25e6  # Pa, accepted pressures [0, P_MAX_PA]

_RUN, _DEGRADED, _FAULT = EcuMode.RUN, EcuMode.DEGRADED, EcuMode.FAULT  # looked up once


def usable(m: Measurement) -> bool:
    """The sample lies within the accepted ranges (a NaN does not)."""
    return abs(m.x_L) <= X_MAX_M and 0.0 <= m.P_p <= P_MAX_PA and 0.0 <= m.P_r <= P_MAX_PA


def extrapolate(r: Reference, h: float) -> Reference:
    """The reference h seconds after the sample (third-order Taylor from x_d ... j_d)."""
    return Reference(
        r.x + h * (r.v + h * (r.a / 2.0 + h * r.j / 6.0)),
        r.v + h * (r.a + h * r.j / 2.0),
        r.a + h * r.j,
        r.j,
    )


class MilEcu:
    """The float64 reference of the ECU task."""

    def __init__(self, ps: ParamSet, observer: str, controller: str, nominal: PlantParams | None = None) -> None:
        self.ps = ps
        self.model = ThirdOrderModel((nominal or PlantParams()).with_(leakage="remark2"))
        self.obs = make_observer(observer, ps.observer, self.model.p, ps.ecu.T)
        self.ctl = make_controller(controller, ps.controller, ps.ecu.T)
        self.observer = self.obs.name
        self.controller = self.ctl.name
        e = ps.ecu
        self.T = e.T  # s
        self.T_us = round(e.T * 1e6)
        self.hist = CommandHistory(self.T_us, e.d0_us, e.delay_comp)
        self.reset((0.0, 0.0, 0.0, 0.0))

    def reset(self, z0: Z) -> None:
        self.obs.reset(z0)
        self.ctl.reset()
        self.hist.clear()
        self.xf: fe.Vec3 = (z0[0], z0[1], z0[2])
        self.eps = 0.0
        self.k_last: int | None = None
        self.terms: ModelTerms | None = None
        self.mode = EcuMode.INIT
        self.misses = 0
        self.good = 0
        self.restart = False

    # -- pieces ----------------------------------------------------------------------------------
    def _b(self, k: int, t0: int, t1: int, terms: ModelTerms) -> float:
        """gamma_u u + d_phy averaged over [t0, t1] (us from s_k) of the applied command."""
        segs = self.hist.segments(k, t0, t1)
        if len(segs) == 1:
            u = segs[0][1]
            return (terms.gamma_pos if u >= 0.0 else terms.gamma_neg) * u + terms.d_phy  # terms.gamma(u)
        return sum(n * terms.gamma(u) * u for n, u in segs) / (t1 - t0) + terms.d_phy

    def _time_update(self, k: int, k_last: int, terms: ModelTerms) -> None:
        """ESO and estimator from the last slot k_last (its terms) to slot k, one period at a time."""
        T = self.T_us
        obs = self.obs
        al, be = terms.alpha_h, terms.beta_h
        g = fe.gains(al, be, self.ps.ecu.fast_pole)
        h = self.T
        for j in range(k_last, k):
            t0 = (j - k) * T
            b = self._b(k, t0, t0 + T, terms)
            z4 = obs.z[3]
            held = j == k_last
            obs.advance(b, held)
            self.xf = fe.rk4_step(self.xf, self.eps if held else 0.0, b + z4, al, be, g, h)

    def _predict(self, k: int, H: int, terms: ModelTerms) -> fe.Vec3:
        """The estimator's state at s_k + H: ceil(H / T) RK4 sub-steps, the innovation held on the
        sub-steps that start within the first period, the commands already sent as input."""
        T = self.T_us
        n = -(-H // T)
        al, be = terms.alpha_h, terms.beta_h
        g = fe.gains(al, be, self.ps.ecu.fast_pole)
        z4 = self.obs.z[3]
        x = self.xf
        for i in range(n):
            t0, t1 = (i * H) // n, ((i + 1) * H) // n
            eps = self.eps if t0 < T else 0.0
            b = self._b(k, t0, t1, terms)
            x = fe.rk4_step(x, eps, b + z4, al, be, g, (t1 - t0) * 1e-6)
        return x

    def _modes(self, good: bool) -> None:
        e = self.ps.ecu
        if good:
            self.misses = 0
            self.good += 1
            if self.mode != _FAULT:
                self.mode = _RUN
            elif self.good >= e.m_recover:
                self.mode = _RUN
                self.restart = True
        else:
            self.good = 0
            self.misses += 1
            if self.mode != _FAULT:
                self.mode = _FAULT if self.misses >= e.n_fault else _DEGRADED

    # -- the task --------------------------------------------------------------------------------
    def task(self, inp: TaskInput) -> EcuOutput:
        meas = inp.meas
        m = meas if meas is not None and usable(meas) else None
        obs = self.obs
        if m is None and self.terms is None:
            # no sample yet: nothing to estimate from; the safe command, mode INIT
            return EcuOutput(self.ps.ecu.u_safe, math.nan, 0.0, False, False, obs.z, 0.0, 0.0, 0.0, int(self.mode), 0)
        k = inp.k
        hist = self.hist
        echo = inp.echo
        if echo is not None:
            hist.note_echo(k, echo.src, echo.age_us)
        if self.k_last is not None:
            assert self.terms is not None
            self._time_update(k, self.k_last, self.terms)
        self.k_last = k
        if m is not None:
            x_L = m.x_L
            terms = self.model.terms(x_L, m.P_p, m.P_r)
            obs.update(x_L, m.P_p, m.P_r, terms)
            self.eps = x_L - self.xf[0]
            self.terms = terms
        else:
            assert self.terms is not None
            terms = self.terms
            obs.hold()
            self.eps = 0.0
        self._modes(m is not None)
        z_est = obs.z  # the ESO's estimate at s_k
        H = hist.dhat(k, inp.r_us)
        h = H * 1e-6
        ref = extrapolate(inp.ref, h) if H > 0 else inp.ref
        if H > 0:
            xp = self._predict(k, H, terms)
            z: Z = (xp[0], xp[1], xp[2], z_est[3])
            y = xp[0]
        else:
            z = z_est
            y = m.x_L if m is not None else z_est[0]
        if self.mode == _FAULT:
            u, u_k, clamped, sat = self.ps.ecu.u_safe, math.nan, False, False
        else:
            ctl = self.ctl
            if self.restart:
                ctl.reset()
                ctl.restart_barrier(k * self.T, abs(y - ref.x))
                self.restart = False
            # the controller on the estimate with z at the prediction instant (step(ControlInput), unpacked)
            u, _u_raw, _xi1, u_k, clamped, sat = ctl.control(k * self.T, ref, y, terms, z, obs.e1, obs.gains, h)
        hist.add(k, u, inp.r_us, H)
        return EcuOutput(u, u_k, y - ref.x, clamped, sat, z_est, obs.w, obs.w_d, obs.P_L, int(self.mode), H)


__all__ = ["MilEcu", "gains"]
