"""ParamSet -> the firmware's ``aseha_config_t`` (firmware/src/aseha_config.h), in fixed point.

One conversion for both uses, so Python and C cannot drift:
- ``tools/gen_fw_config.py`` writes the default set as C (``firmware/src/aseha_config_default.c``);
- ``ecu.sil.task`` fills the same struct at run time through cffi for any ParamSet.

``build_config`` returns a nested dict whose keys are exactly the struct's fields (a test checks
them against the header); every leaf is an ``int`` that fits its C type. Each field's Q format and
meaning are in ``FIELDS`` (and beside the field in the header). A parameter set whose values do
not fit the formats raises ``FwConfigError`` naming the field and the admissible range, rather
than wrapping or silently clipping.

The command-filter and compensator coefficients come from ``ecu/filters.py`` itself
(``CommandFilter``, ``Compensator``): the firmware stores the reference's own discretization
(predictive first-order hold by default), only rescaled to the coordinates (chi1, chi2/wn).
"""

from __future__ import annotations

import ast
import math
import re
from collections.abc import Callable
from functools import cache
from pathlib import Path
from typing import Any

from ecu_emulator.config import ConfigError, ParamSet
from ecu_emulator.ecu.filters import CommandFilter, Compensator
from ecu_emulator.ecu.sil.build import FIRMWARE_DIR
from plant_sim.params import PlantParams

CONFIG_VERSION = 2

LAWS = {"PABESO": 0, "SESO": 1, "VBESO": 2}
CONTROLLERS = ("DBLF-CFBC", "FBLF", "ABLF")

X_MAX_NM = 100_000_000  # 0.1 m, the stroke limit (range check of the ECU input)
P_MAX_PA = 25_000_000  # 25 MPa
K_MIN_M = 2.0**-10  # lower guard of k (1/k in Q20 stays below 2^30)
THETA_MAX_LIMIT = 1.5  # rad: 1/cos^2 in Q23 needs cos^2(theta_max) >= 1/256
FAST_POLE_MAX = 600.0  # rad/s: the fast estimator's gains fit Q19/Q10/Q2 (fast_est.h)
H_MAX_PERIODS = 16  # the firmware's horizon guard h_max = 16 T ...
H_MAX_US = 31_000  # ... and below 31.25 ms (the horizon in Q36 s, int32)
# |coefficient| bounds of the command filters (aseha_filt_cfg_t): with them every product in
# filt_update() is < 2^61 and the sums stay < 2^63
FILTER_COEF_LIMITS = {
    "P00": 2.0,
    "P01": 2.0**-8,
    "P10": 2048.0,
    "P11": 2.0,
    "G00": 2.0,
    "G01": 2048.0,
    "G10": 2.0,
    "G11": 2048.0,
}

PABESO_H = FIRMWARE_DIR / "src" / "pabeso.h"
_DEFINE = re.compile(r"^\s*#define\s+(PABESO_\w+)\s+(.+?)\s*(?:/\*.*)?$")


def _eval_define(expr: str, known: dict[str, int]) -> int:
    """Value of a #define body made of unsigned literals, earlier names, + and - (and parentheses)."""
    tree = ast.parse(re.sub(r"\b(\d+)[Uu]\b", r"\1", expr), mode="eval")

    def ev(n: ast.expr) -> int:
        if isinstance(n, ast.Constant) and isinstance(n.value, int):
            return n.value
        if isinstance(n, ast.Name) and n.id in known:
            return known[n.id]
        if isinstance(n, ast.BinOp) and isinstance(n.op, ast.Add | ast.Sub):
            a, b = ev(n.left), ev(n.right)
            return a + b if isinstance(n.op, ast.Add) else a - b
        raise ValueError(f"{PABESO_H.name}: cannot evaluate #define body {expr!r}")

    return ev(tree.body)


@cache
def header_formats(path: Path = PABESO_H) -> dict[str, int]:
    """The observer's fixed Q formats (``#define PABESO_*`` of firmware/src/pabeso.h)."""
    out: dict[str, int] = {}
    for line in path.read_text().splitlines():
        m = _DEFINE.match(line)
        if m:
            out[m.group(1)] = _eval_define(m.group(2), out)
    return out


def _fmt(name: str) -> int:
    return header_formats()[f"PABESO_{name}"]


