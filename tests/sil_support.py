"""Shared by the SIL tests: tool policy, recorded MIL runs, and MIL/SIL pairs fed identical inputs.

"Identical quantized inputs": the firmware's inputs are integers (x_L in nm, pressures in Pa, u in nA)
and Q-format words (the reference, and for the controller alone the observer estimate); the MIL gets
exactly the values those words represent. x_L is compared in the firmware's internal Q31 value
(``x_nm_to_q31`` below reproduces ecu.c's conversion bit for bit), so the conversion nm -> Q31 is part
of the input quantization, not of the error under test.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache
from typing import Any

import numpy as np
from conftest import in_ci as in_ci
from conftest import missing as missing
from conftest import require_tool as require_tool

from ecu_emulator.bench.common import reference
from ecu_emulator.bench.no_bus import run_closed_loop
from ecu_emulator.config import DEFAULT, ParamSet
from ecu_emulator.ecu.interface import Reference
from ecu_emulator.ecu.mil.controllers import ControlInput, make_controller
from ecu_emulator.ecu.mil.observers import Estimate, gains, make_observer
from ecu_emulator.ecu.sil.build import MissingToolError, find_c_compiler, find_make
from ecu_emulator.ecu.sil.fw_config import build_config
from ecu_emulator.scenario import BUILTIN
from plant_sim.params import PlantParams
from plant_sim.sensors import Measurement
from plant_sim.third_order import ThirdOrderModel

Q_Z = (31, 29, 22, 20)
NM_TO_Q31_Q29 = 1152921505  # round(2^31 / 1e9 * 2^29), as in ecu.c


# ---------------------------------------------------------------------------------------------
# tool policy (conftest.py): skip on a developer machine, fail under CI=true
# ---------------------------------------------------------------------------------------------
def require_c_toolchain() -> None:
    try:
        find_make()
        find_c_compiler()
    except MissingToolError as exc:
        missing(str(exc))


@cache
def firmware() -> Any:
    require_c_toolchain()
    from ecu_emulator.ecu.sil.ffi import load_firmware

    return load_firmware()


# ---------------------------------------------------------------------------------------------
# quantization helpers (bit-exact with the firmware's rounding: round half up / away from zero)
# ---------------------------------------------------------------------------------------------
def q(value: float, frac: int) -> int:
    from ecu_emulator.ecu.sil.task import q as sil_q

    return sil_q(value, frac)


def x_nm_to_q31(x_nm: int) -> int:
    """ecu.c's ecu_x_nm_to_q31: floor((nm * c + 2^28) / 2^29), saturated."""
    return max(-(2**31), min(2**31 - 1, (x_nm * NM_TO_Q31_Q29 + (1 << 28)) >> 29))


# ---------------------------------------------------------------------------------------------
# recordings of MIL closed-loop runs (default set)
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Recording:
    """Per-tick inputs of the ECU task (integers / Q-format words) from a MIL closed-loop run."""

    scenario: str
    T: float
    x_nm: np.ndarray
    p_p: np.ndarray
    p_r: np.ndarray
    x_d: np.ndarray  # Q31
    v_d: np.ndarray  # Q29
    a_d: np.ndarray  # Q22
    j_d: np.ndarray  # Q20
    z: np.ndarray  # (n, 4) in Q31/Q29/Q22/Q20: the MIL estimate used at each tick
    w: np.ndarray  # Q23
    u_nA: np.ndarray  # applied command, nA
    z0: tuple[float, float, float, float]  # the reset of the run

    @property
    def n(self) -> int:
        return len(self.x_nm)

    def x_q31(self, k: int) -> int:
        return x_nm_to_q31(int(self.x_nm[k]))

    def x_q31_all(self) -> np.ndarray:
        """x_L at every tick, m (the firmware's Q31 values)."""
        return np.array([self.x_q31(k) for k in range(self.n)]) / 2.0**31


