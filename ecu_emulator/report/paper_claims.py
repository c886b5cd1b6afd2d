"""The paper's four claims judged from table values only (``paper_tables``): each verdict is a pure
function of the cells it names, so the same tables always give the same verdicts, and flipping the
values flips them.

1. PABESO's disturbance estimate converges fastest (Table 2's CT; Table 2-bis under a force step);
2. DBLF-CFBC has the lowest tracking error (Table 4's RMSE(xi1));
3. the barrier controllers never let |xi1| reach k(t) (no violation);
4. the four controllers spend the same control effort (IAE(u) within 5 %).

A claim is OUTSIDE VALIDITY (not scored) when a run it compares left the plant model's validity
(a chamber pressure below zero), NOT TESTABLE when a run it needs diverged or, for claim 1, when
PABESO's bandwidth never left w_min (its adaptive law was never exercised).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Literal

from ecu_emulator.report.paper_tables import (
    CTL,
    FORCE_CASES,
    OBS,
    Table,
    completed,
    num,
    outside_validity,
)

Status = Literal["HOLDS", "DOES NOT HOLD", "NOT TESTABLE", "OUTSIDE VALIDITY"]
HOLDS: Status = "HOLDS"
FAILS: Status = "DOES NOT HOLD"
UNTESTABLE: Status = "NOT TESTABLE"
OUTSIDE: Status = "OUTSIDE VALIDITY"

CLAIMS = {
    1: "PABESO's disturbance estimate converges fastest, paper: CT 0.102 s",
    2: "DBLF-CFBC has the lowest tracking error",
    3: "strict constraint satisfaction",
    4: "equal control effort",
}
BLF = ("FBLF", "ABLF", "DBLF-CFBC")
CONV_BAND = 5.0  # %, the convergence band of CT (metrics.step_metrics)
EFFORT_SPREAD = 0.05  # claim 4: IAE(u) within 5 % of the lowest
CASES = ("step", *FORCE_CASES)  # the paper's jerk step (Tables 2 and 4), then each force step


@dataclass(frozen=True)
class Verdict:
    claim: int
    status: Status
    evidence: str

    def line(self) -> str:
        return f"Claim {self.claim} ({CLAIMS[self.claim]}): {self.status} - {self.evidence}"

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def fmt(v: Any) -> str:
    """How every table and the summary print a value (3 significant digits, n/a for NaN)."""
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return str(v)
    return f"{v:.3g}"


def _gate(claim: int, t: Table, names: tuple[str, ...]) -> Verdict | None:
    """OUTSIDE VALIDITY when a run of ``names`` left the plant model (``outside_validity``)."""
    out = [n for n in names if outside_validity(t[n]) is not None]
    if out:
        lows = ", ".join(f"{n} {fmt(num(t[n].get('min_pressure_Pa')))} Pa" for n in out)
        return Verdict(claim, OUTSIDE, f"not scored: a chamber pressure falls below zero (cavitation), lowest: {lows}.")
    return None


def _listing(t: Table, names: tuple[str, ...], key: str, unit: str) -> str:
    def one(n: str) -> str:
        v = num(t[n].get(key))
        return f"{n} {fmt(v)}{unit if math.isfinite(v) else ''}"

    return ", ".join(one(n) for n in names)


def claim1(t2: Table) -> Verdict:
    """From an observer table (Table 2, or 2-bis): CT of each observer and PABESO's bandwidth."""
    gate = _gate(1, t2, OBS)
    if gate is not None:
        return gate
    div = [o for o in OBS if not completed(t2[o])]
    if div:
        return Verdict(1, UNTESTABLE, f"a closed loop diverged ({', '.join(div)}).")
    ct = {o: num(t2[o].get("ct_s")) for o in OBS}
    cts = "CT " + _listing(t2, OBS, "ct_s", " s")
    pab = t2["PABESO"]
    frac = num(pab.get("w_above_min_frac"))
    adapt = (
        f"PABESO's bandwidth w is above w_min in a share {fmt(frac)} of the samples "
        f"(w_max {fmt(num(pab.get('w_max')))} rad/s)"
    )
    if not frac > 0.0:
        return Verdict(
            1,
            UNTESTABLE,
            f"{adapt}: it ran as a fixed-bandwidth ESO, so this test cannot decide its adaptive law; {cts}.",
        )
    p = ct["PABESO"]
    fastest = math.isfinite(p) and all(not math.isfinite(c) or c > p for o, c in ct.items() if o != "PABESO")
    nan_note = (
        f" (n/a: z4 never stays within {CONV_BAND:g} % of the step before it ends)"
        if any(not math.isfinite(c) for c in ct.values())
        else ""
    )
    return Verdict(1, HOLDS if fastest else FAILS, f"{cts}{nan_note}; {adapt}.")