# RK4 increment formats of z1..z4 and the formats of the controller's gain products (pabeso.h):
# every shift of pabeso_gains()/obs_products()/pabeso_propagate() must lie in [1, 62]
_Q_INC = tuple(_fmt(f"Q_INC{i}") for i in range(1, 5))
_Q_GE = (None, _fmt("Q_GE2"), _fmt("Q_GE3"), _fmt("Q_GE4"))
_Q_W, _Q_L, _Q_H, _Q_E1 = _fmt("Q_W"), _fmt("Q_L"), _fmt("Q_H"), _fmt("Q_E1")


# field -> (Q format, unit, meaning); Q None for plain integers
FIELDS: dict[str, tuple[int | None, str, str]] = {
    "version": (None, "", "layout version"),
    "x_max_nm": (0, "nm", "accepted |x_L|"),
    "p_max_pa": (0, "Pa", "accepted pressure range [0, p_max]"),
    "model.L_p": (31, "m", "V_p0 / A_p"),
    "model.L_r": (31, "m", "V_r0 / A_r"),
    "model.c_ap": (19, "m/s^2", "(beta_e/m) A_p + (B/m) cl0"),
    "model.c_ar": (19, "m/s^2", "(beta_e/m) A_r + (B/m) cl0"),
    "model.b_m": (25, "1/s", "B / m"),
    "model.cl0": (30, "m/s", "2 beta_e c_ip / (A_p + A_r)"),
    "model.clg": (26, "m^2/s^3", "cl0 g"),
    "model.bmcep": (48, "1/(Pa s^2 m)", "(beta_e/m) c_ep"),
    "model.gq": (54, "(m^2/s^3)/(nA sqrt(Pa))", "(beta_e/m) k_t k_sv 1e-9"),
    "model.P_s": (0, "Pa", "supply pressure"),
    "model.P_0": (0, "Pa", "return pressure"),
    "obs.law": (None, "", "0 PABESO, 1 SESO, 2 VBESO"),
    "obs.h": (_Q_H, "s", "sample period T"),
    "obs.l": (_Q_L, "", "l1..l4"),
    "obs.q_w": (None, "", "Q formats of w^i"),
    "obs.q_g": (None, "", "Q formats of l_i w^i"),
    "obs.q_hg": (None, "", "Q formats of T l_i w^i"),
    "obs.w_min": (_Q_W, "rad/s", ""),
    "obs.w_max": (_Q_W, "rad/s", ""),
    "obs.w_span": (_Q_W, "rad/s", "w_max - w_min"),
    "obs.A_ratio": (31, "", "A_r / A_p"),
    "obs.P_nom": (4, "Pa", ""),
    "obs.delta_P": (4, "Pa", ""),
    "obs.eta_pmax": (48, "1/Pa", "eta / P_max"),
    "obs.s_decay": (31, "", "exp(-T/tau) - 1"),
    "obs.s_gain": (31, "", "(1 - exp(-T/tau)) (1 - K_f)"),
    "obs.K_f": (31, "", ""),
    "obs.K_f1": (31, "", "1 - K_f"),
    "obs.seso_eps": (31, "m", ""),
    "obs.seso_w": (23, "rad/s", "min(h w_min, w_max)"),
    "obs.vb_delta": (31, "m", ""),
    "obs.vb_k": (16, "1/m", ""),
    "obs.vb_gain": (23, "rad/s", "(w_max - w_min) 2/pi"),
    "ctl.adaptive": (None, "", "1 DBLF-CFBC/ABLF, 0 FBLF"),
    "ctl.use_dphy": (None, "", "1 DBLF-CFBC/FBLF, 0 ABLF"),
    "ctl.K1p": (20, "1/s", "2 K1 / pi"),
    "ctl.K2": (20, "1/s", ""),
    "ctl.K3": (20, "1/s", ""),
    "ctl.k0": (31, "m", ""),
    "ctl.lambda_c": (26, "1/s", ""),
    "ctl.k_decay": (34, "", "exp(-lambda_c T) - 1"),
    "ctl.lambda_T": (36, "", "lambda_c T"),
    "ctl.mu_c": (42, "m/(m/s^3)", ""),
    "ctl.k_inf": (31, "m", ""),
    "ctl.k_fixed": (31, "m", ""),
    "ctl.k_min": (31, "m", "2^-10 m"),
    "ctl.theta_max": (29, "rad", ""),
    "ctl.u_max_nA": (0, "nA", ""),
    "ctl.f1.P00": (28, "", "Phi[0][0]"),
    "ctl.f1.P01": (38, "s", "Phi[0][1]"),
    "ctl.f1.P10": (18, "1/s", "Phi[1][0]"),
    "ctl.f1.P11": (28, "", "Phi[1][1]"),
    "ctl.f1.G00": (28, "", "G0[0]"),
    "ctl.f1.G01": (18, "1/s", "G0[1]"),
    "ctl.f1.G10": (28, "", "G1[0]"),
    "ctl.f1.G11": (18, "1/s", "G1[1]"),
    "ctl.f2.P00": (28, "", "Phi[0][0]"),
    "ctl.f2.P01": (38, "s", "Phi[0][1]"),
    "ctl.f2.P10": (18, "1/s", "Phi[1][0]"),
    "ctl.f2.P11": (28, "", "Phi[1][1]"),
    "ctl.f2.G00": (28, "", "G0[0]"),
    "ctl.f2.G01": (18, "1/s", "G0[1]"),
    "ctl.f2.G10": (28, "", "G1[0]"),
    "ctl.f2.G11": (18, "1/s", "G1[1]"),
    "ctl.c1.rho": (24, "1/s", ""),
    "ctl.c1.am1": (34, "", "exp(-rho T) - 1"),
    "ctl.c1.b0": (39, "s", ""),
    "ctl.c1.b1": (39, "s", ""),
    "ctl.c2.rho": (24, "1/s", ""),
    "ctl.c2.am1": (34, "", ""),
    "ctl.c2.b0": (39, "s", ""),
    "ctl.c2.b1": (39, "s", ""),
    "tim.delay_comp": (None, "", "1: predict across the measured delay"),
    "tim.T_us": (0, "us", "sample period"),
    "tim.d0_us": (0, "us", "delay assumed before the first echo"),
    "tim.h_max_us": (0, "us", "largest horizon (firmware guard)"),
    "tim.n_fault": (None, "", "missed slots before FAULT"),
    "tim.m_recover": (None, "", "consecutive samples in FAULT before RUN"),
    "tim.u_safe_nA": (0, "nA", "valve command in FAULT"),
    "tim.fe_3p": (19, "1/s", "3 p"),
    "tim.fe_3p2": (10, "1/s^2", "3 p^2"),
    "tim.fe_p3": (2, "1/s^3", "p^3"),
}

