"""``aseha paper``: the claims judged from table values (on synthetic tables, flipping each input),
the companion force-step tables and the bus tables (structure and physical sanity, on runs
shortened with ``duration_scale``), the summary's numbers, and the options' errors."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ecu_emulator.bench.no_bus import run_closed_loop
from ecu_emulator.cli import main
from ecu_emulator.config import DEFAULT
from ecu_emulator.report import metrics
from ecu_emulator.report.paper import PaperOptionError, check_options, reproduce, scaled
from ecu_emulator.report.paper_claims import (
    CASES,
    FAILS,
    HOLDS,
    OUTSIDE,
    UNTESTABLE,
    claim1,
    claim2,
    claim3,
    claim4,
    judge,
    survival,
)
from ecu_emulator.report.paper_tables import BIS_KEYS, CTL, FORCE_CASES, OBS, TABLE_KEYS
from ecu_emulator.scenario import BUILTIN
from plant_sim.third_order import ThirdOrderModel

SCALE = 0.15  # 0.9 s step runs, the force from 0.15 s to 0.75 s


def _cell(**kw: Any) -> dict[str, Any]:
    base: dict[str, Any] = {
        "rmse_xi1_m": 1e-5,
        "violations": 0,
        "min_margin_m": 5e-3,
        "iae_u": 14.0,
        "ct_s": math.nan,
        "w_max": 20.0,
        "w_above_min_frac": 0.5,
        "min_pressure_Pa": 8e5,
        "diverged": None,
    }
    return {**base, **kw}


def _obs(**per: dict[str, Any]) -> dict[str, dict[str, Any]]:
    return {o: _cell(**per.get(o, {})) for o in OBS}


def _ctl(**per: dict[str, Any]) -> dict[str, dict[str, Any]]:
    return {c: _cell(**per.get(c.replace("-", "_"), {})) for c in CTL}


# ---- verdicts from values -------------------------------------------------------------------------


def test_claim1_flips_with_the_convergence_times_and_needs_an_adapting_pabeso() -> None:
    fast = _obs(PABESO={"ct_s": 0.1}, SESO={"ct_s": 0.3})
    assert claim1(fast).status == HOLDS
    assert claim1(_obs(PABESO={"ct_s": 0.3}, SESO={"ct_s": 0.1})).status == FAILS
    assert claim1(_obs(PABESO={"ct_s": math.nan}, SESO={"ct_s": 0.1})).status == FAILS
    # the only one that converges is the fastest; JSON's null is NaN
    assert claim1(_obs(PABESO={"ct_s": 0.5}, SESO={"ct_s": None})).status == HOLDS
    # a bandwidth that never left w_min cannot test the adaptive law
    assert claim1(_obs(PABESO={"ct_s": 0.1, "w_above_min_frac": 0.0})).status == UNTESTABLE
    assert claim1(_obs(PABESO={"ct_s": 0.1, "diverged": "stroke"})).status == UNTESTABLE
    assert claim1(_obs(VBESO={"min_pressure_Pa": -1.0}, PABESO={"ct_s": 0.1})).status == OUTSIDE


def test_claim2_flips_with_the_tracking_errors() -> None:
    assert claim2(_ctl(DBLF_CFBC={"rmse_xi1_m": 5e-6})).status == HOLDS
    v = claim2(_ctl(DBLF_CFBC={"rmse_xi1_m": 5e-6}, CNISMC={"rmse_xi1_m": 4e-6}))
    assert v.status == FAILS and "lowest: CNISMC" in v.evidence
    # a controller that diverged does not compete; DBLF-CFBC diverging fails the claim
    assert claim2(_ctl(DBLF_CFBC={"rmse_xi1_m": 5e-6}, CNISMC={"rmse_xi1_m": 1e-9, "diverged": "x"})).status == HOLDS
    assert claim2(_ctl(DBLF_CFBC={"rmse_xi1_m": 5e-6, "diverged": "x"})).status == FAILS
    assert claim2(_ctl(DBLF_CFBC={"rmse_xi1_m": 5e-6}, FBLF={"min_pressure_Pa": -2e5})).status == OUTSIDE


def test_claim3_flips_with_one_violation_and_ignores_cnismc() -> None:
    assert claim3(_ctl()).status == HOLDS
    assert claim3(_ctl(ABLF={"violations": 1})).status == FAILS
    assert claim3(_ctl(CNISMC={"violations": 7})).status == HOLDS  # no barrier: not part of the claim
    assert claim3(_ctl(CNISMC={"min_pressure_Pa": -1.0})).status == HOLDS
    assert claim3(_ctl(DBLF_CFBC={"min_pressure_Pa": -1.0})).status == OUTSIDE


def test_claim4_flips_at_a_five_percent_spread_of_the_effort() -> None:
    assert claim4(_ctl(FBLF={"iae_u": 14.0 * 1.049})).status == HOLDS
    assert claim4(_ctl(FBLF={"iae_u": 14.0 * 1.051})).status == FAILS
    assert claim4(_ctl(FBLF={"diverged": "x"})).status == UNTESTABLE


def test_what_the_bus_does_to_a_verdict() -> None:
    assert survival(HOLDS, HOLDS) == "survives the bus"
    assert survival(HOLDS, FAILS) == "lost on the bus"
    assert survival(FAILS, HOLDS) == "holds on the bus only"
    assert survival(OUTSIDE, OUTSIDE) == "not scored"
    assert survival(FAILS, UNTESTABLE) == "holds in neither"


# ---- metrics of the force step ----------------------------------------------------------------------


def _trace(n: int, **cols: np.ndarray) -> metrics.Trace:
    return metrics.Trace(**{c: cols.get(c, np.zeros(n)) for c in metrics.Trace.COLUMNS})


def test_force_step_metrics_judge_z4_against_the_true_d_ext() -> None:
    T, n = 1e-3, 3000
    t = np.arange(n) * T
    d = np.where((t >= 1.0) & (t < 2.5), -40.0, 0.0)
    z4 = np.where(t >= 1.4, d, 0.0) + np.where((t >= 1.6) & (t < 1.7), -10.0, 0.0)  # 25 % beyond, then exact
    tr = _trace(n, t=t, z4=z4, d_ext=d)
    m = metrics.step_metrics(tr, T, (1.0, 2.5, -40.0), target="d_ext")
    assert m["ct_s"] == pytest.approx(0.7, abs=1.5 * T)  # settled from the sample after the overshoot
    assert m["os_pct"] == pytest.approx(25.0)


def test_the_bandwidth_share_ignores_the_firmware_rounding_of_w() -> None:
    n = 100
    tr = _trace(n, w=np.full(n, 15.0 + 2.4e-7))
    assert metrics.bandwidth_metrics(tr, 15.0)["w_above_min_frac"] == 0.0
    tr.w[::4] = 15.5
    assert metrics.bandwidth_metrics(tr, 15.0) == {"w_max": 15.5, "w_above_min_frac": 0.25}


def test_a_force_step_is_a_jerk_channel_step_of_minus_cl_f_over_m() -> None:
    """Along the +-5 cm trajectory cl(x) = cl0 (A_p/V_p + A_r/V_r) rises from its mid-stroke value
    by at most (A_p/V_p + A_r/V_r at 5 cm) / (at 0) - 1 = 8 %: the true d_ext stays within that of D."""
    sc = scaled(BUILTIN["force+5kN"], 0.5)
    t_on, t_off, d_step = sc.force_step_window() or (0.0, 0.0, 0.0)
    p = sc.plant
    assert d_step == pytest.approx(-ThirdOrderModel(p).cl(0.0) * 5000.0 / p.m_L)
    tr = run_closed_loop(sc, DEFAULT, backend="sil").trace
    inner = (tr.t > t_on + 0.05) & (tr.t < t_off - 0.05)  # away from the impulse at each edge
    ratio = tr.d_ext[inner] / d_step
    hi = ThirdOrderModel(p).cl(0.05) / ThirdOrderModel(p).cl(0.0)
    assert ratio.min() > 0.99 and ratio.max() < hi + 0.01


# ---- the report, bus-free and on the bus --------------------------------------------------------------


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict[str, Any], str]:
    out = tmp_path_factory.mktemp("paper")
    reproduce(DEFAULT, out, progress=False, bus="virtual", duration_scale=SCALE, figures=False)
    return json.loads((out / "tables.json").read_text()), (out / "report.md").read_text()


def test_every_table_of_both_loops_has_its_cells_and_metrics(report: tuple[dict[str, Any], str]) -> None:
    doc, _ = report
    assert doc["backend"] == "sil" and doc["duration_scale"] == SCALE
    assert set(doc["loops"]) == {"none", "virtual"}
    for loop in doc["loops"].values():
        for tab, cols in (("table2", OBS), ("table3", OBS), ("table4", CTL)):
            assert set(loop[tab]) == set(cols)
            assert all(k in loop[tab][c] for c in cols for k in TABLE_KEYS[tab])
        for tab, cols in (("table2bis", OBS), ("table4bis", CTL)):
            assert set(loop[tab]) == set(FORCE_CASES)
            assert all(k in loop[tab][f][c] for f in FORCE_CASES for c in cols for k in BIS_KEYS[tab])
        # the backend each run used: the firmware, except CNISMC which has none
        assert {c: loop["table4"][c]["backend"] for c in CTL} == {c: "mil" if c == "CNISMC" else "sil" for c in CTL}
    # the bus cells carry the bus's own figures
    assert doc["loops"]["virtual"]["table4"]["DBLF-CFBC"]["bus_load_pct"] > 0.0


def _cells(loop: dict[str, Any]) -> list[dict[str, Any]]:
    out = [c for tab in ("table2", "table3", "table4") for c in loop[tab].values()]
    return out + [c for tab in ("table2bis", "table4bis") for f in FORCE_CASES for c in loop[tab][f].values()]


def test_no_barrier_violation_in_any_run_inside_the_model(report: tuple[dict[str, Any], str]) -> None:
    doc, _ = report
    for loop in doc["loops"].values():
        for c in _cells(loop):
            assert (c["outside_validity"] is not None) == (c["min_pressure_Pa"] < 0.0)
            if c["outside_validity"] is None:
                assert c["diverged"] is None and c["violations"] == 0
                assert c["min_margin_m"] is None or c["min_margin_m"] > 0.0  # None: CNISMC, no barrier


def test_pabeso_adapts_under_a_5_kn_step_and_not_under_the_jerk_step(report: tuple[dict[str, Any], str]) -> None:
    """A jerk-channel disturbance leaves P_L inside PABESO's deadzone (w stays at w_min); +-5 kN on
    the sprung mass moves P_L by ~0.9 MPa plus the transient at the edges, out of it."""
    doc, _ = report
    w_min = DEFAULT.observer.w_min
    none = doc["loops"]["none"]
    assert none["table2"]["PABESO"]["w_above_min_frac"] == 0.0
    for f in ("force+5kN", "force-5kN"):
        pab = none["table2bis"][f]["PABESO"]
        assert pab["outside_validity"] is None
        assert pab["w_max"] > w_min + 1.0 and pab["w_above_min_frac"] > 0.0


def test_the_written_verdicts_are_those_of_the_written_tables(report: tuple[dict[str, Any], str]) -> None:
    doc, rep = report
    for lp, loop in doc["loops"].items():
        again = judge(loop)
        assert [v.to_dict() for case in CASES for v in again[case]] == [
            v for case in CASES for v in doc["verdicts"][lp][case]
        ]
        for case in CASES:
            for v in again[case]:
                assert v.line() in rep
    # a case where a compared run left the model is not scored
    for lp, loop in doc["loops"].items():
        for f in FORCE_CASES:
            if any(c["outside_validity"] for c in loop["table4bis"][f].values()):
                assert doc["verdicts"][lp][f][1]["status"] == OUTSIDE


def test_the_report_opens_with_a_summary_whose_numbers_are_in_the_tables(report: tuple[dict[str, Any], str]) -> None:
    doc, rep = report
    lines = rep.splitlines()
    assert lines[0].startswith("# ") and lines[2] == doc["summary"]
    body = "\n".join(lines[3:]).split("## Figures")[0]  # the claims and the tables
    numbers = re.findall(r"[-+]?\d+(?:\.\d+)?(?:e[-+]\d+)?", doc["summary"])
    assert len(numbers) > 10
    for x in numbers:
        assert x in body, x
    for f in ("+5 kN", "-5 kN", "-15 kN"):
        assert f"Table 2-bis - estimation, {f} force step" in rep and f"Table 4-bis - control, {f} force step" in rep
    assert "backend **sil**" in rep and "Which claims survive the bus" in rep


# ---- options --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "args, named",
    [
        (["--bus", "socketcan"], "--bus"),
        (["--backend", "hil"], "--backend"),
        (["--duration-scale", "0"], "--duration-scale"),
        (["--duration-scale", "1.5"], "--duration-scale"),
    ],
)
def test_a_bad_option_is_one_line_and_exit_2(
    tmp_path: Path, args: list[str], named: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["paper", "--out", str(tmp_path / "p"), "--quiet", *args]) == 2
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(err) == 1 and err[0].startswith("aseha: error: ") and named in err[0], err
    assert not (tmp_path / "p").exists()  # nothing ran


def test_check_options_accepts_the_documented_values() -> None:
    assert check_options("VIRTUAL", "mil", 0.5) == ("virtual", "mil")
    with pytest.raises(PaperOptionError):
        check_options("none", "sil", -1.0)
