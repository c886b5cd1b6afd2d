"""Recorded releases of the delay-aware ECU task, and the MIL and SIL tasks fed the same ones.

``record_delayed`` runs the MIL task (``MilEcu``) in closed loop with the plant and ideal sensors,
with a synthetic actuation path: the command computed for slot k is released at
r_k = k T + a_k (a_k, the sampling-to-release latency, varies pseudo-randomly in [100, 400] us)
and takes effect L us after its release, so its delay from s_k is d_k = a_k + L; the plant sees
the commands in that order, piecewise constant within each period. Each sample carries the echo
the plant would send (the command in effect at s_k and how long it has been). Chosen slots have
no sample (bridged): a few single ones and one burst longer than n_fault, so the run goes
DEGRADED -> FAULT and, after m_recover samples, back to RUN with the barrier restarted.

``run_both`` then feeds the recorded releases, quantized as the firmware sees them (x_L in nm,
pressures in Pa, the reference in its Q formats; the MIL gets exactly the values those words
represent), to a fresh MIL and a fresh SIL task. The MIL's command history is given the SIL's
command (integer nA) after every release, so both observers integrate the same applied input:
the differences are the firmware's arithmetic only (the quantization of the command is an input,
as in the observer-alone test of test_sil_open_loop.py).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from functools import cache

import numpy as np
from sil_support import Q_Z, firmware, q, x_nm_to_q31

from ecu_emulator.bench.common import initial_state, reference
from ecu_emulator.config import DEFAULT, ParamSet
from ecu_emulator.ecu.interface import Echo, Reference, TaskInput
from ecu_emulator.ecu.mil.task import MilEcu
from ecu_emulator.scenario import BUILTIN
from plant_sim.plant import Plant
from plant_sim.sensors import Measurement, Sensors
from plant_sim.third_order import ModelTerms

T_US = 1000


def bridged_slots(n: int, n_fault: int) -> set[int]:
    """Single missing samples and one burst of n_fault + 5 (-> FAULT, then recovery)."""
    out = {150, 151, 420, 700, 701, 702}
    b0 = n // 2
    out.update(range(b0, b0 + n_fault + 5))
    out.add(b0 + n_fault + 5 + 40)  # a bridged slot after the recovery
    return {s for s in out if 0 < s < n}


@dataclass(frozen=True)
class DelayedRun:
    name: str
    L_us: int  # release-to-actuation delay
    inputs: list[TaskInput]  # quantized as the firmware sees them
    z0: tuple[float, float, float, float]
    T: float


def _latency(k: int) -> int:
    return 100 + (k * 7919) % 301  # deterministic, 100..400 us


@cache
def record_delayed(L_us: int, duration: float = 2.0, scenario: str = "step", ps: ParamSet = DEFAULT) -> DelayedRun:
    sc = dataclasses.replace(BUILTIN[scenario], duration=duration)
    T = ps.ecu.T
    n = round(duration / T)
    plant = Plant(sc.plant, sc.build_disturbances())
    s0 = initial_state(sc)
    plant.set_state(s0)
    sensors = Sensors(sc.sensors, seed=sc.seed)
    m0 = sensors.sample(s0[0], s0[2], s0[3])
    r0 = reference(sc, 0.0)
    z0 = (m0.x_L, r0.v, r0.a, 0.0)
    ecu = MilEcu(ps, "PABESO", "DBLF-CFBC")
    ecu.reset(z0)
    sensors = Sensors(sc.sensors, seed=sc.seed)
    gaps = bridged_slots(n, ps.ecu.n_fault)
    applied: list[tuple[int, int, float]] = []  # (apply time us, slot, u), in sending order
    u_now, src_now, t_now = 0.0, -1, 0  # the command in effect, its slot, since when (us)
    inputs: list[TaskInput] = []
    for k in range(n):
        s = plant.s
        meas = sensors.sample(s[0], s[2], s[3])
        ref = reference(sc, k * T)
        rq = Reference(q(ref.x, 31) / 2.0**31, q(ref.v, 29) / 2.0**29, q(ref.a, 22) / 2.0**22, q(ref.j, 20) / 2.0**20)
        r_us = k * T_US + _latency(k)
        if k in gaps:
            inp = TaskInput(k, rq, r_us, None, None)
        else:
            x_nm = round(meas.x_L * 1e9)
            mq = Measurement(x_nm_to_q31(x_nm) / 2.0**31, float(round(meas.P_p)), float(round(meas.P_r)))
            echo = Echo(src_now, k * T_US - t_now) if src_now >= 0 else None
            inp = TaskInput(k, rq, r_us, mq, echo)
        inputs.append(inp)
        out = ecu.task(inp)
        u_nA = round(out.u * 1e9)
        applied.append((r_us + L_us, k, u_nA * 1e-9))
        # advance the plant over [s_k, s_k+1] with the commands that take effect in it (FIFO)
        t0, t1 = k * T_US, (k + 1) * T_US
        ta = t0
        pending = sorted((a for a in applied if t0 <= a[0] < t1), key=lambda a: a[1])
        for t_app, src, u in pending:
            t_app = max(t_app, ta)
            if t_app > ta:
                plant.advance(u_now, (t_app - ta) * 1e-6, 1)
            u_now, src_now, t_now, ta = u, src, t_app, t_app
        plant.advance(u_now, (t1 - ta) * 1e-6, max(1, round(sc.plant_substeps * (t1 - ta) / T_US)))
        applied = [a for a in applied if a[0] >= t1]
    return DelayedRun(f"{scenario} L={L_us}us", L_us, inputs, z0, T)


@dataclass
class BothRun:
    """Per release (MIL, SIL) of the outputs and of the controller's inputs."""

    mode: np.ndarray  # (n, 2)
    horizon: np.ndarray  # (n, 2) us
    u: np.ndarray  # (n, 2) A
    z: np.ndarray  # (n, 4, 2) PABESO's z at s_k
    xi1: np.ndarray  # (n, 2)
    xf: np.ndarray  # (n, 3, 2) the fast estimator's state after the release's time update
    w: np.ndarray  # (n,) MIL
    alpha_h: np.ndarray  # (n,) MIL terms used at the release
    beta_h: np.ndarray
    bridged: np.ndarray  # (n,) bool
    u_nA: np.ndarray  # (n,) the SIL's command
    run: DelayedRun
    ctl: dict[str, np.ndarray]  # the MIL controller's inputs and internal signals (NaN: not run)


