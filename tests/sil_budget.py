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
from ecu_emulator.ecu.mil.observers import error_matrix, gains, rk4_transition, sampled_error_transition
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


@dataclass
class ObserverInjection:
    """What one RK4 step of the firmware's observer adds to |SIL - MIL| of z (state units), by
    cause; the state remainders (error feedback) separately; the bandwidth's budget; and
    T |S(TA)| (the map of a constant input over one step, for inputs from elsewhere)."""

    parts: dict[str, np.ndarray]
    lsb: np.ndarray
    w: Budget
    TS: np.ndarray


def observer_injection(
    rec: Recording, pair: dict[str, np.ndarray], law: str = "PABESO", ps: ParamSet = DEFAULT
) -> ObserverInjection:
    cq = ConfigQuant(ps, law, "DBLF-CFBC")
    mb = model_budget(rec, cq)
    T = rec.T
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
    inj = {
        "roundings (stages, products, h)": eps,
        "model terms as a jerk input": v_jerk,
        "gains (T l_i w^i, w)": v_gain,
    }
    return ObserverInjection(inj, LSBz, wb, Sabs * T)


def observer_budget(
    rec: Recording, pair: dict[str, np.ndarray], law: str = "PABESO", ps: ParamSet = DEFAULT
) -> ObserverBudget:
    T, n = rec.T, rec.n
    oi = observer_injection(rec, pair, law, ps)
    LSBz, wb = oi.lsb, oi.w
    L_M = _l1_corners(pair, ps, T, n, minus_identity=False)
    L_H = _l1_corners(pair, ps, T, n, minus_identity=True)
    parts = {name: L_M @ vec for name, vec in oi.parts.items()}
    parts["state remainders (error feedback)"] = L_H @ LSBz + LSBz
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


@dataclass
class InputErrors:
    """Bounds of |SIL - MIL| of the controller's inputs when they are not identical (the whole
    task: the prediction, the extrapolated reference, PABESO's z4 and e1), SI units; each one is
    a bound at every release. ``k0_max``: the largest k0 after a barrier restart; ``h_max``: the
    largest horizon (s)."""

    xi1: float = 0.0  # y - x_d at s_k + H
    v_d: float = 0.0  # the extrapolated x_d'
    z2: float = 0.0
    z3: float = 0.0
    z4: float = 0.0
    e1: float = 0.0
    k0_max: float = 0.0
    h_max: float = 0.0


