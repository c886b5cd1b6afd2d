"""Error budgets of the SIL (firmware) against the MIL (float reference), derived from the Q formats.

Both are fed identical inputs (sil_support.py), so every difference is the firmware's arithmetic:
(a) the rounding of each operation to its Q format (<= 0.5 LSB, or the stated bound of an
approximated function), (b) the quantization of each configuration constant (the exact error
|raw 2^-q - value| is known: ``build_config(..., ideal=...)``), (c) the propagation of (a) and (b)
through the algorithm's recursions. The budget of a signal is the sum of named contributions;
firmware/README.md ("SIL-vs-MIL error budget") explains each one. No factor is fitted to data: the
only data used are the ranges of the signals along the recording (max |z2|, max |u|, ...), the
coefficients of the linear recursions and the finite horizon N of the recording.

Propagation. A recursion e_{k+1} = A e_k + d_k with |d_k| <= d (componentwise) gives
|e_n| <= sum_{j<N} |A^j| d (the l1 norm of the impulse response over the horizon). The command
filters and compensators are LTI: exact. The observer's error transition M (the reference's
``sampled_error_transition``) varies slowly with alpha_h, beta_h and w: it is frozen at the corners
of their recorded ranges and the componentwise maximum of the l1 matrices is used (frozen-coefficient
bound of a slowly varying system, stated as such). Error feedback (the firmware carries every
rounding remainder into the next update) turns a state rounding into d_k = r_{k-1} - r_k, whose
l1 effect is sum |A^j (I - A)| r, not sum |A^j| r.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np
from sil_support import Recording, firmware

from ecu_emulator.config import DEFAULT, ParamSet
from ecu_emulator.ecu.filters import CommandFilter, Compensator
from ecu_emulator.ecu.mil.observers import error_matrix, gains, sampled_error_transition
from ecu_emulator.ecu.sil.fw_config import FIELDS, build_config, flatten


def L(qf: int) -> float:
    """One LSB of Q(qf)."""
    return 2.0**-qf


@dataclass
class Budget:
    """A bound as a sum of named contributions (SI units of the signal)."""

    parts: dict[str, float] = field(default_factory=dict)

    def add(self, name: str, value: float) -> Budget:
        assert value >= 0.0 and math.isfinite(value), (name, value)
        self.parts[name] = self.parts.get(name, 0.0) + value
        return self

    @property
    def total(self) -> float:
        return sum(self.parts.values())

    def describe(self) -> str:
        top = sorted(self.parts.items(), key=lambda kv: -kv[1])[:3]
        return ", ".join(f"{k} {v:.2g}" for k, v in top)


class ConfigQuant:
    """Exact value and quantization error of every fixed-point configuration constant."""

    def __init__(self, ps: ParamSet, observer: str, controller: str) -> None:
        self.ideal: dict[str, float] = {}
        self.raw = flatten(build_config(ps, observer, controller, ideal=self.ideal))

    def val(self, path: str) -> float:
        return self.ideal[path]

    def err(self, path: str) -> float:
        base = path.split("[")[0]
        q = FIELDS[base][0]
        assert q is not None
        raw = self.raw[base]
        if "[" in path:
            raw = raw[int(path.split("[")[1].rstrip("]"))]
        return abs(raw * 2.0**-q - self.ideal[path])


def l1_matrix(A: np.ndarray, n: int, post: np.ndarray | None = None) -> np.ndarray:
    """sum_{j<n} |A^j post| (componentwise), post = I by default."""
    P = np.eye(A.shape[0]) if post is None else post.copy()
    acc = np.zeros_like(P)
    for _ in range(n):
        acc += np.abs(P)
        P = A @ P
        if np.abs(P).max() < 1e-18:
            break
    return acc


# ---------------------------------------------------------------------------------------------
# eq. 6 model terms (pointwise)
# ---------------------------------------------------------------------------------------------
@dataclass
class ModelBudget:
    alpha_h: Budget
    beta_h: Budget
    d_phy: Budget
    gamma: Budget  # per nA


def model_budget(rec: Recording, cq: ConfigQuant) -> ModelBudget:
    x = np.array([rec.x_q31(k) for k in range(rec.n)]) / 2.0**31
    AV = float(np.max(1.0 / (cq.val("model.L_p") + x)))
    RV = float(np.max(1.0 / (cq.val("model.L_r") - x)))
    S = float(np.max(1.0 / (cq.val("model.L_p") + x) + 1.0 / (cq.val("model.L_r") - x)))
    d_av = 0.5 * L(26) + AV**2 * cq.err("model.L_p")
    d_rv = 0.5 * L(26) + RV**2 * cq.err("model.L_r")
    a = Budget()
    a.add("A/V rounding and L_p, L_r quantization", cq.val("model.c_ap") * d_av + cq.val("model.c_ar") * d_rv)
    a.add("c_ap, c_ar quantization", AV * cq.err("model.c_ap") + RV * cq.err("model.c_ar"))
    a.add("two products rounded to Q15", 2 * 0.5 * L(15))
    b = Budget()
    b.add("A/V", cq.val("model.cl0") * (d_av + d_rv))
    b.add("B/m, cl0 quantization", cq.err("model.b_m") + S * cq.err("model.cl0"))
    b.add("rounding to Q25", 0.5 * L(25))
    p_r_max = float(np.max(rec.p_r))
    bp = cq.val("model.bmcep") * p_r_max
    d_bp = p_r_max * cq.err("model.bmcep") + 0.5 * L(26)
    d = Budget()
    d.add("A/V", cq.val("model.clg") * (d_av + d_rv) + bp * d_rv)
    d.add("cl0 g, beta_e c_ep/m quantization", S * cq.err("model.clg") + RV * d_bp)
    d.add("two products rounded to Q20", 2 * 0.5 * L(20))
    Ps, P0 = cq.val("model.P_s"), cq.val("model.P_0")
    s1 = math.sqrt(max(Ps - float(np.min(rec.p_p)), float(np.max(rec.p_p)) - P0, 0.0))
    s2 = math.sqrt(max(p_r_max - P0, Ps - float(np.min(rec.p_r)), 0.0))
    acc = AV * s1 + RV * s2
    d_acc = (AV + RV) * 0.5 * L(18) + s1 * d_av + s2 * d_rv + 0.5 * L(14)
    g = Budget()
    g.add("sqrt (exact rounding, Q18), A/V", cq.val("model.gq") * d_acc)
    g.add("gq quantization", acc * cq.err("model.gq"))
    g.add("rounding to Q38", 0.5 * L(38))
    return ModelBudget(a, b, d, g)


# ---------------------------------------------------------------------------------------------
# gains of eq. 9: the firmware's T l_i w^i (and l_i w^i) against the exact values
# ---------------------------------------------------------------------------------------------
def gain_errors(ps: ParamSet, law: str, cq: ConfigQuant, w_values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """max over the bandwidths (Q23 words) of |G_i - l_i w^i| and |HG_i / T - l_i w^i| (1/s^i),
    with the firmware's own pabeso_gains()."""
    fw = firmware()
    ffi, lib = fw.ffi, fw.lib
    from ecu_emulator.ecu.sil.task import new_config

    l, T = ps.observer.l, ps.ecu.T
    cfg = new_config(fw, build_config(ps, law, "DBLF-CFBC"))
    G = ffi.new("int32_t[4]")
    HG = ffi.new("int32_t[4]")
    dG = np.zeros(4)
    dHG = np.zeros(4)
    q_g, q_hg = cq.raw["obs.q_g"], cq.raw["obs.q_hg"]
    for wr in np.unique(w_values):
        lib.pabeso_gains(ffi.addressof(cfg.obs), int(wr), G, HG)
        w = float(wr) / 2.0**23
        for i in range(4):
            exact = l[i] * w ** (i + 1)
            dG[i] = max(dG[i], abs(G[i] * 2.0 ** -q_g[i] - exact))
            dHG[i] = max(dHG[i], abs(HG[i] * 2.0 ** -q_hg[i] / T - exact))
    return dG, dHG