CTL_INPUTS = ("y", "x_d", "v_d", "z2", "z3", "z4", "e1", "w", "h", "k0")


def run_both(dr: DelayedRun, ps: ParamSet = DEFAULT) -> BothRun:
    from sil_support import CTL_SIGNALS, _capture_filters

    from ecu_emulator.ecu.mil.controllers import Control, ControlInput, ControlOutput, Z
    from ecu_emulator.ecu.mil.observers import Estimate
    from ecu_emulator.ecu.sil.task import SilEcu

    firmware()
    mil = MilEcu(ps, "PABESO", "DBLF-CFBC")
    cap: dict[str, tuple[float, ...]] = {}
    reset = mil.ctl.reset

    def reset_and_capture() -> None:  # new filters at every (re)start: capture those
        reset()
        _capture_filters(mil.ctl, cap)

    mil.ctl.reset = reset_and_capture  # type: ignore[method-assign]
    seen: list[tuple[ControlInput, ControlOutput]] = []
    control = mil.ctl.control

    def spy(t: float, ref: Reference, y: float, terms: ModelTerms, z: Z, e1: float, gains: Z, h: float) -> Control:
        """The task's controller call, recorded as the ``step`` it stands for."""
        out = control(t, ref, y, terms, z, e1, gains, h)
        est = Estimate(z, e1, mil.obs.w, mil.obs.w_d, gains, mil.obs.P_L)
        seen.append((ControlInput(t, ref, Measurement(y, 0.0, 0.0), terms, est, h), ControlOutput(*out)))
        return out

    mil.ctl.control = spy  # type: ignore[method-assign]
    sil = SilEcu(ps, "PABESO", "DBLF-CFBC")
    zq = tuple(q(dr.z0[i], Q_Z[i]) / 2.0 ** Q_Z[i] for i in range(4))
    mil.ctl.reset()
    mil.reset(zq)  # type: ignore[arg-type]
    sil.reset(zq)  # type: ignore[arg-type]
    n = len(dr.inputs)
    b = BothRun(
        mode=np.zeros((n, 2), dtype=int),
        horizon=np.zeros((n, 2), dtype=int),
        u=np.zeros((n, 2)),
        z=np.zeros((n, 4, 2)),
        xi1=np.zeros((n, 2)),
        xf=np.zeros((n, 3, 2)),
        w=np.zeros(n),
        alpha_h=np.zeros(n),
        beta_h=np.zeros(n),
        bridged=np.zeros(n, dtype=bool),
        u_nA=np.zeros(n, dtype=np.int64),
        run=dr,
        ctl={k: np.full(n, np.nan) for k in (*CTL_INPUTS, *CTL_SIGNALS)},
    )
    qf = (31, 29, 22)
    for k, inp in enumerate(dr.inputs):
        seen.clear()
        om = mil.task(inp)
        os_ = sil.task(inp)
        if seen:
            ci, co = seen[0]
            c = b.ctl
            vals = (ci.meas.x_L, ci.ref.x, ci.ref.v, *ci.est.z[1:], ci.est.e1, ci.est.w, ci.h, mil.ctl.k0)
            for name, v in zip(CTL_INPUTS, vals, strict=True):
                c[name][k] = v
            c["u"][k], c["k"][k], c["xi1"][k] = co.u, co.k, co.xi1
            c["alpha1"][k], c["alpha1f"][k], c["alpha1fd"][k] = cap["f1"]
            c["v1"][k] = cap["c1"][1]
            c["alpha2"][k], c["alpha2f"][k], c["alpha2fd"][k] = cap["f2"]
            c["v2"][k] = cap["c2"][1]
        b.mode[k] = (om.mode, os_.mode)
        b.horizon[k] = (om.horizon_us, os_.horizon_us)
        b.u[k] = (om.u, os_.u)
        b.xi1[k] = (om.xi1, os_.xi1)
        for i in range(4):
            b.z[k, i] = (om.z[i], os_.z[i])
        for i in range(3):
            b.xf[k, i] = (mil.xf[i], sil.ecu.fe.x[i] / 2.0 ** qf[i])
        assert mil.terms is not None
        b.w[k], b.alpha_h[k], b.beta_h[k] = om.w, mil.terms.alpha_h, mil.terms.beta_h
        b.bridged[k] = inp.meas is None
        u_nA = int(sil.out.u_nA)
        b.u_nA[k] = u_nA
        if mil.hist.cmds and mil.hist.cmds[-1].src == inp.k:
            mil.hist.cmds[-1].u = u_nA * 1e-9  # the same applied input for both observers
    return b