def claim2(t4: Table) -> Verdict:
    """From a controller table (Table 4, or 4-bis): RMSE(xi1) of the controllers that completed."""
    gate = _gate(2, t4, CTL)
    if gate is not None:
        return gate
    done = tuple(c for c in CTL if completed(t4[c]))
    if "DBLF-CFBC" not in done:
        return Verdict(2, FAILS, "DBLF-CFBC diverged.")
    rm = {c: num(t4[c].get("rmse_xi1_m")) for c in done}
    best = min(rm, key=lambda c: rm[c] if math.isfinite(rm[c]) else math.inf)
    div = [c for c in CTL if c not in done]
    tail = f" ({', '.join(div)} diverged)" if div else ""
    return Verdict(
        2,
        HOLDS if best == "DBLF-CFBC" else FAILS,
        f"RMSE(xi1) {_listing(t4, done, 'rmse_xi1_m', ' m')}; lowest: {best}{tail}.",
    )


def claim3(t4: Table) -> Verdict:
    """From a controller table: violations and margins of the barrier controllers."""
    gate = _gate(3, t4, BLF)
    if gate is not None:
        return gate
    if all(completed(t4[c]) and num(t4[c].get("violations")) == 0 for c in BLF):
        return Verdict(
            3, HOLDS, f"no sample with |xi1| >= k(t); min margins {_listing(t4, BLF, 'min_margin_m', ' m')}."
        )
    viol = ", ".join(f"{c} {fmt(t4[c].get('violations'))}{'' if completed(t4[c]) else ' (diverged)'}" for c in BLF)
    return Verdict(3, FAILS, f"violations {viol}.")


def claim4(t4: Table) -> Verdict:
    """From a controller table: the spread of IAE(u) over the four controllers."""
    gate = _gate(4, t4, CTL)
    if gate is not None:
        return gate
    if not all(completed(t4[c]) for c in CTL):
        return Verdict(4, UNTESTABLE, "a closed loop diverged.")
    iu = {c: num(t4[c].get("iae_u")) for c in CTL}
    lo = min(iu.values())
    spread = (max(iu.values()) - lo) / max(lo, 1e-12)
    return Verdict(
        4,
        HOLDS if spread <= EFFORT_SPREAD else FAILS,
        f"IAE(u) spread {100 * spread:.2f} % ({_listing(t4, CTL, 'iae_u', ' A s')}).",
    )


def judge(loop: dict[str, Any]) -> dict[str, list[Verdict]]:
    """Every claim under the paper's step (Tables 2 and 4) and under each force step (2-bis, 4-bis)."""
    out: dict[str, list[Verdict]] = {}
    for case in CASES:
        est, ctl = (
            (loop["table2"], loop["table4"]) if case == "step" else (loop["table2bis"][case], loop["table4bis"][case])
        )
        out[case] = [claim1(est), claim2(ctl), claim3(ctl), claim4(ctl)]
    return out


def survival(a: Status, b: Status) -> str:
    """What the bus does to a verdict: ``a`` bus-free, ``b`` on the bus."""
    if a == b == HOLDS:
        return "survives the bus"
    if a == HOLDS:
        return "lost on the bus"
    if b == HOLDS:
        return "holds on the bus only"
    if OUTSIDE in (a, b):
        return "not scored"
    return "holds in neither"