def controller_budget(
    rec: Recording,
    pair: dict[str, np.ndarray],
    controller: str = "DBLF-CFBC",
    ps: ParamSet = DEFAULT,
    inp: InputErrors | None = None,
) -> ControllerBudget:
    ie = inp if inp is not None else InputErrors()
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
        k0m = max(cp.k0, ie.k0_max)
        ddec = k0m * dE + cq.err("ctl.k0") + 0.5 * L(31)
        k.add("k0 exp(-lambda_c t): per-tick decay (remainder carried), k0 quantization", ddec)
        if ie.k0_max > cp.k0:  # restarted k0' = 2 |xi1|: the two xi1 differ by ie.xi1
            k.add("restarted k0' = 2 |xi1|", 2 * ie.xi1 + L(31))
        if ie.h_max > 0.0:  # (1 - lambda_c h): h Q36 and the factor Q30 rounded, then the product
            k.add("decay at t + h", k0m * (cp.lambda_c * 0.5 * L(36) + 0.5 * L(30)) + 0.5 * L(31))
        k.add("mu_c |z4|, k_inf", z4m * cq.err("ctl.mu_c") + 0.5 * L(31) + cq.err("ctl.k_inf"))
        if ie.z4 > 0.0:
            k.add("mu_c |z4| of the inputs", cp.mu_c * ie.z4)
        ge4_max = ps.observer.l[3] * w_m**4 * e1m
        dge4 = e1m * dG[3] + 0.5 * L(16) + ps.observer.l[3] * w_m**4 * ie.e1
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
    d_r = xi1m * d_ik + 0.5 * L(30) + ie.xi1 / k_min
    th_max = min(math.pi / 2 * r_max**2, cp.theta_max)
    d_th = math.pi * r_max * d_r + 0.5 * L(29) + r_max**2 * 0.5 * L(30)
    d_c2 = 7 * L(30) + abs(math.sin(2 * th_max)) * d_th
    c2_min = math.cos(th_max) ** 2
    d_sec2 = d_c2 / c2_min**2 + 0.5 * L(23)
    xixi1 = math.pi / 2 * xi1m * ik_max**2 / c2_min
    d_xixi1 = xixi1 * (2 * d_ik / (1.0 / float(np.max(pair["k"][:, 0]))) + d_sec2 * c2_min + 2 * L(30)) + 0.5 * L(22)
    # d(Xi xi1)/d xi1 = Xi (1 + 4 theta tan theta) (Xi = pi / (2 k^2 cos^2 theta))
    Xi_max = math.pi / 2 / (k_min**2 * c2_min)
    d_xixi1 += Xi_max * (1 + 4 * th_max * math.tan(th_max)) * ie.xi1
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
    if ie.xi1 > 0.0 or ie.v_d > 0.0:
        # d/d xi1 of K1p k^2 xi1 cos^2 theta = K1p k^2 (cos^2 theta + 2 theta sin 2 theta)
        a1.add("xi1, x_d' of the inputs", K1p * kmax**2 * (1 + 2 * th_max) * ie.xi1 + ie.v_d)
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
    d_xi2 = ex1 + d_v1 + ie.z2
    xi2_max = float(np.max(np.abs(z[:, 1] - pair["alpha1f"][:, 0] - pair["v1"][:, 0])))
    a2 = Budget()
    a2.add("alpha1f'", ex2)
    a2.add("rho1 v1 + (alpha1f - alpha1)", cp.rho1 * d_v1 + mx["v1"] * cq.err("ctl.c1.rho") + ex1 + d_a1)
    a2.add("Xi xi1", d_xixi1)
    a2.add("l2 w^2 e1", e1m * dG[1] + 0.5 * L(22) + ps.observer.l[1] * w_m**2 * ie.e1)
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
    d_xi3 = fx1 + d_v2 + ie.z3
    xi3_max = float(np.max(np.abs(z[:, 2] - pair["alpha2f"][:, 0] - pair["v2"][:, 0])))
    num = Budget()
    num.add("K3 xi3", cp.K3 * d_xi3 + xi3_max * cq.err("ctl.K3"))
    num.add("model terms", mb.alpha_h.total * z2m + mb.beta_h.total * z3m + (mb.d_phy.total if use_dphy else 0.0))
    if ie.z2 > 0.0 or ie.z3 > 0.0 or ie.z4 > 0.0:
        a_max = float(np.max(np.abs(_alphas(rec))))
        b_max = float(np.max(np.abs(_betas(rec))))
        num.add("z2, z3, z4 of the inputs (alpha_h z2, beta_h z3, z4)", a_max * ie.z2 + b_max * ie.z3 + ie.z4)
    num.add("alpha2f' + v2'", fx2 + cp.rho2 * d_v2 + mx["v2"] * cq.err("ctl.c2.rho") + fx1 + d_a2)
    num.add("xi2, l3 w^3 e1", d_xi2 + e1m * dG[2] + 0.5 * L(20) + ps.observer.l[2] * w_m**3 * ie.e1)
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
    if ie.xi1 > 0.0:
        sig["xi1"].add("y - x_d of the inputs", ie.xi1)
    return ControllerBudget(sig)


def _alphas(rec: Recording) -> np.ndarray:
    from sil_support import nominal_model

    mm = nominal_model()
    return np.array(
        [mm.terms(rec.x_q31(k) / 2.0**31, float(rec.p_p[k]), float(rec.p_r[k])).alpha_h for k in range(rec.n)]
    )


