"""Back-to-back, open loop: the firmware's observer and controller (SIL) against the float
reference (MIL), each fed the identical quantized inputs recorded from a MIL closed-loop run of
the default set (step, compound, and force-step, where PABESO's bandwidth adapts).

- Observer alone: the same measurements (x_L as the firmware's Q31 word, pressures in Pa) and
  the same applied command (integer nA) every tick; compared: z1..z4, e1, w and the eq. 6 terms.
- Controller alone: the same measurement, reference (Q31/Q29 words) and observer estimate (z in
  its Q formats, e1 in Q31, w in Q23) every tick; compared: u, k, xi1 and the internal signals
  alpha1, alpha1f, alpha1f', v1, alpha2, alpha2f, alpha2f', v2.

(The measured-vs-budget table of each case is printed: ``pytest -rP tests/test_sil_open_loop.py``.)

Every per-signal error must lie within its budget, derived from the Q formats in
tests/sil_budget.py (method in its docstring, contributions in firmware/README.md, section
"SIL-vs-MIL error budget"): the rounding of each operation to its format, the exact quantization
error of each configuration constant, and their propagation through the recursions (l1 norms).
The only tolerance added is the float64 resolution of the MIL itself (``F64``: 8 ulp of the
signal's magnitude), which the budget cannot contain by construction.
"""

from __future__ import annotations

import numpy as np
import pytest
import sil_budget as bud
import sil_support as sup

F64 = 8 * np.finfo(float).eps  # relative resolution of the MIL's own arithmetic


def _check(name: str, pair: np.ndarray, budget: bud.Budget, report: list[str]) -> None:
    err = sup.max_err(pair)
    mag = float(np.max(np.abs(pair[:, 0])))
    allowed = budget.total + F64 * mag
    report.append(f"{name:<10} max |SIL - MIL| {err:10.3g}   budget {budget.total:10.3g}   ({budget.describe()})")
    assert err <= allowed, f"{name}: {err:.3g} > budget {budget.total:.3g} ({budget.describe()})"


@pytest.mark.parametrize(
    ("scenario", "law"),
    [("step", "PABESO"), ("compound", "PABESO"), ("force-step", "PABESO"), ("step", "SESO"), ("step", "VBESO")],
)
def test_observer_within_budget(scenario: str, law: str) -> None:
    rec = sup.record(scenario)
    pair = sup.observer_pair(rec, law)
    ob = bud.observer_budget(rec, pair, law)
    mb = bud.model_budget(rec, bud.ConfigQuant(bud.DEFAULT, law, "DBLF-CFBC"))
    report: list[str] = [f"observer {law}, scenario {scenario} ({rec.n} ticks)"]
    for i in range(4):
        _check(f"z{i + 1}", pair[f"z{i + 1}"], ob.z[i], report)
    _check("e1", pair["e1"], ob.e1, report)
    if law == "SESO":
        # a discontinuous law: w may differ only where |e1| lies within e1's budget (plus the
        # Q31 quantization of eps) of the switching threshold, and it did not here
        eps = bud.DEFAULT.observer.seso_eps
        differ = np.abs(pair["w"][:, 1] - pair["w"][:, 0]) > 0
        near = np.abs(np.abs(pair["e1"][:, 0]) - eps) <= ob.e1.total + 2.0**-31
        assert not np.any(differ & ~near)
        report.append(f"w          differs at {int(differ.sum())} ticks (all at the switching threshold)")
    else:
        _check("w", pair["w"], ob.w, report)
    _check("alpha_h", pair["alpha_h"], mb.alpha_h, report)
    _check("beta_h", pair["beta_h"], mb.beta_h, report)
    _check("d_phy", pair["d_phy"], mb.d_phy, report)
    _check("gamma_pos", pair["gamma_pos"], mb.gamma, report)
    _check("gamma_neg", pair["gamma_neg"], mb.gamma, report)
    print("\n  " + "\n  ".join(report))  # shown on failure, or with pytest -s / -rP