_LIST_FIELDS = {"obs.l"}

INT32_MIN = -(2**31)
INT32_MAX = 2**31 - 1


class FwConfigError(ConfigError):
    """A parameter set the fixed-point firmware cannot represent; the message names the field."""


def to_fixed(value: float, q: int, field: str = "value") -> int:
    """round(value * 2^q), ties away from zero (as the firmware rounds), checked against int32."""
    if not math.isfinite(value):
        raise FwConfigError(f"{field}: {value!r} is not finite")
    scaled = abs(value) * 2.0**q
    r = math.floor(scaled + 0.5)
    r = -r if value < 0 else r
    if not INT32_MIN <= r <= INT32_MAX:
        lo, hi = INT32_MIN / 2.0**q, INT32_MAX / 2.0**q
        raise FwConfigError(f"{field} = {value:.6g} does not fit Q{q} (range [{lo:.6g}, {hi:.6g}])")
    return int(r)


def from_fixed(raw: int, q: int) -> float:
    return float(raw) / 2.0**q


def _check(cond: bool, field: str, why: str) -> None:
    if not cond:
        raise FwConfigError(f"{field}: {why} (fixed-point firmware limit, see firmware/README.md)")


Fx = Callable[[str, float], int]


def _fx(path: str, value: float) -> int:
    q = FIELDS[path][0]
    assert q is not None
    return to_fixed(value, q, path)


def _filter(path: str, zeta: float, wn: float, T: float, disc: Any, _fx: Fx = _fx) -> dict[str, Any]:
    f = CommandFilter(zeta, wn, T, disc)
    p, g0, g1 = f.phi, f.g0, f.g1
    vals = {"P00": p[0], "P01": p[1], "P10": p[2], "P11": p[3], "G00": g0[0], "G01": g0[1], "G10": g1[0], "G11": g1[1]}
    out: dict[str, Any] = {}
    for name, v in vals.items():
        lim = FILTER_COEF_LIMITS[name]
        _check(abs(v) <= lim, f"{path}.{name}", f"|{v:.6g}| > {lim:.6g}")
        out[name] = _fx(f"{path}.{name}", v)
    return out


