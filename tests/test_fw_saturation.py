"""The firmware never wraps: extreme but valid inputs stay in range, an out-of-range sample is
not used (the slot is bridged) and flagged, and the C unit test (firmware/tests/test_ecu.c:
extremes, error bounds of the lean primitives, a random soak over the whole int32 input space) passes under
-fsanitize=undefined,address (``make -C firmware test``), so no operation overflows.

The SIL checks below drive the ECU task (ecu.c) directly through cffi with raw integer inputs.
Without a C toolchain they skip on a developer machine and fail under CI=true.
"""

from __future__ import annotations

import re
import subprocess
from typing import Any

import pytest
import sil_support as sup
from hypothesis import given, settings
from hypothesis import strategies as st

from ecu_emulator.config import DEFAULT
from ecu_emulator.ecu.sil.build import FIRMWARE_DIR
from ecu_emulator.ecu.sil.fw_config import build_config

I32 = st.integers(-(2**31), 2**31 - 1)
F_XL, F_PP, F_PR, F_BARRIER, F_U_SAT, F_GAMMA0 = 0x1, 0x2, 0x4, 0x8, 0x10, 0x20
F_BRIDGED = 0x400
MODE_INIT, MODE_RUN, MODE_DEGRADED = 0, 1, 2
T_US = 1000


class Ecu:
    """One ECU task instance of the default configuration, stepped with raw inputs."""

    def __init__(self, z0: tuple[int, int, int, int] = (0, 0, 0, 0), controller: str = "DBLF-CFBC") -> None:
        from ecu_emulator.ecu.sil.task import new_config

        self.fw = sup.firmware()
        ffi, lib = self.fw.ffi, self.fw.lib
        self.cfg = new_config(self.fw, build_config(DEFAULT, "PABESO", controller))
        self.e = ffi.new("ecu_t *")
        self.i = ffi.new("ecu_in_t *")
        self.o = ffi.new("ecu_out_t *")
        lib.ecu_init(self.e, self.cfg)
        lib.ecu_reset(self.e, list(z0))

    def step(self, tick: int = 0, **kw: int) -> Any:
        """One release of slot ``tick`` with a sample, released at its slot, the echo naming the
        previous slot's command in effect for one period (no delay); ``kw`` overrides fields."""
        i = self.i
        i.x_L_nm, i.p_p_pa, i.p_r_pa = 1000, 5_600_000, 12_000_000
        i.x_d = i.v_d = i.a_d = i.j_d = 0
        i.k, i.r_us, i.have_sample = tick, tick * T_US, 1
        i.echo_valid = i.echo_age_valid = 1 if tick > 0 else 0
        i.echo_src, i.echo_age_us = max(tick - 1, 0), T_US
        for k, v in kw.items():
            setattr(i, k, v)
        self.fw.lib.ecu_step(self.e, self.i, self.o)
        return self.o


@pytest.mark.parametrize(
    ("field", "bad", "flag"),
    [
        ("x_L_nm", 100_000_001, F_XL),
        ("x_L_nm", 2**31 - 1, F_XL),
        ("x_L_nm", -(2**31), F_XL),
        ("p_p_pa", -1, F_PP),
        ("p_p_pa", -(2**31), F_PP),
        ("p_p_pa", 25_000_001, F_PP),
        ("p_r_pa", 2**31 - 1, F_PR),
        ("p_r_pa", -400, F_PR),
    ],
)
def test_out_of_range_sample_is_bridged_and_flagged(field: str, bad: int, flag: int) -> None:
    """After a good first sample, an out-of-range value makes the slot a bridged one: the same
    command and estimate as a release without a sample, the range flag set, mode DEGRADED."""
    ea, eb = Ecu(), Ecu()
    ea.step(0)
    eb.step(0)
    oa, ob = ea.step(1, **{field: bad}), eb.step(1, have_sample=0)
    for f in ("u_nA", "k", "xi1", "w", "P_L", "gamma", "horizon_us", "mode"):
        assert getattr(oa, f) == getattr(ob, f), f
    assert list(ea.e.obs.z) == list(eb.e.obs.z)
    assert oa.flags & flag and oa.flags & F_BRIDGED and not ob.flags & flag
    assert oa.mode == MODE_DEGRADED
    # at the range limit the sample is used
    assert not Ecu().step(0, **{field: {F_XL: 100_000_000, F_PP: 25_000_000, F_PR: 0}[flag]}).flags & flag


def test_mode_init_then_run() -> None:
    e = Ecu()
    assert e.e.mode == MODE_INIT
    assert e.step().mode == MODE_RUN


