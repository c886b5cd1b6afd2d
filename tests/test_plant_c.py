"""``CPlant`` (RK4 in firmware/host/bench_plant.c) gives plant_sim's doubles bit for bit: after
every advance the state, the time and the start rate are the same 64-bit patterns as Plant's, for
every built-in scenario's disturbances (none, jerk step, force step, compound: sine + noise + step),
both leakage forms, with and without the spool lag, for random commands (inside and beyond the
current limit), period lengths and substep counts; and a piston leaving its stroke raises the
same PlantLimitError.

The disturbance profiles in C (``bench_profile_value``) give Profile.value's doubles at random
times, at and around step edges and noise hold boundaries, at negative times, beyond the noise's
samples, at infinities and NaN, for each kind and for random Sum trees, and refuse where Python
raises; CPlant with random trees evaluated in C equals Plant; a profile of another type (a
subclass included) is evaluated in Python and equals Plant too. The trace's true d_ext with the
nominal model's terms in C (``make_true_d_ext``) gives common.true_d_ext's doubles, for the
bench's model and random ones. The C itself runs under the sanitizers
(firmware/tests/host_bench_plant.c)."""

from __future__ import annotations

import dataclasses
import functools
import math
import re
import struct
from pathlib import Path

import numpy as np
import pytest
from conftest import host_firmware, run_sanitized_c
from hypothesis import given, settings
from hypothesis import strategies as st

from ecu_emulator.bench.common import initial_state, true_d_ext
from ecu_emulator.bench.plant_c import CPlant, compile_profile, make_true_d_ext
from ecu_emulator.ecu.sil.ffi import Firmware
from ecu_emulator.scenario import BUILTIN
from plant_sim.disturbance import Disturbances, Noise, Profile, Sine, Step, Sum, Zero, paper_step
from plant_sim.params import PlantParams
from plant_sim.plant import Plant, PlantLimitError
from plant_sim.third_order import ThirdOrderModel


@pytest.fixture(scope="module")
def fw() -> Firmware:
    return host_firmware()


def bits(v: list[float] | tuple[float, ...]) -> bytes:
    return struct.pack(f"<{len(v)}d", *v)


STEPS = st.lists(
    st.tuples(
        st.one_of(st.floats(-0.2, 0.2), st.floats(-8.0, 8.0)),  # command, A (u_max is 2.5 A)
        st.one_of(st.sampled_from([1e-3, 4.7e-4, 5.3e-4, 1e-2]), st.floats(1e-6, 3e-3)),  # period, s
        st.integers(1, 4),  # substeps
    ),
    min_size=1,
    max_size=60,
)


@settings(max_examples=60, deadline=None)
@given(st.sampled_from(sorted(BUILTIN)), st.sampled_from([0.0, 2e-3]), STEPS)
def test_c_rk4_gives_the_same_doubles_as_plant_sim(
    fw: Firmware, name: str, tau: float, steps: list[tuple[float, float, int]]
) -> None:
    sc = BUILTIN[name]
    # the jerk and force steps switch on at 1 s
    assert_plants_agree(fw, sc.build_disturbances(), steps, 0.9, sc.plant.with_(tau_sv=tau), name)


def test_both_leakage_forms_are_covered() -> None:
    forms = {sc.plant.leakage for sc in BUILTIN.values()}
    assert forms == {"remark2", "physical"}


@settings(max_examples=60, deadline=None)
@given(
    st.sampled_from(sorted(BUILTIN)),
    st.sampled_from([0.0, 2e-3]),
    st.floats(0.0, 3.0),
    st.one_of(st.floats(-0.2, 0.2), st.floats(-8.0, 8.0)),
    st.lists(st.floats(-1.0, 1.0), min_size=5, max_size=5),
)
def test_c_rhs_gives_the_same_doubles_as_plant_sim(
    fw: Firmware, name: str, tau: float, t: float, u: float, offsets: list[float]
) -> None:
    """The derivative the bench records at each sample: the same 64-bit patterns as Plant.rhs, at
    states around the initial one (pressures beyond the supply and below the tank included)."""
    sc = BUILTIN[name]
    p = sc.plant.with_(tau_sv=tau)
    ref, c = Plant(p, sc.build_disturbances()), CPlant(fw, p, sc.build_disturbances())
    s0 = initial_state(sc)
    scale = (0.05, 0.5, 0.6 * p.P_s, 0.6 * p.P_s, 3.0)
    s = [x + d * k for x, d, k in zip(s0, offsets, scale, strict=True)]
    assert bits(c.rhs(t, s, u)) == bits(ref.rhs(t, s, u))