def _compensator(path: str, rho: float, T: float, disc: Any, _fx: Fx = _fx) -> dict[str, Any]:
    c = Compensator(rho, T, disc)
    _check(rho * T < 0.12, f"{path}.rho", f"rho T = {rho * T:.4g} must be < 0.12")
    return {
        "rho": _fx(f"{path}.rho", rho),
        "am1": _fx(f"{path}.am1", c.a - 1.0),
        "b0": _fx(f"{path}.b0", c.b0),
        "b1": _fx(f"{path}.b1", c.b1),
    }


def _timing(ps: ParamSet, lambda_c: float, _fx: Fx = _fx) -> dict[str, Any]:
    """aseha_timing_cfg_t: delay compensation, the fast estimator's pole, the mode machine."""
    e = ps.ecu
    T_us = round(e.T * 1e6)
    _check(abs(T_us - e.T * 1e6) < 1e-6, "ecu.T", f"T = {e.T!r} s must be a whole number of microseconds")
    _check(0.0 < e.fast_pole <= FAST_POLE_MAX, "ecu.fast_pole", f"must lie in (0, {FAST_POLE_MAX:g}] rad/s")
    _check(e.n_fault >= 1 and e.m_recover >= 1, "ecu.n_fault/m_recover", "must be >= 1")
    _check(e.n_fault < 2**32 and e.m_recover < 2**32, "ecu.n_fault/m_recover", "must be < 2^32")
    _check(e.d0_us < 2**31, "ecu.d0_us", "must be < 2^31 us")
    h_max = min(H_MAX_PERIODS * T_us, H_MAX_US)
    _check(lambda_c * h_max * 1e-6 < 1.0, "controller.lambda_c", "lambda_c h_max must be < 1")
    p = e.fast_pole
    return {
        "delay_comp": 1 if e.delay_comp else 0,
        "T_us": T_us,
        "d0_us": int(e.d0_us),
        "h_max_us": h_max,
        "n_fault": int(e.n_fault),
        "m_recover": int(e.m_recover),
        "u_safe_nA": _fx("tim.u_safe_nA", e.u_safe * 1e9),
        "fe_3p": _fx("tim.fe_3p", 3.0 * p),
        "fe_3p2": _fx("tim.fe_3p2", 3.0 * p * p),
        "fe_p3": _fx("tim.fe_p3", p**3),
    }


def _q_for(max_value: float) -> int:
    """The largest Q with max_value * 2^Q < 2^30 (one bit of headroom below int32)."""
    return 30 - math.ceil(math.log2(max_value)) if max_value > 0 else 30


def gain_formats(l: tuple[float, ...], w_max: float, T: float) -> tuple[list[int], list[int], list[int]]:
    """Q formats of w^i, G_i = l_i w^i and T G_i (int32) for w <= w_max (aseha_obs_cfg_t.q_w, q_g, q_hg)."""
    q_w = [_Q_W] + [_q_for(w_max ** (i + 1)) for i in range(1, 4)]
    q_g = [_q_for(max(abs(l[i]), 1e-9) * w_max ** (i + 1)) for i in range(4)]
    q_hg = [_q_for(max(abs(l[i]), 1e-9) * w_max ** (i + 1) * T) for i in range(4)]
    shifts = {}
    for i in range(4):
        if i > 0:
            shifts[f"w^{i + 1}"] = q_w[i - 1] + _Q_W - q_w[i]
        shifts[f"l{i + 1} w^{i + 1}"] = q_w[i] + _Q_L - q_g[i]
        shifts[f"T l{i + 1} w^{i + 1}"] = q_g[i] + _Q_H - q_hg[i]
        shifts[f"T l{i + 1} w^{i + 1} e1"] = q_hg[i] + _Q_E1 - _Q_INC[i]
        ge = _Q_GE[i]
        if ge is not None:
            shifts[f"l{i + 1} w^{i + 1} e1"] = q_g[i] + _Q_E1 - ge
    for name, sh in shifts.items():
        _check(1 <= sh <= 62, f"observer (l, w_max) / ecu.T: product {name}", f"shift {sh} outside [1, 62]")
    for name, q in (("q_w", q_w), ("q_g", q_g), ("q_hg", q_hg)):
        _check(all(0 <= x <= 62 for x in q), f"observer (l, w_max) / ecu.T: {name} = {q}", "formats outside [0, 62]")
    return q_w, q_g, q_hg