@cache
def record(scenario: str, duration: float = 3.0, ps: ParamSet = DEFAULT) -> Recording:
    sc = dataclasses.replace(BUILTIN[scenario], duration=duration)
    r = run_closed_loop(sc, ps, backend="mil")
    tr = r.trace
    assert r.diverged is None
    refs = [reference(sc, float(t)) for t in tr.t]
    z = np.array(
        [[q(float(v), Q_Z[i]) for i, v in enumerate(row)] for row in zip(tr.z1, tr.z2, tr.z3, tr.z4, strict=True)]
    )
    r0 = refs[0]
    return Recording(
        scenario=scenario,
        T=ps.ecu.T,
        x_nm=np.array([round(v * 1e9) for v in tr.x], dtype=np.int64),
        p_p=np.array([round(v) for v in tr.Pp], dtype=np.int64),
        p_r=np.array([round(v) for v in tr.Pr], dtype=np.int64),
        x_d=np.array([q(rf.x, 31) for rf in refs], dtype=np.int64),
        v_d=np.array([q(rf.v, 29) for rf in refs], dtype=np.int64),
        a_d=np.array([q(rf.a, 22) for rf in refs], dtype=np.int64),
        j_d=np.array([q(rf.j, 20) for rf in refs], dtype=np.int64),
        z=z.astype(np.int64),
        w=np.array([q(float(v), 23) for v in tr.w], dtype=np.int64),
        u_nA=np.array([round(v * 1e9) for v in tr.u], dtype=np.int64),
        z0=(float(tr.z1[0]), r0.v, r0.a, 0.0),
    )


def _meas(rec: Recording, k: int) -> tuple[int, Measurement]:
    x31 = rec.x_q31(k)
    return x31, Measurement(x31 / 2.0**31, float(rec.p_p[k]), float(rec.p_r[k]))


def nominal_model() -> ThirdOrderModel:
    return ThirdOrderModel(PlantParams().with_(leakage="remark2"))


# ---------------------------------------------------------------------------------------------
# observer alone: the same measurements and the same applied u (nA) for both
# ---------------------------------------------------------------------------------------------
def observer_pair(rec: Recording, law: str = "PABESO", ps: ParamSet = DEFAULT) -> dict[str, np.ndarray]:
    """Per-tick (MIL, SIL) of z1..z4, e1, w, w_d and the model terms; arrays of shape (n, 2)."""
    fw = firmware()
    ffi, lib = fw.ffi, fw.lib
    from ecu_emulator.ecu.sil.task import new_config

    cfg = new_config(fw, build_config(ps, law, "DBLF-CFBC"))
    model = ffi.new("aseha_model_t *")
    lib.aseha_model_init(model, ffi.addressof(cfg.model))
    obs = ffi.new("pabeso_t *")
    lib.pabeso_init(obs, ffi.addressof(cfg.obs))
    terms = ffi.new("aseha_terms_t *")
    est = ffi.new("pabeso_est_t *")
    mm = nominal_model()
    mo = make_observer(law, ps.observer, mm.p, rec.T)
    zq = [q(rec.z0[i], Q_Z[i]) for i in range(4)]
    lib.pabeso_reset(obs, zq)
    mo.reset(tuple(zq[i] / 2.0 ** Q_Z[i] for i in range(4)))  # type: ignore[arg-type]
    names = ("z1", "z2", "z3", "z4", "e1", "w", "w_d", "alpha_h", "beta_h", "d_phy", "gamma_pos", "gamma_neg")
    out = {k: np.zeros((rec.n, 2)) for k in names}
    for k in range(rec.n):
        x31, m = _meas(rec, k)
        pp, pr, u = int(rec.p_p[k]), int(rec.p_r[k]), int(rec.u_nA[k])
        lib.aseha_model_step(model, x31, pp, pr, terms)
        lib.pabeso_estimate(obs, x31, pp, pr, est)
        t = mm.terms(m.x_L, m.P_p, m.P_r)
        e = mo.estimate(m, t)
        lib.pabeso_propagate(obs, terms, terms.gamma_pos if u >= 0 else terms.gamma_neg, u)
        mo.propagate(u * 1e-9)
        row = (
            (e.z[0], est.z[0] / 2.0**31),
            (e.z[1], est.z[1] / 2.0**29),
            (e.z[2], est.z[2] / 2.0**22),
            (e.z[3], est.z[3] / 2.0**20),
            (e.e1, est.e1 / 2.0**31),
            (e.w, est.w / 2.0**23),
            (e.w_d, est.w_d / 2.0**23),
            (t.alpha_h, terms.alpha_h / 2.0**15),
            (t.beta_h, terms.beta_h / 2.0**25),
            (t.d_phy, terms.d_phy / 2.0**20),
            (t.gamma_pos * 1e-9, terms.gamma_pos / 2.0**38),
            (t.gamma_neg * 1e-9, terms.gamma_neg / 2.0**38),
        )
        for name, (a, b) in zip(names, row, strict=True):
            out[name][k] = (a, b)
    return out


