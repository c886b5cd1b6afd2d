"""The one-paragraph summary that opens the ``aseha paper`` report, written from the tables and the
verdicts: every number in it is a table value printed as the tables print it (``paper_claims.fmt``)."""

from __future__ import annotations

import math
from typing import Any

from ecu_emulator.report.paper_claims import CASES, OUTSIDE, Status, Verdict, fmt, survival
from ecu_emulator.report.paper_tables import (
    CTL,
    OBS,
    PAPER,
    Cell,
    Table,
    case_label,
    num,
    valid,
)

_PHRASE: dict[Status, tuple[str, str]] = {
    "HOLDS": ("holds", "hold"),
    "DOES NOT HOLD": ("does not hold", "do not hold"),
    "NOT TESTABLE": ("is not testable", "are not testable"),
    "OUTSIDE VALIDITY": ("is not scored (outside the model)", "are not scored (outside the model)"),
}


def _and(items: list[str]) -> str:
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1]


def statuses(vs: list[Verdict]) -> str:
    """'claim 1 is not testable, claims 2 and 3 hold, claim 4 does not hold'."""
    groups: dict[Status, list[str]] = {}
    for v in vs:
        groups.setdefault(v.status, []).append(str(v.claim))
    parts = []
    for st, claims in groups.items():
        one, many = _PHRASE[st]
        parts.append(f"claim {claims[0]} {one}" if len(claims) == 1 else f"claims {_and(claims)} {many}")
    return ", ".join(parts)


def _tables(loop: dict[str, Any], case: str) -> tuple[Table, Table]:
    if case == "step":
        return loop["table2"], loop["table4"]
    return loop["table2bis"][case], loop["table4bis"][case]


def _best(t: Table, names: tuple[str, ...]) -> str:
    rm = {n: num(t[n].get("rmse_xi1_m")) for n in names if t[n].get("diverged") is None}
    return min(rm, key=lambda n: rm[n] if math.isfinite(rm[n]) else math.inf) if rm else "none"


def _rmse(c: Cell) -> str:
    return fmt(num(c.get("rmse_xi1_m")))


def _case_sentence(loop: dict[str, Any], case: str, vs: list[Verdict]) -> str:
    est, ctl = _tables(loop, case)
    label = case_label(case)
    bad = [n for n in OBS if not valid(est[n])] + [n for n in CTL if not valid(ctl[n])]
    if case == "step":
        pab = est["PABESO"]
        w = "leaves" if num(pab.get("w_above_min_frac")) > 0.0 else "never leaves"
        return (
            f"Under {label}, {statuses(vs)}: PABESO's bandwidth {w} w_min (w_max {fmt(num(pab.get('w_max')))} rad/s), "
            f"and DBLF-CFBC + PABESO tracks with RMSE(xi1) {_rmse(ctl['DBLF-CFBC'])} m "
            f"(paper: {fmt(PAPER['table4']['DBLF-CFBC']['rmse_xi1_m'])} m)."
        )
    parts: list[str] = []
    pab, dblf = est["PABESO"], ctl["DBLF-CFBC"]
    if valid(pab) and valid(dblf):
        rises = num(pab.get("w_above_min_frac")) > 0.0
        bw = f"rises to {fmt(num(pab.get('w_max')))} rad/s" if rises else "stays at w_min"
        bo, bc = _best(est, OBS), _best(ctl, CTL)
        obs = (
            "PABESO tracks best of the observers"
            if bo == "PABESO"
            else f"{bo} tracks better than PABESO (RMSE(xi1) {_rmse(est[bo])} against {_rmse(pab)} m)"
        )
        ctl_txt = (
            "DBLF-CFBC tracks best of the controllers"
            if bc == "DBLF-CFBC"
            else f"{bc} tracks better than DBLF-CFBC ({_rmse(ctl[bc])} against {_rmse(dblf)} m)"
        )
        parts.append(
            f"Under the {label} force step PABESO's bandwidth {bw}; {obs}; {ctl_txt}, whose xi1 has a share "
            f"{fmt(num(dblf.get('hf_frac')))} of its energy at the hydraulic mode; {statuses(vs)}."
        )
    if bad:
        low = min((_cells(est, ctl)[n] for n in bad), key=lambda c: num(c.get("min_pressure_Pa")))
        who = "every run" if len(bad) == len(OBS) + len(CTL) else "the runs with " + _and(sorted(set(bad)))
        parts.append(
            f"The {label} step drives a chamber pressure below zero "
            f"(down to {fmt(num(low.get('min_pressure_Pa')))} Pa) "
            f"in {who}: outside the model's validity, not scored"
            + ("." if parts or all(v.status == OUTSIDE for v in vs) else f"; {statuses(vs)}.")
        )
    return " ".join(parts)


