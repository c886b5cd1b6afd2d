"""Writing a run to disk: metrics.json, trace.csv and plots."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from ecu_emulator.bench.common import RunResult
from ecu_emulator.report.metrics import Trace


def json_safe(v: Any) -> Any:
    """NaN and infinities become null (JSON has neither)."""
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, dict):
        return {k: json_safe(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [json_safe(x) for x in v]
    return v


def summary(r: RunResult) -> dict[str, Any]:
    out: dict[str, Any] = json_safe(
        {
            "scenario": r.scenario,
            "observer": r.observer,
            "controller": r.controller,
            "params": r.params,
            "backend": r.backend,
            "diverged": r.diverged,
            **r.metrics,
            **r.extra,
        }
    )
    return out


def write_trace(tr: Trace, path: Path) -> None:
    np.savetxt(path, tr.as_matrix(), delimiter=",", header=",".join(Trace.COLUMNS), comments="", fmt="%.10g")


def read_trace(path: Path) -> Trace:
    data = np.genfromtxt(path, delimiter=",", names=True)
    return Trace(**{c: np.asarray(data[c], dtype=float) for c in Trace.COLUMNS})


def write_run(r: RunResult, out: Path) -> dict[str, Path]:
    from ecu_emulator.report.plots import run_overview

    out.mkdir(parents=True, exist_ok=True)
    paths = {"metrics": out / "metrics.json", "trace": out / "trace.csv", "plot": out / "overview.png"}
    paths["metrics"].write_text(json.dumps(summary(r), indent=2) + "\n")
    write_trace(r.trace, paths["trace"])
    run_overview(r.trace, f"{r.controller} + {r.observer}, {r.scenario} ({r.params})", paths["plot"])
    return paths