@settings(max_examples=150, deadline=None)
@given(
    st.sampled_from(sorted(BUILTIN)),
    st.sampled_from([0.0, 2e-3]),
    st.floats(0.0, 3.0),
    st.one_of(st.floats(-0.2, 0.2), st.floats(-8.0, 8.0), st.sampled_from([0.0, -0.0])),
    st.lists(st.floats(-1.0, 1.0), min_size=5, max_size=5),
    st.lists(st.floats(-1e3, 1e3), min_size=5, max_size=5),
)
def test_c_d_ext_gives_the_same_doubles_as_true_d_ext(
    fw: Firmware, name: str, tau: float, t: float, u: float, offsets: list[float], rate: list[float]
) -> None:
    """The trace's d_ext with the nominal model's terms in C (bench_model_d_ext): the same 64-bit
    pattern as common.true_d_ext, with the spool lag (the spool's current acts) and without (the
    command, clamped), currents of both signs (gamma's two branches, -0.0 included), and
    pressures beyond the supply and below the tank (the guards under the square roots)."""
    sc = BUILTIN[name]
    p = sc.plant.with_(tau_sv=tau)
    plant, model = Plant(p, sc.build_disturbances()), ThirdOrderModel(PlantParams())
    s0 = initial_state(sc)
    scale = (0.05, 0.5, 0.6 * p.P_s, 0.6 * p.P_s, 3.0)
    s = [x + d * k for x, d, k in zip(s0, offsets, scale, strict=True)]
    got = make_true_d_ext(fw, plant, model)(t, s, u, rate)
    assert bits(got) == bits(true_d_ext(plant, model, t, s, u, rate))


@settings(max_examples=150, deadline=None)
@given(
    st.lists(st.floats(0.5, 2.0), min_size=9, max_size=9),
    st.floats(0.0, 2e5),
    st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4),
    st.floats(-3.0, 3.0),
    st.floats(-50.0, 50.0),
    st.floats(-1e4, 1e4),
)
def test_c_d_ext_of_any_nominal_model(
    fw: Firmware, k: list[float], P_0: float, offsets: list[float], u: float, acc: float, jerk: float
) -> None:
    """The same doubles for nominal models other than the bench's (whose B equals its m_L, which
    would hide a reordering of cl B / m_L): every constant the terms use scaled at random, the
    return pressure above 0."""
    d = PlantParams()
    mp = d.with_(
        A_p=d.A_p * k[0], A_r=d.A_r * k[1], V_p0=d.V_p0 * k[2], V_r0=d.V_r0 * k[3], B=d.B * k[4],
        m_L=d.m_L * k[5], beta_e=d.beta_e * k[6], c_ip=d.c_ip * k[7], c_ep=d.c_ep * k[8], P_0=P_0,
    )  # fmt: skip
    sc = BUILTIN["step"]
    plant, model = Plant(sc.plant, sc.build_disturbances()), ThirdOrderModel(mp)
    s = [0.02 * offsets[0], 0.3 * offsets[1], mp.P_s * (0.5 + offsets[2]), mp.P_s * (0.5 + offsets[3]), u]
    rate = [0.0, acc, 0.0, 0.0, 0.0]
    want = true_d_ext(plant, model, 0.1, s, u, rate)
    assert bits(make_true_d_ext(fw, plant, model)(0.1, s, u, rate)) == bits(want)


def test_c_d_ext_leaves_nan_and_inf_to_python(fw: Firmware) -> None:
    """A state that is not finite (a diverging run's last row) gives Python's NaN, bit for bit, an
    infinite jerk Python's infinity, and a chamber volume of 0 (a state beyond the nominal
    model's stroke) Python's ZeroDivisionError."""
    sc = BUILTIN["step"]
    plant, model = Plant(sc.plant, sc.build_disturbances()), ThirdOrderModel(PlantParams())
    f = make_true_d_ext(fw, plant, model)
    s0 = initial_state(sc)
    rate = [0.0, 1.0, 2e6, -1e6, 0.0]
    for s, r in (
        ([math.nan, *s0[1:]], rate),
        ([s0[0], math.inf, *s0[2:]], rate),
        ([*s0[:2], -math.nan, *s0[3:]], rate),
        (s0, [0.0, 1.0, math.inf, 0.0, 0.0]),
        (s0, [0.0, math.nan, 0.0, 0.0, 0.0]),
    ):
        want = true_d_ext(plant, model, 0.5, s, 1e-3, r)
        assert bits(f(0.5, s, 1e-3, r)) == bits(want)
    empty = PlantParams().V_r0 / PlantParams().A_r  # x where the rod-side chamber is empty
    with pytest.raises(ZeroDivisionError):
        f(0.5, [empty, *s0[1:]], 1e-3, rate)
    assert make_true_d_ext(None, plant, model)(0.5, s0, 1e-3, rate) == true_d_ext(plant, model, 0.5, s0, 1e-3, rate)