def build_config(
    ps: ParamSet,
    observer: str = "PABESO",
    controller: str = "DBLF-CFBC",
    nominal: PlantParams | None = None,
    ideal: dict[str, float] | None = None,
) -> dict[str, Any]:
    """The firmware configuration for a parameter set, observer law and controller variant.

    ``ideal``, if given, receives the exact value of every fixed-point field (``"model.L_p"``,
    ``"obs.l[2]"``, ...), from which the quantization error of each constant follows.
    """
    counters: dict[str, int] = {}

    def fx(path: str, value: float) -> int:
        """_fx, recording the exact value in ``ideal``."""
        if ideal is not None:
            if path in _LIST_FIELDS:
                i = counters.get(path, 0)
                counters[path] = i + 1
                ideal[f"{path}[{i}]"] = value
            else:
                ideal[path] = value
        return _fx(path, value)

    obs_name, ctl_name = observer.upper(), controller.upper()
    if ctl_name in ("DBLF", "PROPOSED"):
        ctl_name = "DBLF-CFBC"
    if obs_name not in LAWS:
        raise FwConfigError(f"observer {observer!r}: the firmware implements {', '.join(LAWS)}")
    if ctl_name not in CONTROLLERS:
        raise FwConfigError(f"controller {controller!r}: the firmware implements {', '.join(CONTROLLERS)}")
    p = (nominal or PlantParams()).with_(leakage="remark2")
    op, cp, T = ps.observer, ps.controller, ps.ecu.T
    _check(T <= 2.0**-8 * 0.999, "ecu.T", f"T = {T:.4g} s must be < {2.0**-8:.4g} s (Q39)")
    _check(op.w_max < 256.0, "observer.w_max", "must be < 256 rad/s (Q23)")
    _check(cp.theta_max <= THETA_MAX_LIMIT, "controller.theta_max", f"must be <= {THETA_MAX_LIMIT}")
    _check(cp.k_inf >= K_MIN_M and cp.k_fixed >= K_MIN_M, "controller.k_inf/k_fixed", f"must be >= {K_MIN_M:.4g} m")
    _check(cp.lambda_c * T < 0.12, "controller.lambda_c", "lambda_c T must be < 0.12")
    L_p, L_r = p.V_p0 / p.A_p, p.V_r0 / p.A_r
    _check(min(L_p, L_r) - 0.1 > 2.0**-7, "plant V_p0/A_p, V_r0/A_r", "chamber volumes must stay > 0 at |x| = 0.1 m")
    bm = p.beta_e / p.m_L
    cl0 = 2.0 * p.beta_e * p.c_ip / (p.A_p + p.A_r)
    Bm = p.B / p.m_L
    a = math.exp(-T / op.tau)
    _check(all(0.0 <= v < 8.0 for v in op.l), "observer.l", "each l_i must lie in [0, 8) (Q28)")
    q_w, q_g, q_hg = gain_formats(op.l, op.w_max, T)
    tim = _timing(ps, cp.lambda_c, fx)
    return {
        "version": CONFIG_VERSION,
        "x_max_nm": X_MAX_NM,
        "p_max_pa": P_MAX_PA,
        "model": {
            "L_p": fx("model.L_p", L_p),
            "L_r": fx("model.L_r", L_r),
            "c_ap": fx("model.c_ap", bm * p.A_p + Bm * cl0),
            "c_ar": fx("model.c_ar", bm * p.A_r + Bm * cl0),
            "b_m": fx("model.b_m", Bm),
            "cl0": fx("model.cl0", cl0),
            "clg": fx("model.clg", cl0 * p.g),
            "bmcep": fx("model.bmcep", bm * p.c_ep),
            "gq": fx("model.gq", bm * p.k_q * 1e-9),
            "P_s": fx("model.P_s", p.P_s),
            "P_0": fx("model.P_0", p.P_0),
        },
        "obs": {
            "law": LAWS[obs_name],
            "h": fx("obs.h", T),
            "l": [fx("obs.l", v) for v in op.l],
            "q_w": q_w,
            "q_g": q_g,
            "q_hg": q_hg,
            "w_min": fx("obs.w_min", op.w_min),
            "w_max": fx("obs.w_max", op.w_max),
            "w_span": fx("obs.w_span", op.w_max - op.w_min),
            "A_ratio": fx("obs.A_ratio", p.A_r / p.A_p),
            "P_nom": fx("obs.P_nom", op.P_nom),
            "delta_P": fx("obs.delta_P", op.delta_P),
            "eta_pmax": fx("obs.eta_pmax", op.eta / op.P_max),
            "s_decay": fx("obs.s_decay", a - 1.0),
            "s_gain": fx("obs.s_gain", (1.0 - a) * (1.0 - op.K_f)),
            "K_f": fx("obs.K_f", op.K_f),
            "K_f1": min(fx("obs.K_f1", min(1.0 - op.K_f, 1.0 - 2.0**-31)), INT32_MAX),
            "seso_eps": fx("obs.seso_eps", op.seso_eps),
            "seso_w": fx("obs.seso_w", min(op.seso_h * op.w_min, op.w_max)),
            "vb_delta": fx("obs.vb_delta", op.vbeso_delta),
            "vb_k": fx("obs.vb_k", op.vbeso_k),
            "vb_gain": fx("obs.vb_gain", (op.w_max - op.w_min) * 2.0 / math.pi),
        },
        "ctl": {
            "adaptive": 0 if ctl_name == "FBLF" else 1,
            "use_dphy": 0 if ctl_name == "ABLF" else 1,
            "K1p": fx("ctl.K1p", 2.0 * cp.K1 / math.pi),
            "K2": fx("ctl.K2", cp.K2),
            "K3": fx("ctl.K3", cp.K3),
            "k0": fx("ctl.k0", cp.k0),
            "lambda_c": fx("ctl.lambda_c", cp.lambda_c),
            "k_decay": fx("ctl.k_decay", math.exp(-cp.lambda_c * T) - 1.0),
            "lambda_T": fx("ctl.lambda_T", cp.lambda_c * T),
            "mu_c": fx("ctl.mu_c", cp.mu_c),
            "k_inf": fx("ctl.k_inf", cp.k_inf),
            "k_fixed": fx("ctl.k_fixed", cp.k_fixed),
            "k_min": fx("ctl.k_min", K_MIN_M),
            "theta_max": fx("ctl.theta_max", cp.theta_max),
            "u_max_nA": fx("ctl.u_max_nA", min(cp.u_max, 2.147) * 1e9),
            "f1": _filter("ctl.f1", cp.zeta1, cp.wn1, T, cp.filter_disc, fx),
            "f2": _filter("ctl.f2", cp.zeta2, cp.wn2, T, cp.filter_disc, fx),
            "c1": _compensator("ctl.c1", cp.rho1, T, cp.filter_disc, fx),
            "c2": _compensator("ctl.c2", cp.rho2, T, cp.filter_disc, fx),
        },
        "tim": tim,
    }


