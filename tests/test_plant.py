"""Plant (eqs. 1-5) and its third-order form (eq. 6)."""

from __future__ import annotations

import dataclasses
import functools
import math
import operator
import struct
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ecu_emulator.bench.no_bus import run_closed_loop
from ecu_emulator.config import DEFAULT
from ecu_emulator.scenario import BUILTIN
from plant_sim.disturbance import Disturbances, Noise, Sine, Step, Sum, paper_compound, paper_step
from plant_sim.params import PlantParams
from plant_sim.plant import Plant, equilibrium_state
from plant_sim.sensors import Sensors, SensorSpec, SensorSuite
from plant_sim.third_order import ThirdOrderModel

P = PlantParams()

states = st.tuples(
    st.floats(-0.05, 0.05),  # x
    st.floats(-0.3, 0.3),  # v
    st.floats(0.5e6, 17e6),  # P_p
    st.floats(0.2e6, 17e6),  # P_r
    st.floats(-0.02, 0.02),  # u
)


def _eq6_residual(plant: Plant, s: list[float], u: float, t: float = 0.0) -> float:
    model = ThirdOrderModel(plant.p.with_(leakage="remark2"))
    acc, jerk = plant.jerk(t, s, u)
    m = model.terms(s[0], s[2], s[3])
    return jerk - (m.alpha_h * s[1] + m.beta_h * acc + m.gamma(u) * u + m.d_phy)


def test_table1_derived_constants() -> None:
    assert P.k_t == pytest.approx(0.7 * 0.0112 * math.sqrt(2 / 860), rel=1e-12)
    assert P.k_t == pytest.approx(3.78e-4, rel=1e-3)
    m = ThirdOrderModel(P).terms(0.0, 2.8e6, 0.8e6)
    assert m.alpha_h == pytest.approx(-1.79e4, rel=5e-3)  # docs/reconstruction.md, section 1
    # hydraulic natural frequency sqrt(-alpha_h) over the stroke: 126-151 rad/s
    wn = [math.sqrt(-ThirdOrderModel(P).terms(x, 2.8e6, 0.8e6).alpha_h) for x in (-0.05, 0.0, 0.05)]
    assert min(wn) > 120 and max(wn) < 155


@settings(max_examples=300, deadline=None)
@given(states)
def test_eq6_holds_against_plant_derivatives(sv: tuple[float, float, float, float, float]) -> None:
    x, v, Pp, Pr, u = sv
    s = [x, v, Pp, Pr, 0.0]
    r = _eq6_residual(Plant(P), s, u)
    # exact up to rounding: the terms are of order beta_e/m * A/V * k_q u sqrt(P) ~ 1e4 m/s^3
    assert abs(r) < 1e-6 * (1.0 + abs(ThirdOrderModel(P).terms(x, Pp, Pr).alpha_h * v))


@settings(max_examples=100, deadline=None)
@given(states, st.floats(-50.0, 50.0))
def test_jerk_disturbance_enters_eq6_exactly(sv: tuple[float, float, float, float, float], d: float) -> None:
    x, v, Pp, Pr, u = sv
    plant = Plant(P, Disturbances(jerk=Step(d)))
    assert _eq6_residual(plant, [x, v, Pp, Pr, 0.0], u) == pytest.approx(d, abs=1e-6 * (1 + abs(v) * 2e4))


def test_force_disturbance_residual_is_minus_cl_F_over_m() -> None:
    F = 3000.0
    plant = Plant(P, Disturbances(force=Step(F)))
    s = [0.01, 0.1, 3e6, 1e6, 0.0]
    cl = ThirdOrderModel(P).cl(0.01)
    assert _eq6_residual(plant, s, 0.002) == pytest.approx(-cl * F / P.m_L, rel=1e-6)


def test_physical_leakage_breaks_remark2_by_tens_to_hundreds_of_m_s3() -> None:
    """docs/reconstruction.md, section 1: with the physical leakage the Remark-2 error alone is 58-410 m/s^3."""
    plant = Plant(P.with_(leakage="physical"))
    errs = []
    for x in np.linspace(-0.05, 0.05, 5):
        s = equilibrium_state(P, float(x), 0.0)
        errs.append(abs(_eq6_residual(plant, s, s[4])))
    assert min(errs) > 40.0 and max(errs) < 500.0
    assert max(errs) > 10 * 10.0  # far above the paper's 10 m/s^3 test disturbance


def test_valve_flow_direction_and_zero_drop() -> None:
    plant = Plant(P)
    s = [0.0, 0.0, 5e6, 2e6, 0.0]
    d = plant.derivatives(0.0, s, 0.01)
    assert d.Q_p == pytest.approx(P.k_q * 0.01 * math.sqrt(P.P_s - 5e6))
    assert d.Q_r == pytest.approx(P.k_q * 0.01 * math.sqrt(2e6 - P.P_0))
    d = plant.derivatives(0.0, s, -0.01)
    assert d.Q_p == pytest.approx(-P.k_q * 0.01 * math.sqrt(5e6 - P.P_0))
    assert d.Q_r == pytest.approx(-P.k_q * 0.01 * math.sqrt(P.P_s - 2e6))
    # at zero pressure drop the flow is zero and finite, and it reverses past it (no NaN)
    for Pp in (P.P_s, P.P_s + 1e5):
        d = plant.derivatives(0.0, [0.0, 0.0, Pp, 2e6, 0.0], 0.01)
        assert math.isfinite(d.Q_p) and d.Q_p <= 0.0


def test_equilibrium_is_a_fixed_point() -> None:
    v = 0.05 * math.pi
    s = equilibrium_state(P, 0.0, v)
    dx, dv, dPp, dPr, _ = Plant(P).rhs(0.0, s, s[4])
    assert dx == v and abs(dv) < 1e-9 and abs(dPp) < 1e-3 and abs(dPr) < 1e-3
    assert s[2] == pytest.approx(2.82e6, rel=5e-3)  # the paper's P_nom is this start pressure
    assert 1e-3 < s[4] < 1e-2  # a few mA


