"""``aseha paper``: the paper's Tables 2-4 and Figures 3-13 rerun on this bench, with a report that
says, claim by claim, what holds.

Setup (section 5 of the paper): x_d = 0.05 sin(pi t); step case d_ext = 10 m/s^3 for 1 <= t < 5 s
over 6 s; compound case 3 sin(0.4 pi t) + 0.1 n(t) over 10 s (two periods of the sine); the observer
comparison (Tables 2-3) runs each observer in the same closed loop with DBLF-CFBC; the controller
comparison (Table 4) runs each controller with PABESO. Both disturbances enter the jerk channel.
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from tqdm import tqdm

from ecu_emulator.bench.common import RunResult
from ecu_emulator.bench.no_bus import run_closed_loop
from ecu_emulator.config import DEVIATIONS, PRINTED, ParamSet
from ecu_emulator.report import metrics as metrics_mod
from ecu_emulator.report.outputs import json_safe
from ecu_emulator.scenario import BUILTIN

OBS = ("SESO", "VBESO", "PABESO")
CTL = ("CNISMC", "FBLF", "ABLF", "DBLF-CFBC")

# The paper's printed values (Tables 2-4).
PAPER: dict[str, dict[str, dict[str, float]]] = {
    "table2": {
        "SESO": {"pe_m": 4.01e-6, "ct_s": 0.14, "os_pct": 10.1, "iae_e4": 17.62},
        "VBESO": {"pe_m": 9.31e-6, "ct_s": 0.24, "os_pct": 0.15, "iae_e4": 13.81},
        "PABESO": {"pe_m": 2.63e-6, "ct_s": 0.102, "os_pct": 0.17, "iae_e4": 15.41},
    },
    "table3": {
        "SESO": {"rmse_e1_m": 8.82e-6, "max_e1_m": 1.38e-5, "rmse_e4": 1.21, "max_e4": 2.03},
        "VBESO": {"rmse_e1_m": 2.23e-6, "max_e1_m": 9.2e-6, "rmse_e4": 0.44, "max_e4": 1.53},
        "PABESO": {"rmse_e1_m": 1.22e-6, "max_e1_m": 3.81e-6, "rmse_e4": 0.32, "max_e4": 0.76},
    },
    "table4": {
        "CNISMC": {"rmse_xi1_m": 8.06e-4, "iae_xi1": 3.76, "std_u_A": 3.15e-3, "iae_u": 13.99},
        "FBLF": {"rmse_xi1_m": 7.35e-4, "iae_xi1": 2.94, "std_u_A": 3.10e-3, "iae_u": 13.99},
        "ABLF": {"rmse_xi1_m": 4.24e-4, "iae_xi1": 0.57, "std_u_A": 3.08e-3, "iae_u": 13.95},
        "DBLF-CFBC": {"rmse_xi1_m": 5.10e-5, "iae_xi1": 0.14, "std_u_A": 3.03e-3, "iae_u": 13.81},
    },
}

# Table 4's IAE columns (and Table 2's) fit plain sums over the 1 kHz samples: we compare those
# cells with our ``*_samples`` metric of the same name.
PAPER_AS_SUMS = {("table4", "iae_xi1"): "iae_xi1_samples", ("table4", "iae_u"): "iae_u_samples"}

TABLE_KEYS = {
    "table2": ("pe_m", "ct_s", "os_pct", "iae_e4"),
    "table3": ("rmse_e1_m", "max_e1_m", "rmse_e4", "max_e4"),
    "table4": ("rmse_xi1_m", "iae_xi1", "std_u_A", "iae_u"),
}
COMMON = (
    "rmse_xi1_m",
    "max_abs_xi1_m",
    "min_margin_m",
    "violations",
    "std_u_A",
    "iae_u",
    "iae_u_samples",
    "iae_xi1_samples",
    "rmse_e1_m",
    "max_e1_m",
    "rmse_e4",
    "max_e4",
    "hf_frac",
)


def _scenarios() -> dict[str, Any]:
    return {
        "step": dataclasses.replace(BUILTIN["step"], duration=6.0),
        "compound": dataclasses.replace(BUILTIN["compound"], duration=10.0),
    }


def _cell(r: RunResult, keys: tuple[str, ...], table: str) -> dict[str, Any]:
    m = r.metrics
    d: dict[str, Any] = {k: m.get(k, math.nan) for k in (*keys, *COMMON)}
    for (tab, key), ours in PAPER_AS_SUMS.items():
        if tab == table:
            d[key + "_paper_convention"] = m[ours]
    d["diverged"] = r.diverged
    d["w_adapt_frac"] = float((r.trace.w > r.trace.w.min() + 1e-9).mean()) if len(r.trace.t) else math.nan
    return d


def _fmt(v: Any) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    if isinstance(v, int):
        return str(v)
    return f"{v:.3g}"


def progress_to(bar: Any, done: float) -> Callable[[float], None]:
    """A run's progress callback (fraction 0..1 of one run) moving ``bar`` to ``done + fraction``."""

    def draw(frac: float) -> None:
        bar.update(max(0.0, done + min(max(frac, 0.0), 1.0) - bar.n))

    return draw