# --------------------------------------------------------------------------------------------
# The disturbance profiles in C (bench_profile_value): Profile.value's doubles
# --------------------------------------------------------------------------------------------
class Ramp(Step):
    """A profile the C does not describe: a subclass (exact types only) with its own value."""

    def value(self, t: float) -> float:
        return self.amplitude * t if self.t_on <= t < self.t_off else 0.0


@dataclasses.dataclass(frozen=True)
class Wobble:
    """A profile of another type altogether."""

    amplitude: float

    def value(self, t: float) -> float:
        return self.amplitude * math.cos(7.0 * t)

    def rate(self, t: float) -> float:
        return -7.0 * self.amplitude * math.sin(7.0 * t)


# parameters: any double but NaN (a NaN parameter is left to Python: compile_profile), ints
ANY = st.floats(allow_nan=False)
AMPLITUDES = st.one_of(ANY, st.integers(-(10**6), 10**6))
STEPS_P = st.builds(
    Step,
    AMPLITUDES,
    st.one_of(st.floats(-2.0, 3.0), ANY, st.integers(-2, 3)),
    st.one_of(st.floats(-2.0, 6.0), ANY, st.just(math.inf)),
)
SINES = st.builds(Sine, AMPLITUDES, st.one_of(st.floats(0.0, 50.0), ANY), st.one_of(st.floats(-7.0, 7.0), ANY))
NOISES = st.builds(
    Noise,
    st.floats(0.0, 10.0),
    seed=st.integers(0, 2**32),
    hold=st.one_of(st.sampled_from([1e-3, 5e-4, 3.7e-3]), st.floats(1e-4, 1.0), st.integers(1, 3)),
    duration=st.floats(0.0, 1.0),
)
LEAVES = st.one_of(st.just(Zero()), STEPS_P, SINES, NOISES)
TREES = st.recursive(LEAVES, lambda parts: st.lists(parts, max_size=4).map(lambda ps: Sum(tuple(ps))), max_leaves=8)
TIMES = st.one_of(
    st.floats(),
    st.floats(-10.0, 70.0),
    st.sampled_from([0.0, -0.0, math.inf, -math.inf, math.nan, 1e300, -1e300, 5e-324, -5e-324]),
)