def _betas(rec: Recording) -> np.ndarray:
    from sil_support import nominal_model

    mm = nominal_model()
    return np.array(
        [mm.terms(rec.x_q31(k) / 2.0**31, float(rec.p_p[k]), float(rec.p_r[k])).beta_h for k in range(rec.n)]
    )


def _gammas(rec: Recording, cq: ConfigQuant) -> tuple[np.ndarray, np.ndarray]:
    """gamma_pos, gamma_neg ((m/s^3)/A) of the exact model along the recording."""
    from sil_support import nominal_model

    mm = nominal_model()
    gp, gn = np.zeros(rec.n), np.zeros(rec.n)
    for k in range(rec.n):
        t = mm.terms(rec.x_q31(k) / 2.0**31, float(rec.p_p[k]), float(rec.p_r[k]))
        gp[k], gn[k] = t.gamma_pos, t.gamma_neg
    return gp, gn


# ---------------------------------------------------------------------------------------------
# the whole delay-aware task (sil_delay.py): identical releases and applied commands
# ---------------------------------------------------------------------------------------------
PIECES_MAX = 3  # pieces of the applied command per interval in these recordings (one command a slot)


def _rk4_maps(A: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """R(hA) and S(hA) of one RK4 step of x' = A x + c: x+ = R x + h S c."""
    M = h * A
    eye = np.eye(A.shape[0])
    S = eye + M @ (eye + M @ (eye + M / 4.0) / 3.0) / 2.0
    return eye + M @ S, S


def _fast_matrix(alpha: float, beta: float) -> np.ndarray:
    return np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, alpha, beta]])


def _fast_gains(alpha: float, beta: float, p: float) -> np.ndarray:
    l1 = 3.0 * p + beta
    l2 = 3.0 * p * p + alpha + beta * l1
    return np.array([l1, l2, p**3 + beta * l2 + alpha * l1])


def tv_l1(Ms: list[np.ndarray], inj: np.ndarray, post: list[np.ndarray] | None = None) -> np.ndarray:
    """Bound of |e_k| for e_{k+1} = M_k e_k + d_k, |d_k| <= inj (componentwise), e_0 = 0, at every
    k: sum_{j<k} |M_{k-1} ... M_{j+1} P_j| inj with P_j = I (or post[j]). The exact time-varying
    l1 sum along the recorded coefficients (no frozen corners). Returns (len(Ms) + 1, dim)."""
    dim = inj.shape[0]
    out = np.zeros((len(Ms) + 1, dim))
    stack = np.zeros((0, dim, dim))
    for k, M in enumerate(Ms):
        stack = np.einsum("ab,jbc->jac", M, stack) if len(stack) else stack
        P = np.eye(dim) if post is None else post[k]
        stack = np.concatenate([stack, P[None]], axis=0)
        out[k + 1] = np.einsum("jab,b->a", np.abs(stack), inj)
    return out


@dataclass
class TaskBudget:
    z: list[Budget]  # PABESO's z1..z4
    xf: list[Budget]  # the fast estimator's state at the slot
    xi1: Budget  # at s_k + H
    u: Budget
    ctl: ControllerBudget