def reproduce(ps: ParamSet, out: Path, progress: bool = True) -> dict[str, Any]:
    out.mkdir(parents=True, exist_ok=True)
    scs = _scenarios()
    jobs = [("step", o, "DBLF-CFBC") for o in OBS] + [("compound", o, "DBLF-CFBC") for o in OBS]
    jobs += [("step", "PABESO", c) for c in CTL if c != "DBLF-CFBC"]
    runs: dict[tuple[str, str, str], RunResult] = {}
    # a bar on a terminal only (tqdm's disable=None), never when progress is off
    with tqdm(total=len(jobs), unit="run", disable=None if progress else True, file=sys.stderr) as bar:
        for i, (sc_name, o, c) in enumerate(jobs):
            bar.set_description(f"{sc_name}: {c} + {o}")
            runs[(sc_name, o, c)] = run_closed_loop(scs[sc_name], ps, o, c, progress=progress_to(bar, i))
    tables: dict[str, Any] = {
        "params": ps.name,
        "table2": {o: _cell(runs[("step", o, "DBLF-CFBC")], TABLE_KEYS["table2"], "table2") for o in OBS},
        "table3": {o: _cell(runs[("compound", o, "DBLF-CFBC")], TABLE_KEYS["table3"], "table3") for o in OBS},
        "table4": {c: _cell(runs[("step", "PABESO", c)], TABLE_KEYS["table4"], "table4") for c in CTL},
        "paper": PAPER,
    }
    (out / "tables.json").write_text(json.dumps(json_safe(tables), indent=2) + "\n")
    figures = _figures(runs, out)
    verdicts = _verdicts(tables)
    (out / "report.md").write_text(_report(ps, tables, verdicts, figures))
    return {"tables": tables, "figures": figures, "verdicts": verdicts}


def _figures(runs: dict[tuple[str, str, str], RunResult], out: Path) -> list[str]:
    from ecu_emulator.report.plots import compare

    names: list[str] = []

    def obs_figs(sc: str, first: int) -> None:
        trs = [(o, runs[(sc, o, "DBLF-CFBC")].trace) for o in OBS]
        case = "step" if sc == "step" else "compound"
        specs = [
            (
                [("P_L", "P_L (MPa)", 1e-6), ("w", "bandwidth w (rad/s)", 1.0)],
                f"Load pressure and observer bandwidth, {case} disturbance",
            ),
            ([("x-z1", "e1 = x_L - z1 (um)", 1e6)], f"Displacement estimation error, {case} disturbance"),
            ([("z4", "z4 and d_ext (m/s^3)", 1.0)], f"Disturbance and its estimate, {case} disturbance"),
            ([("d_ext-z4", "e4 = d_ext - z4 (m/s^3)", 1.0)], f"Disturbance estimation error, {case} disturbance"),
        ]
        for i, (sig, title) in enumerate(specs):
            fn = f"fig{first + i:02d}.png"
            ref = ("z4", "d_ext", 1.0) if sig[0][0] == "z4" else None
            compare(trs, sig, f"Figure {first + i}. {title}", out / fn, reference=ref)
            names.append(fn)

    obs_figs("step", 3)
    obs_figs("compound", 7)
    trs = [(c, runs[("step", "PABESO", c)].trace) for c in CTL]
    compare(
        trs,
        [("x", "x_L (mm)", 1e3)],
        "Figure 11. Displacement tracking, step disturbance",
        out / "fig11.png",
        reference=("x", "xd", 1e3),
    )
    compare(trs, [("xi1", "xi1 (um)", 1e6), ("k", "k(t) (mm)", 1e3)], "Figure 12. Tracking error", out / "fig12.png")
    compare(trs, [("u", "u (mA)", 1e3)], "Figure 13. Control input", out / "fig13.png")
    names += ["fig11.png", "fig12.png", "fig13.png"]
    return names


def _ok(r: dict[str, Any]) -> bool:
    return r.get("diverged") is None


