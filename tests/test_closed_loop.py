"""Closed loop (MIL, ideal sampling): constraint, accuracy, reproducibility, every pairing."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest

from ecu_emulator.bench.no_bus import run_closed_loop
from ecu_emulator.config import DEFAULT, PRINTED
from ecu_emulator.ecu.mil.controllers import CONTROLLERS
from ecu_emulator.ecu.mil.observers import OBSERVERS
from ecu_emulator.scenario import BUILTIN


@pytest.mark.parametrize("scenario", ["step", "compound"])
def test_default_dblf_cfbc_keeps_the_barrier_and_tracks(scenario: str) -> None:
    r = run_closed_loop(BUILTIN[scenario], DEFAULT)
    m = r.metrics
    assert r.diverged is None
    assert m["violations"] == 0 and m["barrier_clamps"] == 0
    assert m["min_margin_m"] > 0.9 * DEFAULT.controller.k_inf  # far inside k(t) >= k_inf = 8 mm
    # tracking: two orders of magnitude inside the 8 mm barrier, and below the paper's 5.1e-5 m
    assert m["rmse_xi1_m"] < 2e-5 and m["max_abs_xi1_m"] < 1e-4
    # the effort is what the trajectory needs: |u| of a few mA (the paper's std(u) is 3.0e-3 A)
    assert 2e-3 < m["std_u_A"] < 4e-3


def test_printed_set_diverges_as_documented() -> None:
    """Evidence for the default's deviation: omega_n = 50 rad/s leaves the stroke within a second."""
    r = run_closed_loop(dataclasses.replace(BUILTIN["step"], duration=2.0), PRINTED)
    assert r.diverged is not None and "stroke" in r.diverged
    assert r.metrics["sim_s"] < 1.0
    assert r.metrics["violations"] > 0


def test_same_seed_same_trace_other_seed_other_noise() -> None:
    sc = dataclasses.replace(BUILTIN["compound"], duration=1.0)
    a = run_closed_loop(sc, DEFAULT).trace.as_matrix()
    b = run_closed_loop(sc, DEFAULT).trace.as_matrix()
    c = run_closed_loop(dataclasses.replace(sc, seed=1), DEFAULT).trace.as_matrix()
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


@pytest.mark.parametrize(("obs", "ctl"), list(itertools.product(OBSERVERS, CONTROLLERS)))
def test_every_observer_controller_pair_runs(obs: str, ctl: str) -> None:
    r = run_closed_loop(dataclasses.replace(BUILTIN["step"], duration=1.5), DEFAULT, obs, ctl)
    assert r.diverged is None
    assert r.metrics["max_abs_xi1_m"] < 1e-3
    if ctl != "CNISMC":
        assert r.metrics["violations"] == 0


def test_flow_disturbance_does_not_move_PL_out_of_the_deadzone() -> None:
    """docs/reconstruction.md, section 2: a jerk-channel (flow) step is re-balanced by the valve;
    P_L stays inside delta_P, so PABESO never adapts. A force step of 8 kN moves P_L by MPa and does adapt."""
    op = DEFAULT.observer
    flow = run_closed_loop(BUILTIN["step"], DEFAULT).trace
    assert np.max(np.abs(flow.P_L - op.P_nom)) < op.delta_P
    assert np.all(flow.w == op.w_min)
    force = run_closed_loop(BUILTIN["force-step"], DEFAULT).trace
    assert np.max(np.abs(force.P_L - op.P_nom)) > op.delta_P
    assert np.max(force.w) > op.w_min + 1.0