def edges(prof: Profile) -> list[float]:
    """Times where a profile changes: step edges, noise hold boundaries (k hold and where
    t / hold + 1e-9 reaches k), before the first sample and beyond the last."""
    if type(prof) is Step:
        return [float(prof.t_on), float(prof.t_off)]
    if type(prof) is Noise:
        n, hold = len(prof._samples), prof.hold
        ks = (-2, -1, 0, 1, 2, n // 2, n - 2, n - 1, n, n + 1, n + 7)
        return [k * hold for k in ks] + [crossing(hold, k) for k in ks if k != 0] + [-1e-9 * hold, -0.5 * hold]
    if type(prof) is Sum:
        return [e for p in prof.parts for e in edges(p)]
    return []


def crossing(hold: float, k: int) -> float:
    """Where Noise's index int(q), q = t / hold + 1e-9, changes at q = k (k != 0): the least
    double t with q >= k for k > 0, the greatest with q <= k for k < 0 (found by Python's own
    formula, ulp by ulp from (k - 1e-9) hold)."""
    t = (k - 1e-9) * hold
    up = k > 0

    def inside(t: float) -> bool:
        q = t / hold + 1e-9
        return q >= k if up else q <= k

    out, into = (-math.inf, math.inf) if up else (math.inf, -math.inf)
    for _ in range(10_000):
        if not inside(t):
            t = math.nextafter(t, into)
        elif inside(math.nextafter(t, out)):
            t = math.nextafter(t, out)
        else:
            return t
    raise AssertionError((hold, k))


def some_time(data: st.DataObject, prof: Profile) -> float:
    es = [e for e in edges(prof) if math.isfinite(e)]
    t = data.draw(st.one_of(TIMES, st.sampled_from(es)) if es else TIMES)
    for _ in range(data.draw(st.integers(0, 3))):
        t = math.nextafter(t, data.draw(st.sampled_from([math.inf, -math.inf])))
    return t


def c_value(fw: Firmware, prof: Profile, t: float) -> tuple[int, float]:
    compiled = compile_profile(fw, prof)
    assert compiled is not None, prof
    nodes, count, _keep = compiled
    out = fw.ffi.new("double *")
    r = fw.lib.bench_profile_value(nodes, count, t, out)
    return r, out[0]


def assert_same_value(fw: Firmware, prof: Profile, t: float) -> None:
    r, v = c_value(fw, prof, t)
    try:
        ref = prof.value(t)
    except (ValueError, OverflowError):  # int(nan), int(inf), math.sin(inf)
        assert r == fw.macros["BENCH_PROFILE_DOMAIN"], (prof, t, v)
        return
    assert r == fw.macros["BENCH_PROFILE_OK"], (prof, t)
    assert struct.pack("<d", v) == struct.pack("<d", ref), (prof, t, v, ref)


@settings(max_examples=400, deadline=None)
@given(st.one_of(STEPS_P, SINES, NOISES, st.just(Zero())), st.data())
def test_c_profile_gives_the_value_of_each_profile(fw: Firmware, prof: Profile, data: st.DataObject) -> None:
    """Each kind alone: at random times, at and a few ulps around its step edges and hold
    boundaries, at negative times, beyond the noise's last sample, at +-inf and NaN."""
    for _ in range(8):
        assert_same_value(fw, prof, some_time(data, prof))


@settings(max_examples=200, deadline=None)
@given(TREES, st.data())
def test_c_profile_gives_the_value_of_sum_trees(fw: Firmware, prof: Profile, data: st.DataObject) -> None:
    """Random trees of sums (nested, empty, with zero parts): the parts added in order."""
    for _ in range(8):
        assert_same_value(fw, prof, some_time(data, prof))


def test_c_profile_edges_by_hand(fw: Firmware) -> None:
    step = Step(10.0, 1.0, 5.0)
    for t in (1.0, math.nextafter(1.0, 0.0), 5.0, math.nextafter(5.0, 0.0), -1.0, math.nan):
        assert_same_value(fw, step, t)
    noise = Noise(0.1, seed=3, hold=1e-3, duration=0.01)
    n = len(noise._samples)
    for t in (-1e-3, -0.999e-3, -1e-12, -0.0, 0.0, 0.999999e-3, 1e-3, n * 1e-3, 1.0, 1e300, math.inf, math.nan):
        assert_same_value(fw, noise, t)
    assert c_value(fw, noise, -1e-3)[1] == noise._samples[0]  # int(-1 + 1e-9) is 0
    assert c_value(fw, noise, -2e-3)[1] == 0.0 and c_value(fw, noise, 1e300)[1] == noise._samples[-1]
    sine = Sine(3.0, 0.2, 0.5)
    for t in (0.0, 1.25, 1e22, -1e300, math.inf, math.nan):
        assert_same_value(fw, sine, t)
    assert_same_value(fw, Sine(1.0, 1e308, 0.0), 1e10)  # the argument overflows: math.sin raises
    assert_same_value(fw, Sum(()), 1.0)
    assert_same_value(fw, Sum((Sine(1.0, 1.0), Sum((Step(-0.0), Zero())), noise)), 0.004)


def test_profiles_the_c_does_not_describe_are_not_compiled(fw: Firmware) -> None:
    for prof in (
        Ramp(2.0, 0.0, 1.0),
        Wobble(1.0),
        Sum((Sine(1.0, 1.0), Ramp(1.0))),
        Step(1.0, 2**53 + 1),  # an int no double holds: Python compares it exactly
        Step(np.float32(0.1)),  # type(float32 * float) is float32
        Step(math.nan),  # NaN parameters: which NaN an operation passes on is the operand order's
        Sine(1.0, 1.0, math.nan),
        Noise(math.nan, duration=0.01),
        functools.reduce(lambda p, _: Sum((p,)), range(40), Step(1.0)),  # deeper than the C recurses
    ):
        assert compile_profile(fw, prof) is None, prof
    assert compile_profile(fw, Step(10, 1, 5)) is not None  # ints a double holds are that double
    assert compile_profile(fw, functools.reduce(lambda p, _: Sum((p,)), range(20), Step(1.0))) is not None


def test_c_profile_refuses_a_malformed_tree(fw: Firmware) -> None:
    ffi, lib, m = fw.ffi, fw.lib, fw.macros
    bad, out = m["BENCH_PROFILE_MALFORMED"], ffi.new("double *", 7.0)
    nodes = ffi.new("bench_profile_t[3]")
    nodes[0].kind = 99
    assert lib.bench_profile_value(nodes, 3, 0.0, out) == bad
    assert lib.bench_profile_value(nodes, 0, 0.0, out) == bad
    assert lib.bench_profile_value(ffi.NULL, 1, 0.0, out) == bad
    nodes[0].kind, nodes[0].first = m["BENCH_PROFILE_SUM"], 3  # beyond the array
    assert lib.bench_profile_value(nodes, 3, 0.0, out) == bad
    nodes[0].first, nodes[1].kind, nodes[1].next = 1, m["BENCH_PROFILE_ZERO"], 1  # a cycle
    assert lib.bench_profile_value(nodes, 3, 0.0, out) == bad
    nodes[1].next, nodes[1].kind, nodes[1].first = 0, m["BENCH_PROFILE_SUM"], 1  # a sum its own part
    assert lib.bench_profile_value(nodes, 3, 0.0, out) == bad
    nodes[1].kind = m["BENCH_PROFILE_NOISE"]  # no samples
    assert lib.bench_profile_value(nodes, 3, 0.0, out) == bad
    assert out[0] == 7.0  # never written
    nodes[1].kind = m["BENCH_PROFILE_ZERO"]
    assert lib.bench_profile_value(nodes, 3, 0.0, out) == m["BENCH_PROFILE_OK"] and out[0] == 0.0


# --------------------------------------------------------------------------------------------
# CPlant with the profiles in C, and the fallback to Python
# --------------------------------------------------------------------------------------------
def assert_plants_agree(
    fw: Firmware,
    dist: Disturbances,
    steps: list[tuple[float, float, int]],
    t0: float,
    params: PlantParams | None = None,
    scenario: str = "step",
) -> CPlant:
    """Plant and CPlant from the same state at ``t0``: the same 64-bit patterns after each step
    (state, time, start rate, right-hand side), the same PlantLimitError."""
    sc = BUILTIN[scenario]
    p = params if params is not None else sc.plant
    ref, c = Plant(p, dist), CPlant(fw, p, dist)
    s0 = initial_state(sc)
    ref.set_state(s0, t0)
    c.set_state(s0, t0)
    for u, period, n in steps:
        assert bits(c.rhs(c.t, c.s, u)) == bits(ref.rhs(ref.t, ref.s, u))
        try:
            ref.advance(u, period, n)
        except PlantLimitError as exc:
            with pytest.raises(PlantLimitError, match=re.escape(str(exc))):
                c.advance(u, period, n)
            break
        c.advance(u, period, n)
        assert bits(c.s) == bits(ref.s)
        assert c.t == ref.t
        assert bits(c.start_rate) == bits(ref.start_rate)
        if not all(map(math.isfinite, ref.s)):
            break
    return c


def small_trees(scale: float) -> st.SearchStrategy[Profile]:
    """Trees of profiles of amplitudes up to ``scale`` over the first 50 ms."""
    a = st.floats(-scale, scale)
    return st.recursive(
        st.one_of(
            st.just(Zero()),
            st.builds(Step, a, st.floats(0.0, 0.02), st.floats(0.0, 0.05)),
            st.builds(Sine, a, st.floats(0.0, 200.0), st.floats(-3.0, 3.0)),
            st.builds(
                Noise,
                st.floats(0.0, scale),
                seed=st.integers(0, 99),
                hold=st.sampled_from([1e-3, 2.5e-4]),
                duration=st.just(0.1),
            ),
        ),
        lambda parts: st.lists(parts, max_size=3).map(lambda ps: Sum(tuple(ps))),
        max_leaves=5,
    )


@settings(max_examples=40, deadline=None)
@given(small_trees(20.0), small_trees(3000.0), STEPS)
def test_cplant_with_profile_trees_in_c_gives_plant_sims_doubles(
    fw: Firmware, jerk: Profile, force: Profile, steps: list[tuple[float, float, int]]
) -> None:
    """Random profile trees on both channels (jerks of up to 20 m/s^3, forces of up to 3 kN per
    part), evaluated in C: the states, times, start rates and right-hand sides of Plant."""
    c = assert_plants_agree(fw, Disturbances(jerk=jerk, force=force), steps, 0.0)
    assert c._d is not None


@settings(max_examples=20, deadline=None)
@given(STEPS)
def test_a_profile_the_c_does_not_describe_is_evaluated_in_python(
    fw: Firmware, steps: list[tuple[float, float, int]]
) -> None:
    for dist in (
        Disturbances(jerk=Sum((Sine(3.0, 0.2), Ramp(2.0, 0.9, 1.0)))),
        Disturbances(jerk=paper_step(), force=Wobble(500.0)),
    ):
        c = assert_plants_agree(fw, dist, steps, 0.9)
        assert c._d is None


def test_where_python_raises_cplant_raises_the_same(fw: Firmware) -> None:
    """A noise time that is not finite, an infinite sine argument: the C refuses, the advance
    (or right-hand side) is evaluated in Python and raises as Plant does; nothing changes."""
    sc = BUILTIN["compound"]
    s0 = initial_state(sc)
    for dist, period in (
        (sc.build_disturbances(), math.inf),
        (sc.build_disturbances(), math.nan),
        (Disturbances(force=Sine(1.0, 1e308)), 1e-3),  # 2 pi f is infinite
    ):
        ref, c = Plant(sc.plant, dist), CPlant(fw, sc.plant, dist)
        assert c._d is not None
        ref.set_state(s0, 1.0)
        c.set_state(s0, 1.0)
        with pytest.raises((ValueError, OverflowError)) as want:
            ref.advance(0.1, period, 2)
        with pytest.raises(want.type, match=re.escape(str(want.value))):
            c.advance(0.1, period, 2)
        assert c.s == s0 and c.t == 1.0
        for t in (math.inf, math.nan, 1e300):
            try:
                expected = ref.rhs(t, s0, 0.1)
            except (ValueError, OverflowError) as exc:
                with pytest.raises(type(exc), match=re.escape(str(exc))):
                    c.rhs(t, s0, 0.1)
            else:
                assert bits(c.rhs(t, s0, 0.1)) == bits(expected)


def test_builtin_scenarios_evaluate_their_profiles_in_c(fw: Firmware) -> None:
    for sc in BUILTIN.values():
        assert CPlant(fw, sc.plant, sc.build_disturbances())._d is not None, sc.name


def test_c_profiles_and_rk4_under_sanitizers(tmp_path: Path) -> None:
    """firmware/tests/host_bench_plant.c with host/bench_plant.c under ASan and UBSan (with the
    float-cast and float-division checks): every kind at the awkward doubles, malformed trees,
    the RK4 and right-hand side with the profiles in C equal to the ones given the values."""
    fw_dir = Path(__file__).resolve().parents[1] / "firmware"
    sources = [fw_dir / "tests" / "host_bench_plant.c", fw_dir / "host" / "bench_plant.c"]
    passed = run_sanitized_c(
        tmp_path, "host_bench_plant", sources, [fw_dir / "host", fw_dir / "tests"], ["-fsanitize=float-divide-by-zero"]
    )
    assert passed > 200


def test_an_advance_from_its_own_state_equals_plant_whatever_came_between(fw: Firmware) -> None:
    """CPlant keeps the state of its last advance in its C buffer and skips loading it again when
    the next advance starts from that very list: a right-hand side at another state, a new state
    (set_state), a state list replaced by one of the same values, all between two advances, leave
    the next one equal to Plant's."""
    sc = BUILTIN["compound"]
    ref, c = Plant(sc.plant, sc.build_disturbances()), CPlant(fw, sc.plant, sc.build_disturbances())
    s0 = initial_state(sc)
    for p in (ref, c):
        p.set_state(s0, 0.2)
    other = [v * 1.5 for v in s0]
    for k, between in enumerate(["nothing", "rhs", "set_state", "same values", "rhs", "nothing"] * 3):
        if between == "rhs":
            assert bits(c.rhs(c.t, other, 0.1)) == bits(ref.rhs(ref.t, other, 0.1))
        elif between == "set_state":
            moved = [v + 1e-6 * k for v in c.s]
            ref.set_state(moved, ref.t)
            c.set_state(moved, c.t)
        elif between == "same values":
            c.s = list(c.s)
        u = 0.02 * (k % 5) - 0.04
        ref.advance(u, 7e-4, 2)
        c.advance(u, 7e-4, 2)
        assert bits(c.s) == bits(ref.s) and c.t == ref.t and bits(c.start_rate) == bits(ref.start_rate), between