# ---------------------------------------------------------------------------------------------
# observer (eq. 10, RK4 step), open loop with identical measurements and applied u
# ---------------------------------------------------------------------------------------------
@dataclass
class ObserverBudget:
    z: list[Budget]
    e1: Budget
    w: Budget


def _l1_corners(pair: dict[str, np.ndarray], ps: ParamSet, T: float, n: int, minus_identity: bool) -> np.ndarray:
    """Componentwise max over the corners of the recorded (alpha_h, beta_h, w) of sum_{j<n} |M^j|
    (or of sum |M^j (M - I)|), M the observer's error transition."""
    al = (float(pair["alpha_h"][:, 0].min()), float(pair["alpha_h"][:, 0].max()))
    be = (float(pair["beta_h"][:, 0].min()), float(pair["beta_h"][:, 0].max()))
    ws = (float(pair["w"][:, 0].min()), float(pair["w"][:, 0].max()))
    out = np.zeros((4, 4))
    for a, b, w in itertools.product(al, be, ws):
        M = sampled_error_transition(a, b, gains(ps.observer.l, w), T)
        out = np.maximum(out, l1_matrix(M, n, M - np.eye(4) if minus_identity else None))
    return out


def _jerk_injection(alpha: float, beta: float, T: float) -> np.ndarray:
    """One RK4 step of a constant jerk-channel input b adds T S(TA) e3 b to z."""
    A = error_matrix(alpha, beta, (0.0, 0.0, 0.0, 0.0))
    Mt = T * A
    eye = np.eye(4)
    S = eye + Mt @ (eye + Mt @ (eye + Mt / 4.0) / 3.0) / 2.0
    return np.abs(T * S)