@pytest.mark.parametrize("x_nm", [-100_000_000, 100_000_000])
@pytest.mark.parametrize(("p_p", "p_r"), [(0, 0), (25_000_000, 25_000_000), (0, 25_000_000), (25_000_000, 0)])
@pytest.mark.parametrize("z4", [-(2047 << 20), 2047 << 20])
def test_extreme_valid_inputs_stay_in_range(x_nm: int, p_p: int, p_r: int, z4: int) -> None:
    """Full-scale pressures, the stroke ends, a disturbance estimate at +-2047 m/s^3, the observer
    0.2 m away from the measurement and moving at its +-4 m/s limit: 30 ticks, nothing wraps."""
    x31 = sup.x_nm_to_q31(x_nm)
    e = Ecu((-x31, 2**31 - 1, -(2**31), z4))
    cfg = e.cfg
    k_inf = cfg.ctl.k_inf
    for t in range(30):
        o = e.step(t, x_L_nm=x_nm, p_p_pa=p_p, p_r_pa=p_r, x_d=-x31)
        assert -cfg.ctl.u_max_nA <= o.u_nA <= cfg.ctl.u_max_nA
        assert k_inf <= o.k < 2**31 - 1 and o.mode == MODE_RUN
        assert cfg.obs.w_min <= o.w <= cfg.obs.w_max
        assert not o.flags & (F_XL | F_PP | F_PR)
        if t == 0:
            # k = k0 (1 - lambda_c d0) + mu_c |z4| + k_inf at t = 0 (nothing measured yet: the
            # horizon is d0): 0.05 x 0.9975 + 0.2047 + 0.008 m, not wrapped
            cp = DEFAULT.controller
            want = cp.k0 * (1.0 - cp.lambda_c * DEFAULT.ecu.d0_us * 1e-6) + cp.mu_c * 2047 + cp.k_inf
            assert o.horizon_us == DEFAULT.ecu.d0_us
            assert abs(o.k / 2**31 - want) < 1e-8


def test_barrier_clamp_is_flagged() -> None:
    """xi1 = 5.7 cm against k(0) = 5.8 cm: theta = (pi/2)(5.7/5.8)^2 = 1.517 > theta_max."""
    o = Ecu().step(x_L_nm=0, x_d=-sup.x_nm_to_q31(57_000_000))
    assert o.flags & F_BARRIER
    assert not Ecu().step(x_L_nm=0, x_d=-sup.x_nm_to_q31(50_000_000)).flags & F_BARRIER


def test_no_flow_means_no_current() -> None:
    """P_p = P_s and P_r = P_0: gamma_u(+) = 0, the positive numerator gives u = 0 (flagged)."""
    e = Ecu()
    o = e.step(p_p_pa=17_800_000, p_r_pa=0, x_L_nm=0, x_d=sup.x_nm_to_q31(90_000_000))
    assert o.gamma <= 0 and o.u_nA == 0 and o.flags & F_GAMMA0


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(I32, I32, I32, I32, I32, I32, I32), min_size=1, max_size=8), st.tuples(I32, I32, I32, I32))
def test_any_int32_input_gives_a_bounded_output(steps: list[tuple[int, ...]], z0: tuple[int, int, int, int]) -> None:
    e = Ecu(z0)
    seen = False
    for t, (x, pp, pr, xd, vd, ad, jd) in enumerate(steps):
        o = e.step(t, x_L_nm=x, p_p_pa=pp, p_r_pa=pr, x_d=xd, v_d=vd, a_d=ad, j_d=jd)
        bad = bool(o.flags & (F_XL | F_PP | F_PR))
        seen = seen or not bad
        assert bool(o.flags & F_BRIDGED) == bad
        assert abs(o.u_nA) <= e.cfg.ctl.u_max_nA
        if not seen:  # no usable sample yet: the safe command, nothing computed
            assert o.mode == MODE_INIT and o.u_nA == e.cfg.tim.u_safe_nA
            continue
        assert o.k >= e.cfg.ctl.k_min
        assert e.cfg.obs.w_min <= o.w <= e.cfg.obs.w_max
        assert o.mode == (MODE_DEGRADED if bad else MODE_RUN)


def test_sil_boundary_saturates_non_finite_and_huge_values() -> None:
    from ecu_emulator.ecu.interface import Reference, TaskInput
    from ecu_emulator.ecu.sil.task import SilEcu
    from plant_sim.sensors import Measurement

    sup.firmware()
    ecu = SilEcu(DEFAULT, "PABESO", "DBLF-CFBC")
    ecu.reset((0.0, 0.0, 0.0, 0.0))
    r0 = Reference(0.0, 0.0, 0.0, 0.0)
    out = ecu.task(TaskInput(0, r0, 0, Measurement(float("nan"), 1e30, -float("inf"))))
    assert ecu.flags & (F_PP | F_PR) and out.u == DEFAULT.ecu.u_safe and out.mode == MODE_INIT
    out = ecu.task(TaskInput(1, r0, 1000, Measurement(0.0, 5.6e6, 12e6)))
    assert out.mode == MODE_RUN
    out = ecu.task(TaskInput(2, Reference(5.0, 1e9, 0.0, 0.0), 2000, Measurement(3.0, 2e7, 2e7)))
    assert ecu.flags & F_XL and out.mode == MODE_DEGRADED and abs(out.u) <= DEFAULT.controller.u_max


def test_c_unit_tests_pass_under_ubsan_and_asan() -> None:
    sup.require_c_toolchain()
    proc = subprocess.run(["make", "-C", str(FIRMWARE_DIR), "test"], capture_output=True, text=True, check=False)
    out = proc.stdout + proc.stderr
    if proc.returncode != 0 and re.search(r"cannot find -l(ubsan|asan)|libasan|libubsan", out):
        sup.missing("the C compiler lacks the sanitizer runtimes (libasan, libubsan)")
    assert proc.returncode == 0, out[-3000:]
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("ecu: ")]
    assert lines, proc.stdout[-2000:]
    m = re.fullmatch(r"ecu: (\d+) passed, 0 failed", lines[-1])
    assert m is not None and int(m.group(1)) > 50, lines[-1]