def _cells(est: Table, ctl: Table) -> dict[str, Cell]:
    return {**est, **ctl}


def _constraint_sentence(loop: dict[str, Any]) -> str:
    cells = [c for case in CASES for n, c in _tables(loop, case)[1].items() if n != "CNISMC" and valid(c)]
    viol = [c for c in cells if num(c.get("violations")) != 0 or c.get("diverged") is not None]
    if viol:
        return f"A barrier controller violates k(t) or diverges in {len(viol)} feasible runs (Table 4, 4-bis)."
    low = min(cells, key=lambda c: num(c.get("min_margin_m")))
    return (
        "No barrier controller lets |xi1| reach k(t) in any run inside the model "
        f"(smallest margin {fmt(num(low.get('min_margin_m')))} m)."
    )


def _bus_sentence(loops: dict[str, Any], verdicts: dict[str, dict[str, list[Verdict]]]) -> str:
    a, b = verdicts["none"], verdicts["virtual"]
    survive: dict[int, list[str]] = {}
    changes: list[str] = []
    for case in CASES:
        for va, vb in zip(a[case], b[case], strict=True):
            if survival(va.status, vb.status) == "survives the bus":
                survive.setdefault(va.claim, []).append(case_label(case))
            if va.status != vb.status:
                changes.append(
                    f"claim {va.claim} under {case_label(case)} ({va.status} bus-free, {vb.status} on the bus)"
                )
    surv = (
        "; ".join(f"claim {n} survives it under {_and(cs)}" for n, cs in sorted(survive.items()))
        if survive
        else "no claim that holds bus-free holds on the bus"
    )
    chg = "the verdicts that change are " + "; ".join(changes) if changes else "no verdict changes"
    rm = []
    for case in CASES:
        ca, cb = _tables(loops["none"], case)[1]["DBLF-CFBC"], _tables(loops["virtual"], case)[1]["DBLF-CFBC"]
        if valid(ca) and valid(cb):
            rm.append(f"{_rmse(ca)} -> {_rmse(cb)} m under {case_label(case)}")
    return (
        "Over the virtual CAN bus (DBC frames, exact frame timing, the delay-aware ECU), "
        f"{surv}; {chg}. DBLF-CFBC + PABESO's RMSE(xi1), bus-free -> bus: {'; '.join(rm)}."
    )


def summary(meta: dict[str, Any], loops: dict[str, Any], verdicts: dict[str, dict[str, list[Verdict]]]) -> str:
    """The report's opening paragraph."""
    scale = meta["duration_scale"]
    short = f", every run shortened to {fmt(scale)} of its length, not comparable with the paper" if scale != 1 else ""
    s = [
        f"This bench reruns the paper's Tables 2-4 (parameter set `{meta['params']}`, "
        f"backend {meta['backend']}{short}) "
        "and adds force steps on the sprung mass (Tables 2-bis and 4-bis). Bus-free (ideal sampling):"
    ]
    none = loops["none"]
    s += [_case_sentence(none, case, verdicts["none"][case]) for case in CASES]
    s.append(_constraint_sentence(none))
    if "virtual" in loops:
        s.append(_bus_sentence(loops, verdicts))
    return " ".join(s)