# ---------------------------------------------------------------------------------------------
# controller alone: the same measurement, reference and observer estimate for both
# ---------------------------------------------------------------------------------------------
def _capture_filters(ctl: Any, cap: dict[str, tuple[float, ...]]) -> None:
    def wrap_filter(f: Any, name: str) -> None:
        orig: Callable[[float], None] = f.update

        def upd(a: float) -> None:
            cap[name] = (a, f.x1, f.x2)
            orig(a)

        f.update = upd

    def wrap_comp(c: Any, name: str) -> None:
        orig: Callable[[float], None] = c.update

        def upd(a: float) -> None:
            cap[name] = (a, c.v)
            orig(a)

        c.update = upd

    wrap_filter(ctl.f1, "f1")
    wrap_filter(ctl.f2, "f2")
    wrap_comp(ctl.c1, "c1")
    wrap_comp(ctl.c2, "c2")


CTL_SIGNALS = ("u", "k", "xi1", "alpha1", "alpha1f", "alpha1fd", "v1", "alpha2", "alpha2f", "alpha2fd", "v2")


def controller_pair(rec: Recording, controller: str = "DBLF-CFBC", ps: ParamSet = DEFAULT) -> dict[str, np.ndarray]:
    """Per-tick (MIL, SIL) of u [A], k, xi1 and the internal signals (SI); arrays of shape (n, 2)."""
    fw = firmware()
    ffi, lib = fw.ffi, fw.lib
    from ecu_emulator.ecu.sil.task import new_config

    cfg = new_config(fw, build_config(ps, "PABESO", controller))
    model = ffi.new("aseha_model_t *")
    lib.aseha_model_init(model, ffi.addressof(cfg.model))
    ctl = ffi.new("dblf_cfbc_t *")
    lib.dblf_cfbc_init(ctl, ffi.addressof(cfg.ctl))
    terms = ffi.new("aseha_terms_t *")
    est = ffi.new("pabeso_est_t *")
    cin = ffi.new("dblf_in_t *")
    cout = ffi.new("dblf_out_t *")
    mm = nominal_model()
    mc = make_controller(controller, ps.controller, rec.T)
    cap: dict[str, tuple[float, ...]] = {}
    _capture_filters(mc, cap)
    out = {k: np.zeros((rec.n, 2)) for k in CTL_SIGNALS}
    for k in range(rec.n):
        x31, m = _meas(rec, k)
        pp, pr = int(rec.p_p[k]), int(rec.p_r[k])
        zq = [int(v) for v in rec.z[k]]
        e1q = max(-(2**31), min(2**31 - 1, x31 - zq[0]))
        wq = int(rec.w[k])
        lib.aseha_model_base(model, x31, pp, pr, terms)
        for i in range(4):
            est.z[i] = zq[i]
        est.e1, est.w = e1q, wq
        est.flags = 0
        lib.pabeso_gain_products(ffi.addressof(cfg.obs), wq, e1q, est)
        cin.tick, cin.x, cin.x_d, cin.v_d = k, x31, int(rec.x_d[k]), int(rec.v_d[k])
        lib.dblf_cfbc_step(ctl, cin, est, model, terms, cout)
        w, e1 = wq / 2.0**23, e1q / 2.0**31
        ref = Reference(int(rec.x_d[k]) / 2.0**31, int(rec.v_d[k]) / 2.0**29, 0.0, 0.0)
        e = Estimate(tuple(zq[i] / 2.0 ** Q_Z[i] for i in range(4)), e1, w, w, gains(ps.observer.l, w), 0.0)  # type: ignore[arg-type]
        o = mc.step(ControlInput(k * rec.T, ref, m, mm.terms(m.x_L, m.P_p, m.P_r), e))
        row = (
            (o.u, cout.u_nA * 1e-9),
            (o.k, cout.k / 2.0**31),
            (o.xi1, cout.xi1 / 2.0**31),
            (cap["f1"][0], cout.alpha1 / 2.0**29),
            (cap["f1"][1], cout.alpha1f / 2.0**29),
            (cap["f1"][2], cout.alpha1fd / 2.0**22),
            (cap["c1"][1], cout.v1 / 2.0**29),
            (cap["f2"][0], cout.alpha2 / 2.0**22),
            (cap["f2"][1], cout.alpha2f / 2.0**22),
            (cap["f2"][2], cout.alpha2fd / 2.0**16),
            (cap["c2"][1], cout.v2 / 2.0**22),
        )
        for name, (a, b) in zip(CTL_SIGNALS, row, strict=True):
            out[name][k] = (a, b)
    return out


def max_err(pair: np.ndarray) -> float:
    return float(np.max(np.abs(pair[:, 1] - pair[:, 0])))


def lsb(qf: int) -> float:
    return 2.0**-qf


def finite(x: float) -> bool:
    return math.isfinite(x)