def flatten(cfg: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """{"ctl.f1.P": [...], ...}: the leaves of a nested config."""
    out: dict[str, Any] = {}
    for k, v in cfg.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flatten(v, key + "."))
        else:
            out[key] = v
    return out


_UNSIGNED = {
    "version",
    "obs.law",
    "obs.q_w",
    "obs.q_g",
    "obs.q_hg",
    "ctl.adaptive",
    "ctl.use_dphy",
    "tim.delay_comp",
    "tim.n_fault",
    "tim.m_recover",
}


def _c_int(path: str, v: int) -> str:
    if path in _UNSIGNED:
        return f"{v}U"
    return "(-2147483647 - 1)" if v == INT32_MIN else str(v)


def _c_comment(path: str, v: Any) -> str:
    q, unit, _ = FIELDS[path]
    if q is None:
        return ""
    vals = v if isinstance(v, list) else [v]
    txt = ", ".join(f"{from_fixed(x, q):.9g}" for x in vals)
    u = f" {unit}" if unit else ""
    return f" /* Q{q}{u}: {txt} */"


def to_c_initializer(cfg: dict[str, Any], indent: int = 1, prefix: str = "") -> str:
    """Designated initializer body for a nested config."""
    pad = "    " * indent
    lines: list[str] = []
    for k, v in cfg.items():
        path = f"{prefix}{k}"
        if isinstance(v, dict):
            lines.append(f"{pad}.{k} = {{")
            lines.append(to_c_initializer(v, indent + 1, path + "."))
            lines.append(f"{pad}}},")
        elif isinstance(v, list):
            items = ", ".join(_c_int(path, x) for x in v)
            lines.append(f"{pad}.{k} = {{{items}}},{_c_comment(path, v)}")
        else:
            lines.append(f"{pad}.{k} = {_c_int(path, v)},{_c_comment(path, v)}")
    return "\n".join(lines)