def observer_budget(
    rec: Recording, pair: dict[str, np.ndarray], law: str = "PABESO", ps: ParamSet = DEFAULT
) -> ObserverBudget:
    cq = ConfigQuant(ps, law, "DBLF-CFBC")
    mb = model_budget(rec, cq)
    T, n = rec.T, rec.n
    z_max = [float(np.max(np.abs(pair[f"z{i + 1}"][:, 0]))) for i in range(4)]
    dz_max = [float(np.max(np.abs(np.diff(pair[f"z{i + 1}"][:, 0])))) for i in range(4)]
    u_max = float(np.max(np.abs(rec.u_nA)))
    e1_max = float(np.max(np.abs(pair["e1"][:, 0])))
    w_max = float(np.max(pair["w"][:, 0]))
    a_max = float(np.max(np.abs(pair["alpha_h"][:, 0])))
    b_max = float(np.max(np.abs(pair["beta_h"][:, 0])))
    h_rel = cq.err("obs.h") / T
    LSBz = np.array([L(31), L(29), L(22), L(20)])
    LSBd = np.array([L(47), L(45), L(38), L(36)])  # RK4 increment formats

    # --- the bandwidth used (it enters the gains)
    wb = Budget()
    if law == "PABESO":
        # w = clip(s + K_f w_d); s+ = s + (a - 1) s + b w_d with remainders carried (no drift):
        # d_s <= 1/(1 - a) (|d(a-1)| |s| + |db| |w_d| + b d_wd) + 0.5 LSB (start) + 0.5 LSB (residue)
        a_dec = 1.0 + cq.val("obs.s_decay")
        gain_s = 1.0 / (1.0 - a_dec)
        wd_b = Budget()
        if float(np.max(pair["w_d"][:, 0])) > ps.observer.w_min:  # the tanh branch was used
            # arg = (dev - delta_P) eta/P_max (Q27), dev from P_L (Q4, 0.5 LSB + A_r/A_p quantization)
            p_r_max = float(np.max(rec.p_r))
            d_dev = 0.5 * L(4) + p_r_max * cq.err("obs.A_ratio") + cq.err("obs.P_nom") + cq.err("obs.delta_P")
            dev_max = float(np.max(np.abs(rec.p_p - rec.p_r * cq.val("obs.A_ratio") - ps.observer.P_nom)))
            d_arg = cq.val("obs.eta_pmax") * d_dev + dev_max * cq.err("obs.eta_pmax") + 0.5 * L(27)
            wd_b.add(
                "tanh (<= 6 LSB of Q30) and its argument", (ps.observer.w_max - ps.observer.w_min) * (6 * L(30) + d_arg)
            )
            wd_b.add(
                "w_min, w_max - w_min quantization, rounding", cq.err("obs.w_min") + cq.err("obs.w_span") + 0.5 * L(23)
            )
        else:
            wd_b.add("deadzone: w_d = w_min", cq.err("obs.w_min"))
        d_wd = wd_b.total
        s_max = ps.observer.w_max
        d_s = gain_s * (cq.err("obs.s_decay") * s_max + cq.err("obs.s_gain") * s_max + cq.val("obs.s_gain") * d_wd)
        wb.add("filter of eq. 8 (l1 1/(1-a)) on its coefficient and input errors", d_s)
        wb.add("start value and remainder (1 LSB of Q23)", L(23) + ps.observer.w_max * cq.err("obs.K_f1"))
        wb.add("K_f w_d", cq.val("obs.K_f") * d_wd + ps.observer.w_max * cq.err("obs.K_f") + 0.5 * L(23))
    elif law == "VBESO":
        # w = w_min + gain atan(k (|e1| - delta)): atan <= 6 LSB of Q30, its argument's errors
        z1b = L(31)  # |d e1| <= d z1 (bounded below, added after the fixed point of the budget)
        d_t = ps.observer.vbeso_k * (z1b + cq.err("obs.vb_delta")) + e1_max * cq.err("obs.vb_k") + 0.5 * L(40)
        wb.add("atan and its argument", cq.val("obs.vb_gain") * (6 * L(30) + d_t))
        wb.add(
            "w_min, gain quantization, rounding",
            cq.err("obs.w_min") + cq.err("obs.vb_gain") * math.pi / 2 + 0.5 * L(23),
        )
    else:  # SESO: exact where |e1| is not within the z1 error of eps (checked by the test)
        wb.add("w_min, h w_min quantization", cq.err("obs.w_min") + cq.err("obs.seso_w"))
    d_w = wb.total

    # --- per-step injection into z (state units)
    _dG, dHG = gain_errors(ps, law, cq, np.round(pair["w"][:, 1] * 2.0**23))  # at the SIL's own w
    g_der = np.array([(i + 1) * ps.observer.l[i] * w_max**i for i in range(4)])  # d(l_i w^i)/dw
    inj_gain = T * (dHG + g_der * d_w) * e1_max  # innovation terms T g_i e1 (one RK4 step: x S below)
    eps = np.zeros(4)
    eps += (1.0 + h_rel) * np.array(dz_max) * h_rel  # h = T quantized: every increment scaled
    hal_max, hbe_max = T * a_max, T * b_max
    eps += (5.0 / 6.0) * np.array(
        [T * 0.5 * L(29), T * 0.5 * L(22), hal_max * 0.5 * L(29) + hbe_max * 0.5 * L(22) + T * 0.5 * L(20), 0.0]
    )  # stage states rounded to the state formats (weights 2/6 + 2/6 + 1/6)
    eps += np.array([4 * 0.5 + 1.5, 4 * 0.5 + 1.5, 12 * 0.5 + 3.5, 1.5]) * LSBd  # products, C_i, /6
    eps[2] += z_max[1] * 0.5 * L(23) + z_max[2] * 0.5 * L(34)  # h alpha_h, h beta_h rounded
    eps[2] += u_max * 0.5 * L(46) + 0.5 * L(38)  # T gamma rounded (Q46) times u; T d_phy rounded
    jerk = mb.alpha_h.total * z_max[1] + mb.beta_h.total * z_max[2] + mb.gamma.total * u_max + mb.d_phy.total
    al_rng = (float(pair["alpha_h"][:, 0].min()), float(pair["alpha_h"][:, 0].max()))
    be_rng = (float(pair["beta_h"][:, 0].min()), float(pair["beta_h"][:, 0].max()))
    Sabs = np.maximum.reduce([_jerk_injection(a, b, T) for a, b in itertools.product(al_rng, be_rng)]) / T
    v_jerk = Sabs[:, 2] * T * jerk  # model-term errors enter as a jerk-channel input
    v_gain = Sabs @ inj_gain  # S (T dg e1)
    L_M = _l1_corners(pair, ps, T, n, minus_identity=False)
    L_H = _l1_corners(pair, ps, T, n, minus_identity=True)
    parts = {
        "roundings (stages, products, h)": L_M @ eps,
        "model terms as a jerk input": L_M @ v_jerk,
        "gains (T l_i w^i, w)": L_M @ v_gain,
        "state remainders (error feedback)": L_H @ LSBz + LSBz,
    }
    zb = [Budget() for _ in range(4)]
    for name, vec in parts.items():
        for i in range(4):
            zb[i].add(name, float(vec[i]))
    e1 = Budget().add("e1 = x_L - z1 with x_L identical", zb[0].total)
    return ObserverBudget(zb, e1, wb)


