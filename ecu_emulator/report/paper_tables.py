"""The tables of ``aseha paper``: the paper's printed values, which metric each table shows, one
table cell from a run (metrics from ``report.metrics`` only) and whether that run stayed inside the
plant model's validity.

A loop's tables (one dict per loop, ``none`` = ideal sampling, ``virtual`` = over the CAN bus)::

    table2, table3:  {observer: cell}          with DBLF-CFBC; jerk step / compound disturbance
    table4:          {controller: cell}        with PABESO; jerk step
    table2bis:       {case: {observer: cell}}  as Table 2, under each force step (scenario.COMPANION_FORCE_STEPS)
    table4bis:       {case: {controller: cell}} as Table 4, under each force step
"""

from __future__ import annotations

import math
from typing import Any

from ecu_emulator.bench.common import RunResult
from ecu_emulator.report import metrics as metrics_mod
from ecu_emulator.scenario import COMPANION_FORCE_STEPS

OBS = ("SESO", "VBESO", "PABESO")
CTL = ("CNISMC", "FBLF", "ABLF", "DBLF-CFBC")
FORCE_CASES = tuple(COMPANION_FORCE_STEPS)
LOOPS = ("none", "virtual")
LOOP_NAMES = {"none": "bus-free", "virtual": "bus"}

Cell = dict[str, Any]
Table = dict[str, Cell]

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

# Table 4's IAE columns fit plain sums over the 1 kHz samples: those cells are compared with our
# ``*_samples`` metric of the same name (in Table 4 and in Table 4-bis).
PAPER_AS_SUMS = {"iae_xi1": "iae_xi1_samples", "iae_u": "iae_u_samples"}

TABLE_KEYS = {
    "table2": ("pe_m", "ct_s", "os_pct", "iae_e4"),
    "table3": ("rmse_e1_m", "max_e1_m", "rmse_e4", "max_e4"),
    "table4": ("rmse_xi1_m", "iae_xi1", "std_u_A", "iae_u"),
}
# the companion tables show the original's metrics, and the observer's also the errors a force step moves
BIS_KEYS = {
    "table2bis": (*TABLE_KEYS["table2"], "rmse_e4", "rmse_xi1_m"),
    "table4bis": TABLE_KEYS["table4"],
}
# rows under every table: the constraint, the oscillation at the hydraulic mode, the observer's
# bandwidth (PABESO's adaptation), the validity
CHECK_ROWS = (
    "violations",
    "min_margin_m",
    "max_abs_xi1_m",
    "hf_frac",
    "w_max",
    "w_above_min_frac",
    "min_pressure_Pa",
)
BUS_ROWS = ("degraded_s", "fault_s")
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
    "osc_rms_m",
    "min_pressure_Pa",
    "degraded_s",
    "fault_s",
    "w_max",
    "w_above_min_frac",
)


def case_label(case: str) -> str:
    """'the paper's jerk step' or the force step's amplitude, e.g. '+5 kN'."""
    if case == "step":
        return "the paper's jerk step"
    return f"{COMPANION_FORCE_STEPS[case] / 1000.0:+g} kN"


def case_slug(case: str) -> str:
    """A file-name-safe form of a force case, e.g. 'force_plus5kN'."""
    f = COMPANION_FORCE_STEPS[case]
    return f"force_{'plus' if f > 0 else 'minus'}{abs(f) / 1000.0:g}kN"


def num(v: Any) -> float:
    """A table value as a float: None (NaN once written to JSON) and missing values are NaN."""
    return math.nan if v is None else float(v)


def outside_validity(c: Cell) -> str | None:
    """Why the run of cell ``c`` left the plant model's validity, or None: a chamber pressure
    (the plant's true one, ``min_pressure_Pa``) below zero, the tank pressure P_0, where the oil
    cavitates and eqs. 2-3 with a constant bulk modulus no longer describe it."""
    p = num(c.get("min_pressure_Pa"))
    if p < 0.0:
        return f"a chamber pressure falls to {p:.3g} Pa, below zero (cavitation)"
    return None


def cell(r: RunResult, keys: tuple[str, ...], w_min: float) -> Cell:
    """One table cell: ``keys`` and the common figures of run ``r``; ``iae_xi1``/``iae_u`` in the
    paper's convention under ``<key>_paper_convention``; its backend, divergence and validity."""
    m = {**r.metrics, **metrics_mod.bandwidth_metrics(r.trace, w_min)}
    d: Cell = {k: m.get(k, math.nan) for k in (*keys, *COMMON)}
    for key, ours in PAPER_AS_SUMS.items():
        if key in keys:
            d[key + "_paper_convention"] = m[ours]
    d["diverged"] = r.diverged
    d["backend"] = r.backend
    d["outside_validity"] = outside_validity(d)
    if r.extra:
        d["bus_load_pct"] = r.extra.get("bus_load_pct", math.nan)
        d["actuation_delay_us_median"] = r.extra.get("delay_us", {}).get("actuation", {}).get("median", math.nan)
    return d


def shown(c: Cell, key: str) -> Any:
    """The value a table shows for ``key``: the paper's convention where it has one."""
    return c.get(key + "_paper_convention", c.get(key, math.nan))


def valid(c: Cell) -> bool:
    return outside_validity(c) is None


def completed(c: Cell) -> bool:
    return c.get("diverged") is None