def _as_recording(b: object, ps: ParamSet) -> tuple[Recording, dict[str, np.ndarray], np.ndarray]:
    """The releases where the controller ran, as a Recording of the controller's own inputs
    (z: PABESO's z1 with the controller's z2..z4), and its signals as a (MIL, MIL) pair."""
    from sil_delay import BothRun
    from sil_support import CTL_SIGNALS

    assert isinstance(b, BothRun)
    c = b.ctl
    ran = ~np.isnan(c["u"])
    x_nm, pp, pr = [], [], []
    last = (0, 0.0, 0.0)
    for inp in b.run.inputs:
        if inp.meas is not None:
            last = (round(inp.meas.x_L * 2.0**31 / 2.147483648), inp.meas.P_p, inp.meas.P_r)
        x_nm.append(last[0])
        pp.append(last[1])
        pr.append(last[2])
    idx = np.nonzero(ran)[0]
    zc = np.stack([b.z[idx, 0, 0], c["z2"][idx], c["z3"][idx], c["z4"][idx]], axis=1)
    rec = Recording(
        scenario=b.run.name,
        T=b.run.T,
        x_nm=np.array(x_nm, dtype=np.int64)[idx],
        p_p=np.array(pp)[idx].astype(np.int64),
        p_r=np.array(pr)[idx].astype(np.int64),
        x_d=np.round(c["x_d"][idx] * 2.0**31).astype(np.int64),
        v_d=np.round(c["v_d"][idx] * 2.0**29).astype(np.int64),
        a_d=np.zeros(len(idx), dtype=np.int64),
        j_d=np.zeros(len(idx), dtype=np.int64),
        z=np.round(zc * np.array([2.0**31, 2.0**29, 2.0**22, 2.0**20])).astype(np.int64),
        w=np.round(c["w"][idx] * 2.0**23).astype(np.int64),
        u_nA=b.u_nA[idx],
        z0=b.run.z0,
    )
    pair = {k: np.stack([c[k][idx], c[k][idx]], axis=1) for k in CTL_SIGNALS}
    return rec, pair, idx


