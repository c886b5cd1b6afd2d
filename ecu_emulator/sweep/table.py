"""The rows of a sweep (``sweep.csv``, ``sweep.json``): per point its parameters, seed, status,
the verdict and the metrics of ``aseha run --json``.

Verdict of a point, first that applies:
- ``error``: the run raised (the record's ``error``); ``diverged``: it stopped early (plant limit,
  non-finite state);
- ``violates``: |xi1| >= k(t) in at least one sample the ECU computed in RUN or DEGRADED;
- ``safe-stated``: no violation, but the ECU went to FAULT (valve safe-stated, no barrier enforced
  for ``fault_s``);
- ``oscillates``: osc_rms_m (the RMS of xi1 in the 130-180 rad/s hydraulic mode) is more than
  ``OSC_FACTOR`` = 3 times that of the bus-free reference run of the same scenario, duration and
  quantization (the definition of ``report/metrics.py``);
- ``holds``: none of these.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ecu_emulator.report.outputs import json_safe
from ecu_emulator.sweep.grid import Point

OSC_FACTOR = 3.0
VERDICTS = ("holds", "oscillates", "safe-stated", "violates", "diverged", "error")
HEAD = ("point_seed", "status", "verdict", "oscillating", "osc_ref_m", "error")


def _num(v: Any) -> float:
    return float(v) if isinstance(v, int | float) and not isinstance(v, bool) else math.nan


def verdict(rec: dict[str, Any], ref: dict[str, Any] | None) -> tuple[str, bool | None, float | None]:
    """(verdict, oscillating or None if unknown, the reference's osc_rms_m) of one record."""
    m = rec.get("metrics", {})
    osc_ref = _num(ref["metrics"].get("osc_rms_m")) if ref is not None and ref.get("status") == "ok" else math.nan
    osc = _num(m.get("osc_rms_m"))
    oscillating: bool | None = None
    if math.isfinite(osc_ref) and rec.get("status") == "ok":
        oscillating = not math.isfinite(osc) or osc > OSC_FACTOR * osc_ref
    ref_out = osc_ref if math.isfinite(osc_ref) else None
    if rec.get("status") == "error":
        return "error", oscillating, ref_out
    if rec.get("status") == "diverged":
        return "diverged", oscillating, ref_out
    if _num(m.get("violations")) > 0:
        return "violates", oscillating, ref_out
    if _num(m.get("fault_s")) > 0:
        return "safe-stated", oscillating, ref_out
    if oscillating:
        return "oscillates", oscillating, ref_out
    return "holds", oscillating, ref_out


def rows(points: Sequence[Point], records: dict[str, dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per point that has a record, in grid order."""
    out: list[dict[str, Any]] = []
    for p in points:
        rec = records.get(p.key)
        if rec is None:
            continue
        v, osc, osc_ref = verdict(rec, records.get(p.reference().key))
        row: dict[str, Any] = {**p.as_dict(), "point_seed": rec["seed"], "status": rec["status"], "verdict": v}
        row.update(oscillating=osc, osc_ref_m=osc_ref, error=rec.get("error"))
        row.update(rec.get("metrics", {}))
        out.append(row)
    return out


def columns(rs: Sequence[dict[str, Any]]) -> list[str]:
    """Every key of the rows, in the order of first appearance."""
    return list(dict.fromkeys(k for r in rs for k in r))


def write_csv(rs: Sequence[dict[str, Any]], path: Path) -> None:
    cols = columns(rs)
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=cols, restval="", lineterminator="\n")
        w.writeheader()
        for r in rs:
            w.writerow({k: ("" if v is None else v) for k, v in json_safe(r).items()})


def write_json(doc: dict[str, Any], path: Path) -> None:
    path.write_text(json.dumps(json_safe(doc), indent=1, sort_keys=False) + "\n")