def _verdicts(t: dict[str, Any]) -> list[str]:
    v: list[str] = []
    t2, _t3, t4 = t["table2"], t["table3"], t["table4"]
    # 1. faster convergence of PABESO
    cts = {o: t2[o]["ct_s"] for o in OBS}
    conv = {o: c for o, c in cts.items() if c is not None and math.isfinite(c)}
    if not all(_ok(t2[o]) for o in OBS):
        v.append("Claim 1 (PABESO converges fastest, CT 0.102 s): NOT TESTABLE - a closed loop diverged.")
    elif "PABESO" in conv and all(conv["PABESO"] < c for o, c in conv.items() if o != "PABESO") and len(conv) == 3:
        v.append(
            f"Claim 1 (PABESO converges fastest): HOLDS - CT {', '.join(f'{o} {_fmt(c)} s' for o, c in cts.items())}."
        )
    else:
        v.append(
            "Claim 1 (PABESO converges fastest, CT 0.102 s): DOES NOT HOLD - CT "
            + ", ".join(f"{o} {_fmt(c)} s" for o, c in cts.items())
            + " (n/a: z4 never stays within 5 % of the step before it ends). The bandwidth of PABESO "
            f"left w_min for {100 * t2['PABESO']['w_adapt_frac']:.1f} % of the step run."
        )
    # 2. lowest tracking error
    rm = {c: t4[c]["rmse_xi1_m"] for c in CTL if _ok(t4[c])}
    if "DBLF-CFBC" not in rm:
        v.append("Claim 2 (DBLF-CFBC has the lowest tracking error): DOES NOT HOLD - DBLF-CFBC diverged.")
    else:
        best = min(rm, key=lambda c: rm[c])
        word = "HOLDS" if best == "DBLF-CFBC" else "DOES NOT HOLD"
        v.append(
            f"Claim 2 (DBLF-CFBC has the lowest tracking error): {word} - RMSE(xi1) "
            + ", ".join(f"{c} {_fmt(x)} m" for c, x in rm.items())
            + f"; lowest: {best}."
        )
    # 3. strict constraint satisfaction
    bl = [c for c in CTL if c != "CNISMC"]
    viol = {c: t4[c]["violations"] for c in bl}
    if all(_ok(t4[c]) and viol[c] == 0 for c in bl):
        v.append(
            "Claim 3 (strict constraint satisfaction): HOLDS - no sample with |xi1| >= k(t); min margins "
            + ", ".join(f"{c} {_fmt(t4[c]['min_margin_m'])} m" for c in bl)
            + "."
        )
    else:
        v.append(
            "Claim 3 (strict constraint satisfaction): DOES NOT HOLD - violations "
            + ", ".join(f"{c} {viol[c]}{' (diverged)' if not _ok(t4[c]) else ''}" for c in bl)
            + "."
        )
    # 4. equal control effort
    iu = {c: t4[c]["iae_u"] for c in CTL if _ok(t4[c])}
    if len(iu) == len(CTL):
        spread = (max(iu.values()) - min(iu.values())) / max(min(iu.values()), 1e-12)
        word = "HOLDS" if spread <= 0.05 else "DOES NOT HOLD"
        v.append(
            f"Claim 4 (equal control effort): {word} - IAE(u) spread {100 * spread:.2f} % "
            f"({', '.join(f'{c} {_fmt(x)} A s' for c, x in iu.items())})."
        )
    else:
        v.append("Claim 4 (equal control effort): NOT TESTABLE - a closed loop diverged.")
    return v


def _report(ps: ParamSet, t: dict[str, Any], verdicts: list[str], figures: list[str]) -> str:
    L: list[str] = [f"# Reproduction of the paper's Tables 2-4 and Figures 3-13 (parameter set `{ps.name}`)", ""]
    L += [
        "Generated by `aseha paper`. Every number below is recomputed on each run; the paper's value",
        "stands beside ours. Runs that diverged are reported as such (their metrics cover the time",
        "until divergence).",
        "",
    ]
    L += ["## Claims", ""] + [f"- {x}" for x in verdicts] + [""]
    for tab, title, cols in (
        ("table2", "Table 2 - estimation, step disturbance (closed loop with DBLF-CFBC)", OBS),
        ("table3", "Table 3 - estimation, compound disturbance (closed loop with DBLF-CFBC)", OBS),
        ("table4", "Table 4 - control, step disturbance (with PABESO)", CTL),
    ):
        L += [
            f"## {title}",
            "",
            "| metric | " + " | ".join(f"{c} ours | {c} paper" for c in cols) + " |",
            "|---|" + "---|---|" * len(cols),
        ]
        for key in TABLE_KEYS[tab]:
            row = [key]
            for c in cols:
                ours = t[tab][c].get(key + "_paper_convention", t[tab][c][key])
                row += [_fmt(ours), _fmt(PAPER[tab][c][key])]
            L.append("| " + " | ".join(row) + " |")
        for key in ("violations", "min_margin_m", "max_abs_xi1_m", "hf_frac"):
            L.append("| " + " | ".join([key] + [x for c in cols for x in (_fmt(t[tab][c][key]), "-")]) + " |")
        div = [f"{c}: {t[tab][c]['diverged']}" for c in cols if t[tab][c]["diverged"]]
        if div:
            L += ["", "Diverged: " + "; ".join(div)]
        if tab == "table4":
            L += [
                "",
                "IAE cells of Table 4 are compared as plain sums over the 1 kHz samples (`*_samples`), the",
                "convention the paper's numbers fit; time integrals are 1000x smaller (`iae_xi1`, `iae_u` in",
                "tables.json).",
            ]
        L.append("")
    L += ["## Figures", ""] + [f"![{f}]({f})" for f in figures] + [""]
    L += ["## Parameter set", "", "```json", json.dumps(ps.to_dict(), indent=1), "```", ""]
    if ps != PRINTED:
        L += ["Deviations from the printed values:", ""] + [f"- **{k}**: {v}" for k, v in DEVIATIONS.items()] + [""]
    L += ["## Metric definitions", "", "```", (metrics_mod.__doc__ or "").strip(), "```", ""]
    return "\n".join(L)