def test_current_saturation_and_spool_lag() -> None:
    sat = Plant(P.with_(u_max=0.005))
    s = [0.0, 0.0, 5e6, 2e6, 0.0]
    assert sat.derivatives(0.0, s, 0.02).Q_p == pytest.approx(Plant(P).derivatives(0.0, s, 0.005).Q_p)
    lag = Plant(P.with_(tau_sv=0.005))
    lag.set_state([*equilibrium_state(P, 0.0, 0.0)[:4], 0.0])
    lag.advance(0.001, 0.005, 50)  # one time constant
    assert lag.s[4] == pytest.approx(0.001 * (1 - math.exp(-1.0)), rel=1e-6)


def test_unknown_plant_parameter_is_named() -> None:
    with pytest.raises(TypeError, match="bogus"):
        P.with_(bogus=1.0)
    with pytest.raises(ValueError, match="leakage"):
        Plant(P.with_(leakage="nonsense"))


def test_rk4_is_fourth_order_open_loop() -> None:
    """Open loop with a constant current: halving the step divides the error by ~16."""

    def final(n: int) -> np.ndarray:
        pl = Plant(P)
        pl.set_state(equilibrium_state(P, 0.0, 0.0))
        for _ in range(50):
            pl.advance(0.003, 2e-3, n)
        return np.array(pl.s[:4])

    ref = final(64)
    errs = [np.max(np.abs((final(n) - ref) / np.maximum(np.abs(ref), 1e-3))) for n in (1, 2, 4)]
    assert errs[0] / errs[1] > 10 and errs[1] / errs[2] > 10


def test_closed_loop_metrics_converge_as_plant_step_shrinks() -> None:
    sc = dataclasses.replace(BUILTIN["step"], duration=2.0)
    vals = []
    for sub in (1, 2, 4, 8):
        m = run_closed_loop(dataclasses.replace(sc, plant_substeps=sub), DEFAULT).metrics
        vals.append(np.array([m["rmse_xi1_m"], m["max_abs_xi1_m"], m["rmse_e1_m"], m["std_u_A"]]))
    diffs = [np.max(np.abs(vals[i] - vals[-1]) / np.abs(vals[-1])) for i in range(3)]
    assert diffs[0] > diffs[1] > diffs[2]
    assert diffs[1] < 1e-3  # the default (2 substeps, 0.5 ms) is within 0.1 % of 0.125 ms


def test_disturbance_profiles() -> None:
    st_ = paper_step()
    assert (st_.value(0.999), st_.value(1.0), st_.value(4.999), st_.value(5.0)) == (0.0, 10.0, 10.0, 0.0)
    s = Sine(3.0, 0.2)
    h = 1e-6
    assert s.rate(1.3) == pytest.approx((s.value(1.3 + h) - s.value(1.3 - h)) / (2 * h), rel=1e-6)
    c1, c2 = paper_compound(seed=4), paper_compound(seed=4)
    ts = np.linspace(0, 5, 777)
    assert [c1.value(t) for t in ts] == [c2.value(t) for t in ts]
    n = Noise(0.1, seed=1, hold=1e-3, duration=20.0)
    vals = np.array([n.value(k * 1e-3 + 5e-4) for k in range(20000)])
    assert vals.std() == pytest.approx(0.1, rel=0.05) and abs(vals.mean()) < 0.01
    assert n.value(0.0002) == n.value(0.0009)  # held over one period


@dataclasses.dataclass(frozen=True)
class _Const:
    v: float

    def value(self, t: float) -> float:
        return self.v

    def rate(self, t: float) -> float:
        return -self.v


_SUMMANDS = st.lists(
    st.one_of(st.floats(allow_nan=False), st.sampled_from([0.0, -0.0]), st.floats(-1e-300, 1e-300)), max_size=8
)


@settings(max_examples=300, deadline=None)
@given(_SUMMANDS)
def test_sum_adds_its_parts_in_order_as_sum_did(vs: list[float]) -> None:
    """Sum's explicit loop from +0.0 gives the doubles of adding in order from the int 0 (what
    ``sum()`` does on Python 3.11; 3.12's compensates), -0.0 parts and signed results included."""
    prof = Sum(tuple(_Const(v) for v in vs))
    ref = functools.reduce(operator.add, vs, 0)
    neg = functools.reduce(operator.add, [-v for v in vs], 0)
    assert struct.pack("<d", prof.value(0.0)) == struct.pack("<d", ref)
    assert struct.pack("<d", prof.rate(0.0)) == struct.pack("<d", neg)
    if sys.version_info < (3, 12):
        assert struct.pack("<d", prof.value(0.0)) == struct.pack("<d", sum(v for v in vs))


def test_sensor_quantization_and_noise() -> None:
    q = 1e-6
    sn = Sensors(SensorSuite(SensorSpec(q, 0.0), SensorSpec(1000.0, 0.0)))
    xs = np.random.default_rng(0).uniform(-0.05, 0.05, 2000)
    err = np.array([sn.sample(float(x), 3e6, 1e6).x_L - x for x in xs])
    assert np.max(np.abs(err)) <= q / 2 + 1e-15
    assert err.std() == pytest.approx(q / math.sqrt(12), rel=0.1)
    noisy = Sensors(SensorSuite(SensorSpec(0.0, 2e-6), SensorSpec()), seed=3)
    e = np.array([noisy.sample(0.0, 0.0, 0.0).x_L for _ in range(4000)])
    assert e.std() == pytest.approx(2e-6, rel=0.05)