# ---------------------------------------------------------------------------------------------
# controller (DBLF-CFBC / FBLF / ABLF), open loop with identical inputs
# ---------------------------------------------------------------------------------------------
def _filter_l1(phi: tuple[float, ...], n: int) -> tuple[np.ndarray, np.ndarray]:
    P = np.array(phi).reshape(2, 2)
    return l1_matrix(P, n), l1_matrix(P, n, np.eye(2) - P)


@dataclass
class ControllerBudget:
    signals: dict[str, Budget]


def controller_budget(
    rec: Recording, pair: dict[str, np.ndarray], controller: str = "DBLF-CFBC", ps: ParamSet = DEFAULT
) -> ControllerBudget:
    cq = ConfigQuant(ps, "PABESO", controller)
    mb = model_budget(rec, cq)
    cp, T, n = ps.controller, rec.T, rec.n
    mx = {k: float(np.max(np.abs(v[:, 0]))) for k, v in pair.items()}
    dmx = {k: float(np.max(np.abs(np.diff(v[:, 0])))) for k, v in pair.items()}
    z = rec.z / np.array([2.0**31, 2.0**29, 2.0**22, 2.0**20])
    z2m, z3m, z4m = (float(np.max(np.abs(z[:, i]))) for i in (1, 2, 3))
    e1m = float(np.max(np.abs(np.array([rec.x_q31(k) for k in range(n)]) / 2.0**31 - z[:, 0])))
    w_m = float(np.max(rec.w)) / 2.0**23
    dG, _ = gain_errors(ps, "PABESO", cq, rec.w)
    adaptive, use_dphy = controller != "FBLF", controller != "ABLF"
    sig: dict[str, Budget] = {}

    # k, k' (eq. 12)
    k = Budget()
    kd = Budget()
    if adaptive:
        rho = 1.0 + cq.val("ctl.k_decay")
        nmax = np.arange(1, n + 1)
        dE = L(30) + cq.err("ctl.k_decay") * float(np.max(nmax * rho ** (nmax - 1)))
        ddec = cp.k0 * dE + cq.err("ctl.k0") + 0.5 * L(31)
        k.add("k0 exp(-lambda_c t): per-tick decay (remainder carried), k0 quantization", ddec)
        k.add("mu_c |z4|, k_inf", z4m * cq.err("ctl.mu_c") + 0.5 * L(31) + cq.err("ctl.k_inf"))
        ge4_max = ps.observer.l[3] * w_m**4 * e1m
        dge4 = e1m * dG[3] + 0.5 * L(16)
        kd.add("lambda_c k0 exp", cp.lambda_c * ddec + cp.k0 * cq.err("ctl.lambda_c") + 0.5 * L(29))
        kd.add("mu_c z4'", cp.mu_c * dge4 + ge4_max * cq.err("ctl.mu_c") + 0.5 * L(29))
    else:
        k.add("k_fixed quantization", cq.err("ctl.k_fixed"))
    sig["k"] = k
    dk, dkd = k.total, kd.total
    k_min = float(np.min(pair["k"][:, 0]))
    xi1m = mx["xi1"]
    ik_max = 1.0 / k_min
    d_ik = ik_max**2 * dk + 0.5 * L(20)
    r_max = xi1m / k_min
    d_r = xi1m * d_ik + 0.5 * L(30)
    th_max = min(math.pi / 2 * r_max**2, cp.theta_max)
    d_th = math.pi * r_max * d_r + 0.5 * L(29) + r_max**2 * 0.5 * L(30)
    d_c2 = 7 * L(30) + abs(math.sin(2 * th_max)) * d_th
    c2_min = math.cos(th_max) ** 2
    d_sec2 = d_c2 / c2_min**2 + 0.5 * L(23)
    xixi1 = math.pi / 2 * xi1m * ik_max**2 / c2_min
    d_xixi1 = xixi1 * (2 * d_ik / (1.0 / float(np.max(pair["k"][:, 0]))) + d_sec2 * c2_min + 2 * L(30)) + 0.5 * L(22)
    K1p = 2 * cp.K1 / math.pi
    kmax = float(np.max(pair["k"][:, 0]))
    d_kk = (
        K1p * (2 * kmax * dk + 0.5 * L(34))
        + kmax**2 * cq.err("ctl.K1p")
        + 0.5 * L(26)
        + K1p * kmax**2 * d_c2
        + 0.5 * L(26)
    )
    a1 = Budget()
    a1.add("K1 xi1 (2/pi) k^2 cos^2", xi1m * d_kk + 0.5 * L(29))
    kdot_max = cp.lambda_c * cp.k0 + cp.mu_c * ps.observer.l[3] * w_m**4 * e1m
    a1.add("xi1 k'/k", r_max * dkd + kdot_max * d_r + 0.5 * L(29))
    sig["alpha1"] = a1
    d_a1 = a1.total

    def filt(name: str, zeta: float, wn: float, a_key: str, d_a: float, q1: int, q2: int) -> tuple[float, float]:
        f = CommandFilter(zeta, wn, T, cp.filter_disc)
        LP, LPI = _filter_l1(f.phi, n)
        G0, G1 = np.abs(np.array(f.g0)), np.abs(np.array(f.g1))
        keys = ("P00", "P01", "P10", "P11")
        dP = np.array([cq.err(f"ctl.{name}.{kk}") for kk in keys]).reshape(2, 2)
        dG0 = np.array([cq.err(f"ctl.{name}.G00"), cq.err(f"ctl.{name}.G01")])
        dG1 = np.array([cq.err(f"ctl.{name}.G10"), cq.err(f"ctl.{name}.G11")])
        xm = np.array([mx[f"{a_key}f"], mx[f"{a_key}fd"]])
        am, dam = mx[a_key], dmx[a_key]
        inj = G0 * d_a + G1 * 2 * d_a + dP @ xm + dG0 * am + dG1 * dam
        inj += np.array([0.5 * L(q1 + 28) * 2, 0.5 * L(q2 + 18) * 2])  # P01 x2, P11 x2 rounded
        r = np.array([0.5 * L(q1), 0.5 * L(q2)])
        e = LP @ inj + LPI @ r + r
        return float(e[0]), float(e[1])

    def comp(name: str, rho: float, d_in: float, in_max: float, din_max: float, v_max: float, qv: int) -> float:
        c = Compensator(rho, T, cp.filter_disc)
        Lc = l1_matrix(np.array([[c.a]]), n)[0, 0]
        Lci = l1_matrix(np.array([[c.a]]), n, np.array([[1.0 - c.a]]))[0, 0]
        inj = c.b0 * d_in + abs(c.b1) * 2 * d_in + cq.err(f"ctl.{name}.am1") * v_max
        inj += cq.err(f"ctl.{name}.b0") * in_max + cq.err(f"ctl.{name}.b1") * din_max + 3 * 0.5 * L(qv + 31)
        return float(Lc * inj + Lci * 0.5 * L(qv) + 0.5 * L(qv))

    ex1, ex2 = filt("f1", cp.zeta1, cp.wn1, "alpha1", d_a1, 29, 22)
    sig["alpha1f"] = Budget().add("filter 1 (l1 of the PFOH recursion)", ex1)
    sig["alpha1fd"] = Budget().add("filter 1", ex2)
    in1 = pair["alpha1f"][:, 0] - pair["alpha1"][:, 0]
    d_v1 = comp(
        "c1", cp.rho1, ex1 + d_a1, float(np.max(np.abs(in1))), float(np.max(np.abs(np.diff(in1)))), mx["v1"], 29
    )
    sig["v1"] = Budget().add("compensator 1 (l1 1/(1-a))", d_v1)
    d_xi2 = ex1 + d_v1
    xi2_max = float(np.max(np.abs(z[:, 1] - pair["alpha1f"][:, 0] - pair["v1"][:, 0])))
    a2 = Budget()
    a2.add("alpha1f'", ex2)
    a2.add("rho1 v1 + (alpha1f - alpha1)", cp.rho1 * d_v1 + mx["v1"] * cq.err("ctl.c1.rho") + ex1 + d_a1)
    a2.add("Xi xi1", d_xixi1)
    a2.add("l2 w^2 e1", e1m * dG[1] + 0.5 * L(22))
    a2.add("K2 xi2", cp.K2 * d_xi2 + xi2_max * cq.err("ctl.K2"))
    a2.add("rounding to Q22", 0.5 * L(22) + 6 * 0.5 * L(49))
    sig["alpha2"] = a2
    d_a2 = a2.total
    fx1, fx2 = filt("f2", cp.zeta2, cp.wn2, "alpha2", d_a2, 22, 16)
    sig["alpha2f"] = Budget().add("filter 2", fx1)
    sig["alpha2fd"] = Budget().add("filter 2", fx2)
    in2 = pair["alpha2f"][:, 0] - pair["alpha2"][:, 0]
    d_v2 = comp(
        "c2", cp.rho2, fx1 + d_a2, float(np.max(np.abs(in2))), float(np.max(np.abs(np.diff(in2)))), mx["v2"], 22
    )
    sig["v2"] = Budget().add("compensator 2", d_v2)
    d_xi3 = fx1 + d_v2
    xi3_max = float(np.max(np.abs(z[:, 2] - pair["alpha2f"][:, 0] - pair["v2"][:, 0])))
    num = Budget()
    num.add("K3 xi3", cp.K3 * d_xi3 + xi3_max * cq.err("ctl.K3"))
    num.add("model terms", mb.alpha_h.total * z2m + mb.beta_h.total * z3m + (mb.d_phy.total if use_dphy else 0.0))
    num.add("alpha2f' + v2'", fx2 + cp.rho2 * d_v2 + mx["v2"] * cq.err("ctl.c2.rho") + fx1 + d_a2)
    num.add("xi2, l3 w^3 e1", d_xi2 + e1m * dG[2] + 0.5 * L(20))
    num.add("roundings to Q36", 10 * 0.5 * L(36))
    d_num = num.total
    g_min = float(np.min(np.minimum(*_gammas(rec, cq)))) * 1e-9  # (m/s^3)/nA
    u_max_nA = mx["u"] * 1e9
    u = Budget()
    u.add("numerator / gamma_u (x2: the sign of num decides gamma)", 2 * d_num / g_min * 1e-9)
    u.add("gamma_u", u_max_nA * mb.gamma.total / g_min * 1e-9)
    u.add("rounding to 1 nA", 0.5e-9)
    sig["u"] = u
    sig["xi1"] = Budget().add("x_L - x_d of identical inputs: exact", 0.0)
    return ControllerBudget(sig)


def _gammas(rec: Recording, cq: ConfigQuant) -> tuple[np.ndarray, np.ndarray]:
    """gamma_pos, gamma_neg ((m/s^3)/A) of the exact model along the recording."""
    from sil_support import nominal_model

    mm = nominal_model()
    gp, gn = np.zeros(rec.n), np.zeros(rec.n)
    for k in range(rec.n):
        t = mm.terms(rec.x_q31(k) / 2.0**31, float(rec.p_p[k]), float(rec.p_r[k]))
        gp[k], gn[k] = t.gamma_pos, t.gamma_neg
    return gp, gn