@pytest.mark.parametrize(
    ("scenario", "controller"),
    [
        ("step", "DBLF-CFBC"),
        ("compound", "DBLF-CFBC"),
        ("force-step", "DBLF-CFBC"),
        ("step", "FBLF"),
        ("step", "ABLF"),
    ],
)
def test_controller_within_budget(scenario: str, controller: str) -> None:
    rec = sup.record(scenario)
    pair = sup.controller_pair(rec, controller)
    cb = bud.controller_budget(rec, pair, controller)
    report: list[str] = [f"controller {controller}, scenario {scenario} ({rec.n} ticks)"]
    for name in sup.CTL_SIGNALS:
        _check(name, pair[name], cb.signals[name], report)
    # the command itself: within a few nA of the reference, far below 1 nA x 1000
    assert sup.max_err(pair["u"]) < 1e-7
    print("\n  " + "\n  ".join(report))  # shown on failure, or with pytest -s / -rP


def test_budgets_are_not_vacuous() -> None:
    """A budget that admits anything proves nothing: each one must be far below the signal's own
    magnitude, so that a wrong Q shift (an error of 50 % or more) cannot pass."""
    rec = sup.record("step")
    pair = sup.observer_pair(rec, "PABESO")
    ob = bud.observer_budget(rec, pair, "PABESO")
    for i in range(4):
        mag = float(np.max(np.abs(pair[f"z{i + 1}"][:, 0])))
        assert ob.z[i].total < 1e-3 * mag
    cpair = sup.controller_pair(rec, "DBLF-CFBC")
    cb = bud.controller_budget(rec, cpair, "DBLF-CFBC")
    for name in ("u", "alpha1", "alpha2", "alpha1f", "alpha2f"):
        mag = float(np.max(np.abs(cpair[name][:, 0])))
        assert cb.signals[name].total < 1e-3 * mag, name


@pytest.mark.parametrize("L_us", [300, 2000, 4400])
def test_delayed_task_back_to_back(L_us: int) -> None:
    """The whole delay-aware task, SIL against MIL, on the same recorded releases (sil_delay.py):
    echoed actuation delays of L + 100..400 us (horizons 0.4 .. 4.8 ms; d0 while no measured
    command is in the history: at the start and late in the burst), bridged slots and a
    burst that goes DEGRADED -> FAULT -> RUN (restart). Modes and horizons are integer logic on
    identical inputs: identical. PABESO's z, the fast estimator's state, xi1 and u lie within
    the budgets of sil_budget.task_budget (derivation in its docstring and firmware/README.md);
    in FAULT both command exactly u_safe."""
    import sil_delay as sd

    sup.firmware()
    b = sd.run_both(sd.record_delayed(L_us))
    tb = bud.task_budget(b)
    mode, hor = b.mode[:, 0], b.horizon[:, 0]
    # the recording exercises what it must
    assert {1, 2, 3} <= set(np.unique(mode).tolist())
    assert any(mode[i - 1] == 3 and mode[i] == 1 for i in range(1, len(mode)))  # recovery
    # the echoed delay, or d0 where no measured command is left in the ring (start, long burst)
    measured = (L_us + 100 <= hor) & (hor <= L_us + 400)
    assert np.all(measured | (hor == sup.DEFAULT.ecu.d0_us)) and measured.mean() > 0.9
    # integer logic: identical
    assert np.array_equal(b.mode[:, 0], b.mode[:, 1])
    assert np.array_equal(b.horizon[:, 0], b.horizon[:, 1])
    fault = mode == 3
    assert np.all(b.u[fault] == sup.DEFAULT.ecu.u_safe)
    ran = ~np.isnan(b.ctl["u"])
    assert np.array_equal(ran, ~fault)
    report: list[str] = [f"delay-aware task, {b.run.name} ({len(mode)} releases, horizons {hor.min()}..{hor.max()} us)"]
    for i in range(4):
        _check(f"z{i + 1}", b.z[:, i], tb.z[i], report)
    for i, name in enumerate(("x_fast", "v_fast", "a_fast")):
        _check(name, b.xf[:, i], tb.xf[i], report)
    _check("xi1", b.xi1[ran], tb.xi1, report)
    _check("u", b.u[ran], tb.u, report)
    # not vacuous: far below the signals' own magnitudes
    for i in range(4):
        assert tb.z[i].total < 1e-3 * float(np.max(np.abs(b.z[:, i, 0])))
    assert tb.xi1.total < 1e-3 * float(np.max(np.abs(b.xi1[ran, 0])))
    assert tb.u.total < 0.02 * float(np.max(np.abs(b.u[ran, 0])))
    print("\n  " + "\n  ".join(report))