def task_budget(b: object, ps: ParamSet = DEFAULT) -> TaskBudget:
    """Budgets of |SIL - MIL| of the whole task on identical releases (sil_delay.run_both).

    1. PABESO: the per-step injection of the observer-alone budget (roundings, model terms,
       gains; ``observer_injection``) plus the weighting of the applied command's pieces
       (<= 0.5 LSB of Q38 each in T b), propagated along the recorded steps by the exact
       time-varying l1 sum (``tv_l1``) of their error transitions: M (innovation held) after a
       sample, R(TA) (none) after a bridged slot; the state remainders through M - I.
    2. The fast estimator (same structure, 3 states, poles at -p): its roundings, the
       quantization of its gains (l_i of the model terms, Q19/Q10/Q2) times the recorded
       |eps|, the model terms and PABESO's z4 bound as jerk-channel inputs, propagated along
       the recorded steps.
    3. The prediction over H: the sub-steps' own maps applied to the estimator's bound (with
       the held innovation's coupling), plus each sub-step's roundings; the reference's
       Taylor extrapolation (roundings in Q40/Q45 and of h in Q36 times |v|, |a|).
    4. The controller: ``controller_budget`` on the recorded controller inputs, with these
       input errors (``InputErrors``) fed through the same chain (alpha1, the filters, alpha2,
       eq. 27, the division by gamma_u).
    """
    from sil_delay import BothRun

    assert isinstance(b, BothRun)
    T, p = b.run.T, ps.ecu.fast_pole
    n = len(b.run.inputs)
    rec, pair, idx = _as_recording(b, ps)
    cq = ConfigQuant(ps, "PABESO", "DBLF-CFBC")
    mb = model_budget(rec, cq)
    # ---- 1. PABESO
    opair = {f"z{i + 1}": np.stack([b.z[:, i, 0]] * 2, axis=1) for i in range(4)}
    opair["alpha_h"] = np.stack([b.alpha_h] * 2, axis=1)
    opair["beta_h"] = np.stack([b.beta_h] * 2, axis=1)
    opair["w"] = np.stack([b.w] * 2, axis=1)
    opair["w_d"] = opair["w"]
    ys = np.array([inp.meas.x_L if inp.meas is not None else np.nan for inp in b.run.inputs])
    e1 = np.where(np.isnan(ys), 0.0, ys - b.z[:, 0, 0])
    opair["e1"] = np.stack([e1, e1], axis=1)
    oi = observer_injection(rec, opair, "PABESO", ps)
    inj = sum(oi.parts.values()) + (oi.TS[:, 2] / T) * PIECES_MAX * 0.5 * L(38)
    Ms, Ps = [], []
    for k in range(1, n):
        al, be, w = b.alpha_h[k - 1], b.beta_h[k - 1], b.w[k - 1]
        if b.bridged[k - 1]:
            M = rk4_transition(error_matrix(al, be, (0.0, 0.0, 0.0, 0.0)), T)
        else:
            M = sampled_error_transition(al, be, gains(ps.observer.l, w), T)
        Ms.append(M)
        Ps.append(M - np.eye(4))
    zb_inj = tv_l1(Ms, np.asarray(inj))
    zb_rem = tv_l1(Ms, oi.lsb, Ps) + oi.lsb
    zb = [Budget() for _ in range(4)]
    for i in range(4):
        zb[i].add("roundings, model terms, gains, pieces (time-varying l1)", float(zb_inj[:, i].max()))
        zb[i].add("state remainders", float(zb_rem[:, i].max()))
    dz = np.array([zz.total for zz in zb])
    # ---- 2. the fast estimator
    xf = b.xf[:, :, 0]
    v_m, a_m = float(np.max(np.abs(xf[:, 1]))), float(np.max(np.abs(xf[:, 2])))
    dx_max = np.max(np.abs(np.diff(xf, axis=0)), axis=0)
    # |eps| = |y - x_fast|: the recorded maximum over the samples
    eps_max = float(np.nanmax(np.abs(ys[1:] - xf[1:, 0]))) if n > 1 else 0.0
    al_m, be_m = float(np.max(np.abs(b.alpha_h))), float(np.max(np.abs(b.beta_h)))
    l_m = np.max(np.abs([_fast_gains(a, c, p) for a, c in zip(b.alpha_h, b.beta_h, strict=True)]), axis=0)
    da, db = mb.alpha_h.total, mb.beta_h.total
    dl1 = db + 0.5 * L(19)
    dl2 = da + be_m * dl1 + l_m[0] * db + 1.5 * L(10)
    dl3 = be_m * dl2 + l_m[1] * db + al_m * dl1 + l_m[0] * da + 2.5 * L(2)
    u_m = float(np.max(np.abs(b.u[:, 1])))
    jerk = da * v_m + db * a_m + mb.gamma.total * u_m * 1e9 + mb.d_phy.total  # (m/s^3)
    h_rel = cq.err("obs.h") / T

    def f_inj(h: float, jerk_in: float) -> np.ndarray:
        """One step of length h: roundings, gains, jerk inputs (before the step's map S)."""
        e = (5.0 / 6.0) * np.array([h * 0.5 * L(29), h * 0.5 * L(22), h * al_m * 0.5 * L(29) + h * be_m * 0.5 * L(22)])
        e += np.array([2 * 0.5 * L(47), 2 * 0.5 * L(45), (2 + 3 + PIECES_MAX) * 0.5 * L(38)])
        e += 0.5 * np.array([L(31), L(29), L(22)])
        e[2] += v_m * 0.5 * L(23) + a_m * 0.5 * L(34)
        e += h * np.array([dl1, dl2, dl3]) * eps_max
        e[2] += h * jerk_in
        return e

    Mf, inj_f = [], np.zeros(3)
    for k in range(1, n):
        al, be = b.alpha_h[k - 1], b.beta_h[k - 1]
        A = _fast_matrix(al, be)
        R, S = _rk4_maps(A, T)
        Mf.append(R - T * S @ np.outer(_fast_gains(al, be, p), [1.0, 0.0, 0.0]) if not b.bridged[k - 1] else R)
        inj_f = np.maximum(inj_f, np.abs(S) @ f_inj(T, jerk + dz[3]))
    inj_f = inj_f + h_rel * dx_max
    xb = tv_l1(Mf, inj_f)
    xfb = [Budget().add("roundings, gains, model terms, z4 (time-varying l1)", float(xb[:, i].max())) for i in range(3)]
    dxf = np.array([x.total for x in xfb])
    # ---- 3. prediction and the reference's extrapolation
    d_xp = np.zeros(3)
    h_max = float(np.nanmax(b.ctl["h"])) if np.any(~np.isnan(b.ctl["h"])) else 0.0
    for k in idx:
        H = int(b.horizon[k, 0])
        if H <= 0:
            continue
        al, be = b.alpha_h[k], b.beta_h[k]
        A, lg = _fast_matrix(al, be), _fast_gains(al, be, p)
        m = -(-H // 1000)
        Phi, G, loc = np.eye(3), np.zeros(3), np.zeros(3)
        for i in range(m):
            t0, t1 = (i * H) // m, ((i + 1) * H) // m
            h = (t1 - t0) * 1e-6
            R, S = _rk4_maps(A, h)
            held = t0 < 1000
            Phi, G = R @ Phi, R @ G + (h * S @ lg if held else 0.0)
            loc = np.abs(R) @ loc + np.abs(S) @ f_inj(h, jerk + dz[3]) + 0.5 * L(39) * dx_max / T
        Phi_t = Phi - np.outer(G, [1.0, 0.0, 0.0])  # eps = y - x_fast: d eps = -d x_fast[0]
        d_xp = np.maximum(d_xp, np.abs(Phi_t) @ dxf + loc)
    v_e, a_e = float(np.nanmax(np.abs(b.ctl["v_d"]))), 0.0
    a_e = max(a_e, float(np.max(np.abs([inp.ref.a for inp in b.run.inputs]))))
    d_xd = 0.5 * L(31) + h_max * 0.5 * L(45) + 2 * h_max**2 * 0.5 * L(40) + v_e * 0.5 * L(36)
    d_vd = 0.5 * L(29) + 2 * h_max * 0.5 * L(40) + a_e * 0.5 * L(36)
    has_h = h_max > 0.0
    ie = InputErrors(
        xi1=max(d_xp[0] + d_xd if has_h else 0.0, dz[0]),
        v_d=d_vd if has_h else 0.0,
        z2=max(d_xp[1], dz[1]),
        z3=max(d_xp[2], dz[2]),
        z4=dz[3],
        e1=dz[0],
        k0_max=float(np.nanmax(b.ctl["k0"])),
        h_max=h_max,
    )
    # the controller's own arithmetic on these inputs (identical inputs: as controller alone,
    # with the restarted k0 and the horizon's decay factor), plus the input errors' effect
    cb = controller_budget(rec, pair, "DBLF-CFBC", ps, InputErrors(k0_max=ie.k0_max, h_max=ie.h_max))
    du_in = input_error_to_u(rec, pair, ie, ps)
    u = Budget(dict(cb.signals["u"].parts))
    u.add("input errors (prediction, z, e1, reference) through the controller, per release", float(du_in.max()))
    xi1 = Budget().add("prediction and extrapolation (H > 0), z1 (bridged)", ie.xi1)
    return TaskBudget(zb, xfb, xi1, u, cb)


def _conv_abs_impulse(P: np.ndarray, drive: np.ndarray) -> np.ndarray:
    """e_k = sum_{j<k} |P^(k-1-j)| drive_j for a sequence of drive vectors (n, d): the l1 bound of
    an LTI recursion's response to a per-step injection, step by step (not only its maximum)."""
    n, d = drive.shape
    imp = np.zeros((n, d, d))
    Pj = np.eye(d)
    for j in range(n):
        imp[j] = np.abs(Pj)
        Pj = P @ Pj
        if np.abs(Pj).max() < 1e-18:
            break
    out = np.zeros((n, d))
    for k in range(1, n):
        m = min(k, n)
        out[k] = np.einsum("jab,jb->a", imp[:m], drive[k - 1 :: -1][:m])
    return out


def input_error_to_u(
    rec: Recording, pair: dict[str, np.ndarray], ie: InputErrors, ps: ParamSet = DEFAULT
) -> np.ndarray:
    """Per release, a bound of |du| caused by the controller's input errors ``ie`` alone, through
    the controller's structure with the recorded signals at each release (rather than the
    worst-case maxima of ``controller_budget``): xi1 -> alpha1 (K1 (2/pi) k^2 cos^2 theta and
    xi1 k'/k) and Xi xi1 (slope Xi (1 + 4 theta tan theta)), z2 -> xi2, z3 -> xi3, e1 -> the
    l_i w^i e1 terms, z4 -> eq. 27 and k; alpha1 and alpha2 errors through the command filters
    and compensators by their exact l1 impulse responses, step by step; the division by the
    release's smaller gamma_u (the sign of the numerator may differ: x 2)."""
    cp, T = ps.controller, rec.T
    k = pair["k"][:, 0]
    xi1 = pair["xi1"][:, 0]
    th = np.minimum(np.pi / 2 * (xi1 / k) ** 2, cp.theta_max)
    c2 = np.cos(th) ** 2
    Xi = np.pi / 2 / (k**2 * c2)
    w = rec.w / 2.0**23
    l = ps.observer.l
    kdot_max = cp.lambda_c * max(cp.k0, ie.k0_max) + cp.mu_c * l[3] * float(np.max(w)) ** 4 * float(
        np.max(np.abs(rec.x_q31_all() - rec.z[:, 0] / 2.0**31))
    )
    K1p = 2 * cp.K1 / np.pi
    # k's own error from the inputs: mu_c dz4 and the restart's 2 dxi1
    dk = cp.mu_c * ie.z4 + (2 * ie.xi1 if ie.k0_max > cp.k0 else 0.0)
    d_a1 = K1p * k**2 * (1 + 2 * th) * ie.xi1 + ie.v_d + kdot_max / k * ie.xi1 + np.abs(xi1) / k**2 * kdot_max * dk
    d_a1 += K1p * 2 * k * np.abs(xi1) * dk  # d/dk of K1p k^2 xi1 cos^2 (the cos^2 part below)
    d_xixi1 = Xi * (1 + 4 * th * np.tan(th)) * (ie.xi1 + np.abs(xi1) / k * 2 * dk)
    f1 = CommandFilter(cp.zeta1, cp.wn1, T, cp.filter_disc)
    f2 = CommandFilter(cp.zeta2, cp.wn2, T, cp.filter_disc)
    c1 = Compensator(cp.rho1, T, cp.filter_disc)
    c2c = Compensator(cp.rho2, T, cp.filter_disc)

    def filt(f: CommandFilter, d: np.ndarray) -> np.ndarray:
        G0, G1 = np.abs(np.array(f.g0)), np.abs(np.array(f.g1))
        dprev = np.concatenate([[0.0], d[:-1]])
        drive = np.outer(d, G0) + np.outer(d + dprev, G1)
        return _conv_abs_impulse(np.array(f.phi).reshape(2, 2), drive)

    def comp(c: Compensator, d: np.ndarray) -> np.ndarray:
        dprev = np.concatenate([[0.0], d[:-1]])
        drive = (c.b0 * d + abs(c.b1) * (d + dprev))[:, None]
        return _conv_abs_impulse(np.array([[c.a]]), drive)[:, 0]

    e1f = filt(f1, d_a1)
    ev1 = comp(c1, e1f[:, 0] + d_a1)
    d_xi2 = e1f[:, 0] + ev1 + ie.z2
    d_a2 = e1f[:, 1] + cp.rho1 * ev1 + e1f[:, 0] + d_a1 + d_xixi1 + l[1] * w**2 * ie.e1 + cp.K2 * d_xi2
    e2f = filt(f2, d_a2)
    ev2 = comp(c2c, e2f[:, 0] + d_a2)
    d_xi3 = e2f[:, 0] + ev2 + ie.z3
    al, be = np.abs(_alphas(rec)), np.abs(_betas(rec))
    d_num = cp.K3 * d_xi3 + al * ie.z2 + be * ie.z3 + ie.z4 + e2f[:, 1] + cp.rho2 * ev2 + e2f[:, 0] + d_a2
    d_num += d_xi2 + l[2] * w**3 * ie.e1
    cq = ConfigQuant(ps, "PABESO", "DBLF-CFBC")
    gp, gn = _gammas(rec, cq)
    return 2 * d_num / np.minimum(gp, gn)
