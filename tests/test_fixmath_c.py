"""The exact reference functions (firmware/tests/fx_ref.c) and the firmware's exp(-x)
(firmware/src/fixmath.h, exported by the reference library) through cffi, against exact
integer math and float64.

Every function is checked over its whole documented domain: exhaustively where the domain is
small enough (exp_neg, tanh: every Q16 input), dense grids elsewhere (every quadrant boundary
of sin/cos, the last 20000 inputs below theta_max for tan/sec^2, log-uniform operands for the
integer functions) plus hypothesis property tests.  The bounds asserted are the ones stated
in fx_ref.h / fixmath.h, never looser:

- integer functions (shift, mul, div, recip, sqrt): bit-exact against an exact Python-integer
  reference of round-to-nearest, ties away from zero, then saturation;
- approximations (exp_neg, tanh, sin, cos, cos^2, tan, sec^2): |error| <= 0.51 LSB against
  float64 (whose own error is < 1e-6 LSB at these output scales).

The firmware targets (sanitizer C tests, Cortex-M4 build, float check, MISRA) are run here too;
a missing tool skips on a developer machine and fails when CI=true.
"""

from __future__ import annotations

import math
import re
import subprocess
from collections.abc import Callable, Iterable
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from conftest import missing, require_tool
from hypothesis import given, settings
from hypothesis import strategies as st

from ecu_emulator.ecu.sil.build import (
    FIRMWARE_DIR,
    MissingToolError,
    build_host_library,
    run_make,
)
from ecu_emulator.ecu.sil.ffi import header_cdef

# the prototypes of fx_ref.h itself (one source: the header), read as the SIL reads its headers
CDEF = header_cdef(("../tests/fx_ref.h",))[0]
REF_LIBRARY = FIRMWARE_DIR / "build" / "host" / "libfx_ref.so"

I32_MIN, I32_MAX = -(2**31), 2**31 - 1
I64_MIN, I64_MAX = -(2**63), 2**63 - 1
APPROX_BOUND_LSB = 0.51  # fx_ref.h: "max error 0.51 LSB" for every approximated function
THETA_MAX_Q29 = 805306368  # 1.5 rad
Q16, Q23, Q29, Q30 = 16, 23, 29, 30
HYP = settings(max_examples=400, deadline=None)
I32 = st.integers(I32_MIN, I32_MAX)


# --------------------------------------------------------------------------------------------
# Tool policy and library loading
# --------------------------------------------------------------------------------------------
@cache
def _load() -> Any:
    import cffi

    build_host_library()  # the firmware objects (rebuilt when a source changed)
    run_make("ref")
    ffi = cffi.FFI()
    ffi.cdef(CDEF)
    return ffi, ffi.dlopen(str(REF_LIBRARY))


def lib() -> Any:
    try:
        return _load()[1]
    except MissingToolError as exc:
        missing(str(exc))


def ffi() -> Any:
    lib()
    return _load()[0]


def call(f: Callable[..., int], xs: Iterable[int], *extra: int) -> np.ndarray:
    """Vector of f(x, *extra) for x in xs (int64)."""
    return np.fromiter((f(int(x), *extra) for x in xs), dtype=np.int64)


def assert_bound(name: str, xs: np.ndarray, out: np.ndarray, ref: np.ndarray, frac: int) -> None:
    err = np.abs(out.astype(np.float64) - np.ldexp(ref, frac))
    worst = int(np.argmax(err))
    assert err[worst] <= APPROX_BOUND_LSB, (
        f"{name}: error {err[worst]:.4f} LSB > {APPROX_BOUND_LSB} at input {int(xs[worst])} "
        f"(got {int(out[worst])}, exact {np.ldexp(ref[worst], frac):.4f})"
    )


# --------------------------------------------------------------------------------------------
# Exact references (Python integers): round to nearest, ties away from zero, then saturate
# --------------------------------------------------------------------------------------------
def sat32(v: int) -> int:
    return max(I32_MIN, min(I32_MAX, v))


def rdiv(n: int, d: int) -> int:
    """round(n / d), ties away from zero, d != 0."""
    if d < 0:
        n, d = -n, -d
    q, r = divmod(abs(n), d)
    if 2 * r >= d:
        q += 1
    return q if n >= 0 else -q


def ref_shift_round(v: int, shift: int) -> int:
    # For any int64 v, shifts beyond [-64, 65] give the same (saturated or 0) exact result:
    # clamping only keeps Python from building 2^(2^31).
    shift = max(-64, min(65, shift))
    return sat32(rdiv(v, 2**shift) if shift >= 0 else v * 2 ** (-shift))


def ref_div_q(num: int, den: int, shift: int) -> int:
    if den == 0:
        return 0 if num == 0 else (I32_MAX if num > 0 else -I32_MAX)
    return sat32(rdiv(num * 2**shift, den) if shift >= 0 else rdiv(num, den * 2 ** (-shift)))


def clamp(v: int, lo: int = -64, hi: int = 64) -> int:
    return max(lo, min(hi, v))


def ref_recip_q(x: int, q_in: int, q_out: int) -> int:
    if x == 0:
        return I32_MAX
    s = clamp(q_in) + clamp(q_out)
    return sat32(rdiv(2**s, x) if s >= 0 else rdiv(1, x * 2 ** (-s)))


def ref_sqrt_qq(x: int, q_in: int, q_out: int) -> int:
    """round(sqrt(x * 2^e)), e = 2 q_out - q_in, ties away; saturated at INT32_MAX."""
    if x <= 0:
        return 0
    e = 2 * clamp(q_out) - clamp(q_in)
    num, den = (x * 2**e, 1) if e >= 0 else (x, 2 ** (-e))
    r = math.isqrt(num // den)
    if (2 * r + 1) ** 2 * den <= 4 * num:  # sqrt(num/den) >= r + 1/2
        r += 1
    return min(r, I32_MAX)


def log_uniform_int(rng: np.random.Generator, n: int, bits: int, signed: bool = True) -> list[int]:
    """n integers whose bit length is uniform in [0, bits] (and sign random if signed)."""
    lengths = rng.integers(0, bits + 1, n)
    out = []
    for b in lengths:
        v = int(rng.integers(0, 2**62)) * 2**62 + int(rng.integers(0, 2**62))
        v = (v % (2 ** int(b))) | ((2 ** int(b)) >> 1)
        out.append(-v if signed and rng.random() < 0.5 else v)
    return out


EDGE32 = sorted(
    {
        0,
        1,
        -1,
        2,
        -2,
        3,
        -3,
        I32_MIN,
        I32_MIN + 1,
        I32_MAX,
        I32_MAX - 1,
        2**30,
        -(2**30),
        2**16,
        -(2**16),
        2**15 + 1,
        -(2**15) - 1,
        46341,
        -46341,
    }
)


# --------------------------------------------------------------------------------------------
# Saturating basic operations
# --------------------------------------------------------------------------------------------
def test_sat_add_sub_neg_abs_exact() -> None:
    L = lib()
    rng = np.random.default_rng(1)
    vals = EDGE32 + log_uniform_int(rng, 3000, 31)
    vals = [sat32(v) for v in vals]
    pairs = [(a, b) for a in EDGE32 for b in EDGE32]
    pairs += list(zip(vals, reversed(vals), strict=True))
    for a, b in pairs:
        assert L.fxr_add_sat(a, b) == sat32(a + b), (a, b)
        assert L.fxr_sub_sat(a, b) == sat32(a - b), (a, b)
    for a in vals:
        assert L.fxr_neg_sat(a) == sat32(-a)
        assert L.fxr_abs_sat(a) == sat32(abs(a))
    for v in [I64_MIN, I64_MAX, 0, I32_MIN - 1, I32_MAX + 1, *log_uniform_int(rng, 3000, 63)]:
        assert L.fxr_sat32(v) == sat32(v), v


@HYP
@given(st.integers(I64_MIN, I64_MAX), st.integers(-80, 80))
def test_shift_round_property(v: int, shift: int) -> None:
    assert lib().fxr_shift_round(v, shift) == ref_shift_round(v, shift)


def test_shift_round_dense_exact() -> None:
    L = lib()
    rng = np.random.default_rng(2)
    vs = [0, 1, -1, 3, -3, I64_MIN, I64_MAX, I64_MIN + 1, 2**31, -(2**31), 2**31 - 1]
    vs += log_uniform_int(rng, 1500, 63)
    vs = [max(I64_MIN, min(I64_MAX, v)) for v in vs]
    shifts = [*range(-70, 71), -(2**31), 2**31 - 1]
    bad = [(v, s) for v in vs for s in shifts if L.fxr_shift_round(v, s) != ref_shift_round(v, s)]
    assert not bad, bad[:5]


# --------------------------------------------------------------------------------------------
# Multiplication, division, reciprocal (bit-exact)
# --------------------------------------------------------------------------------------------
def test_mul_q_dense_exact() -> None:
    L = lib()
    rng = np.random.default_rng(3)
    a = log_uniform_int(rng, 60000, 31)
    b = log_uniform_int(rng, 60000, 31)
    s = rng.integers(0, 63, 60000)
    bad = []
    for x, y, k in zip(a, b, s, strict=True):
        x, y, k = sat32(x), sat32(y), int(k)
        if L.fxr_mul_q(x, y, k) != ref_shift_round(x * y, k):
            bad.append((x, y, k))
    for x in EDGE32:
        for y in EDGE32:
            for k in (*range(0, 63), -1, -31, 100):
                if L.fxr_mul_q(x, y, k) != ref_shift_round(x * y, k):
                    bad.append((x, y, k))
    assert not bad, bad[:5]


@HYP
@given(I32, I32)
def test_mul_convenience_property(a: int, b: int) -> None:
    L = lib()
    assert L.fxr_mul_q31(a, b) == ref_shift_round(a * b, 31)
    assert L.fxr_mul_q30(a, b) == ref_shift_round(a * b, 30)
    assert L.fxr_mul_q16(a, b) == ref_shift_round(a * b, 16)
    assert L.fxr_mul_q15(a, b) == ref_shift_round(a * b, 15)
    assert L.fxr_mul_q(a, b, 31) == L.fxr_mul_q(b, a, 31)
    if a != I32_MIN and abs(a * b) < 2**50:  # symmetric rounding: exactly odd
        assert L.fxr_mul_q(-a, b, 20) == -L.fxr_mul_q(a, b, 20)


def test_div_q_dense_exact() -> None:
    L = lib()
    rng = np.random.default_rng(4)
    n = log_uniform_int(rng, 50000, 31)
    d = log_uniform_int(rng, 50000, 31)
    s = rng.integers(-40, 70, 50000)
    bad = []
    for x, y, k in zip(n, d, s, strict=True):
        x, y, k = sat32(x), sat32(y), int(k)
        if L.fxr_div_q(x, y, k) != ref_div_q(x, y, k):
            bad.append((x, y, k))
    for x in EDGE32:
        for y in EDGE32:
            for k in (*range(-34, 64, 3), 0, 30, 31, 32, -(2**31), 2**31 - 1):
                kk = clamp(k, -64, 96)
                if L.fxr_div_q(x, y, k) != ref_div_q(x, y, kk):
                    bad.append((x, y, k))
    assert not bad, bad[:5]


@HYP
@given(I32, I32, st.integers(-70, 100))
def test_div_q_property(num: int, den: int, shift: int) -> None:
    got = lib().fxr_div_q(num, den, shift)
    assert got == ref_div_q(num, den, shift)
    if den != 0 and abs(got) < I32_MAX:
        # correctly rounded: within half an LSB of the exact quotient
        exact = num * 2.0**shift / den
        assert abs(got - exact) <= 0.5 + 1e-9 * max(1.0, abs(exact))


def test_recip_q_dense_exact() -> None:
    L = lib()
    rng = np.random.default_rng(5)
    xs = [sat32(v) for v in log_uniform_int(rng, 40000, 31)] + EDGE32
    qi = rng.integers(-70, 71, len(xs))
    qo = rng.integers(-70, 71, len(xs))
    bad = [
        (x, int(a), int(b))
        for x, a, b in zip(xs, qi, qo, strict=True)
        if L.fxr_recip_q(x, int(a), int(b)) != ref_recip_q(x, int(a), int(b))
    ]
    bad += [
        (x, a, b)
        for x in EDGE32
        for a in (0, 15, 16, 30, 31)
        for b in (0, 16, 30)
        if L.fxr_recip_q(x, a, b) != ref_recip_q(x, a, b)
    ]
    assert not bad, bad[:5]


# --------------------------------------------------------------------------------------------
# Square roots
# --------------------------------------------------------------------------------------------
def test_isqrt64_exact() -> None:
    L = lib()
    rng = np.random.default_rng(6)
    xs = [0, 1, 2, 3, 4, 2**64 - 1, 2**62, 2**63, (2**32 - 1) ** 2, (2**32 - 1) ** 2 - 1]
    xs += log_uniform_int(rng, 30000, 64, signed=False)
    roots = log_uniform_int(rng, 10000, 32, signed=False)
    xs += [min(r * r + d, 2**64 - 1) for r in roots for d in (-1, 0, 1) if r * r + d >= 0]
    xs += list(range(0, 5000))
    bad = [x for x in xs if L.fxr_isqrt64(x) != math.isqrt(x)]
    assert not bad, bad[:5]


@HYP
@given(st.integers(0, 2**64 - 1))
def test_isqrt64_property(x: int) -> None:
    assert lib().fxr_isqrt64(x) == math.isqrt(x)


def test_sqrt_q_whole_domain() -> None:
    """Every q in 0..31 over log-uniform x plus every x < 2^15: exact, and <= 0.5 LSB."""
    L = lib()
    rng = np.random.default_rng(7)
    xs = sorted({sat32(abs(v)) for v in log_uniform_int(rng, 4000, 31)} | set(EDGE32))
    bad = []
    worst = 0.0
    for q in range(0, 32):
        for x in xs:
            got = L.fxr_sqrt_q(x, q)
            if got != ref_sqrt_qq(x, q, q):
                bad.append((x, q))
            if x > 0:
                worst = max(worst, abs(got - math.sqrt(x * 2.0**q)))
    for x in range(-100, 2**15):
        if L.fxr_sqrt_q(x, 16) != ref_sqrt_qq(x, 16, 16):
            bad.append((x, 16))
    assert not bad, bad[:5]
    assert worst <= 0.5 + 1e-6, worst  # q <= 31 never saturates (fixmath.h)


@HYP
@given(I32, st.integers(-80, 80), st.integers(-80, 80))
def test_sqrt_qq_property(x: int, q_in: int, q_out: int) -> None:
    assert lib().fxr_sqrt_qq(x, q_in, q_out) == ref_sqrt_qq(x, q_in, q_out)


# --------------------------------------------------------------------------------------------
# exp(-x) and tanh: exhaustive over every Q16 input of the non-trivial domain
# --------------------------------------------------------------------------------------------
def test_exp_neg_exhaustive() -> None:
    L = lib()
    xs = np.arange(0, 22 * 2**16 + 2000, dtype=np.int64)  # every input up to 22.03
    out = call(L.fxr_exp_neg_q30, xs)
    assert_bound("exp_neg", xs, out, np.exp(-np.ldexp(xs.astype(np.float64), -Q16)), Q30)
    assert np.all(np.diff(out) <= 0), "exp(-x) must be non-increasing"
    assert out[0] == 2**30 and np.all(out[xs >= 22 * 2**16] == 0)
    tail = np.linspace(22 * 2**16, I32_MAX, 2000).astype(np.int64)
    assert np.all(call(L.fxr_exp_neg_q30, tail) == 0)
    neg = np.linspace(I32_MIN, -1, 2000).astype(np.int64)
    assert np.all(call(L.fxr_exp_neg_q30, neg) == 2**30)  # x < 0 clamped to 0 (documented)


@HYP
@given(st.integers(0, 23 * 2**16))
def test_exp_neg_property(x: int) -> None:
    got = lib().fxr_exp_neg_q30(x)
    assert abs(got - math.ldexp(math.exp(-math.ldexp(x, -Q16)), Q30)) <= APPROX_BOUND_LSB


def test_tanh_exhaustive() -> None:
    L = lib()
    m = 12 * 2**16 + 1000
    xs = np.arange(-m, m + 1, dtype=np.int64)  # every input with |x| < 12.02, symmetric
    out = call(L.fxr_tanh_q16, xs)
    assert_bound("tanh", xs, out, np.tanh(np.ldexp(xs.astype(np.float64), -Q16)), Q30)
    assert np.all(np.diff(out) >= 0), "tanh must be non-decreasing"
    assert np.array_equal(out[::-1], -out), "tanh(-x) must be -tanh(x) bit for bit"
    sat = np.concatenate([np.linspace(12 * 2**16, I32_MAX, 3000), [I32_MAX]]).astype(np.int64)
    assert np.all(call(L.fxr_tanh_q16, sat) == 2**30)
    assert np.all(call(L.fxr_tanh_q16, -sat) == -(2**30))
    assert L.fxr_tanh_q16(I32_MIN) == -(2**30)


@HYP
@given(I32)
def test_tanh_property(x: int) -> None:
    got = lib().fxr_tanh_q16(x)
    assert abs(got - math.ldexp(math.tanh(math.ldexp(x, -Q16)), Q30)) <= APPROX_BOUND_LSB
    if x != I32_MIN:
        assert lib().fxr_tanh_q16(-x) == -got


# --------------------------------------------------------------------------------------------
# Trigonometry: sin, cos, cos^2 over all of Q2.29; tan, sec^2 over |theta| <= theta_max
# --------------------------------------------------------------------------------------------
def _trig_grid() -> np.ndarray:
    rng = np.random.default_rng(8)
    grid = np.arange(I32_MIN, I32_MAX, 2**15 - 1, dtype=np.int64)  # 131 k points, [-4, 4)
    around = [np.arange(-3000, 3001) + round(k * math.pi / 4 * 2**Q29) for k in range(-5, 6)]
    edges = np.array([I32_MIN, I32_MIN + 1, I32_MAX, -1, 0, 1], dtype=np.int64)
    rand = rng.integers(I32_MIN, I32_MAX, 40000, endpoint=True)
    allx = np.concatenate([grid, *around, edges, rand])
    return np.unique(np.clip(allx, I32_MIN, I32_MAX))


@pytest.mark.parametrize(
    ("name", "ref"),
    [("sin", np.sin), ("cos", np.cos), ("cos2", lambda t: np.cos(t) ** 2)],
)
def test_sin_cos_cos2_dense(name: str, ref: Callable[[np.ndarray], np.ndarray]) -> None:
    L = lib()
    xs = _trig_grid()
    out = call(getattr(L, f"fxr_{name}_q30"), xs)
    assert_bound(name, xs, out, ref(np.ldexp(xs.astype(np.float64), -Q29)), Q30)


def test_sincos_matches_and_symmetry() -> None:
    L, F = lib(), ffi()
    s, c = F.new("int32_t *"), F.new("int32_t *")
    rng = np.random.default_rng(9)
    for t in [*rng.integers(I32_MIN + 1, I32_MAX, 3000, endpoint=True).tolist(), 0, I32_MAX]:
        L.fxr_sincos_q30(t, s, c)
        assert (s[0], c[0]) == (L.fxr_sin_q30(t), L.fxr_cos_q30(t))
        assert L.fxr_sin_q30(-t) == -s[0] and L.fxr_cos_q30(-t) == c[0]
    L.fxr_sincos_q30(5, F.NULL, F.NULL)  # NULL outputs are allowed


@HYP
@given(I32)
def test_trig_property(t: int) -> None:
    L = lib()
    th = math.ldexp(t, -Q29)
    assert abs(L.fxr_sin_q30(t) - math.ldexp(math.sin(th), Q30)) <= APPROX_BOUND_LSB
    assert abs(L.fxr_cos_q30(t) - math.ldexp(math.cos(th), Q30)) <= APPROX_BOUND_LSB
    assert abs(L.fxr_cos2_q30(t) - math.ldexp(math.cos(th) ** 2, Q30)) <= APPROX_BOUND_LSB


def _guarded(fn: Callable[[int, Any], int], xs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    p = ffi().new("int32_t *")
    status = np.empty(len(xs), dtype=np.int64)
    out = np.empty(len(xs), dtype=np.int64)
    for i, x in enumerate(xs.tolist()):
        status[i] = fn(x, p)
        out[i] = p[0]
    return status, out


@pytest.mark.parametrize(
    ("name", "ref"),
    [("tan", np.tan), ("sec2", lambda t: 1.0 / np.cos(t) ** 2)],
)
def test_tan_sec2_whole_domain(name: str, ref: Callable[[np.ndarray], np.ndarray]) -> None:
    L = lib()
    fn = getattr(L, f"fxr_{name}_q23")
    rng = np.random.default_rng(10)
    grid = np.linspace(-THETA_MAX_Q29, THETA_MAX_Q29, 60001).astype(np.int64)
    top = np.arange(THETA_MAX_Q29 - 20000, THETA_MAX_Q29 + 1, dtype=np.int64)
    rand = rng.integers(-THETA_MAX_Q29, THETA_MAX_Q29, 20000, endpoint=True)
    xs = np.unique(np.concatenate([grid, top, -top, rand, [0, 1, -1]]))
    status, out = _guarded(fn, xs)
    assert np.all(status == 0), "FX_OK inside |theta| <= theta_max"
    assert_bound(name, xs, out, ref(np.ldexp(xs.astype(np.float64), -Q29)), Q23)
    # outside: clamped to +-theta_max, FX_SATURATED
    at_max = _guarded(fn, np.array([THETA_MAX_Q29, -THETA_MAX_Q29]))[1]
    outside = np.concatenate(
        [
            np.linspace(THETA_MAX_Q29 + 1, I32_MAX, 500).astype(np.int64),
            [THETA_MAX_Q29 + 1, round(math.pi / 2 * 2**Q29), I32_MAX],
        ]
    )
    for sign, expect in ((1, at_max[0]), (-1, at_max[1])):
        st_o, out_o = _guarded(fn, sign * outside)
        assert np.all(st_o == 1) and np.all(out_o == expect)
    st_min, out_min = _guarded(fn, np.array([I32_MIN]))
    assert st_min[0] == 1 and out_min[0] == at_max[1]


@HYP
@given(st.integers(-THETA_MAX_Q29, THETA_MAX_Q29))
def test_tan_sec2_property(t: int) -> None:
    th = math.ldexp(t, -Q29)
    (s1,), (tan_q23,) = _guarded(lib().fxr_tan_q23, np.array([t]))
    (s2,), (sec2_q23,) = _guarded(lib().fxr_sec2_q23, np.array([t]))
    assert s1 == 0 and s2 == 0
    assert abs(tan_q23 - math.ldexp(math.tan(th), Q23)) <= APPROX_BOUND_LSB
    assert abs(sec2_q23 - math.ldexp(1.0 / math.cos(th) ** 2, Q23)) <= APPROX_BOUND_LSB


# --------------------------------------------------------------------------------------------
# Firmware make targets
# --------------------------------------------------------------------------------------------
def _make(target: str, *variables: str) -> subprocess.CompletedProcess[str]:
    try:
        return run_make(target, *variables, check=False)
    except MissingToolError as exc:
        missing(str(exc))


def test_c_tests_under_sanitizers() -> None:
    require_tool("cc")
    proc = _make("test")
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert re.search(r"^fx_ref: \d+ passed, 0 failed$", proc.stdout, re.MULTILINE), proc.stdout


def test_m4_library_builds_without_float() -> None:
    require_tool("arm-none-eabi-gcc")
    require_tool("arm-none-eabi-nm")
    proc = _make("check-nofloat")
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert "check-nofloat: OK" in proc.stdout
    assert (FIRMWARE_DIR / "build" / "m4" / "libaseha_fw.a").is_file()


def test_check_nofloat_catches_float(tmp_path: Path) -> None:
    require_tool("arm-none-eabi-gcc")
    src = tmp_path / "uses_double.c"
    src.write_text("double twice(double x) { return 2.0 * x; }\nfloat tof(int i) { return (float)i; }\n")
    obj = tmp_path / "uses_double.o"
    subprocess.run(
        ["arm-none-eabi-gcc", "-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=soft", "-Os", "-c", str(src), "-o", str(obj)],
        check=True,
    )
    proc = _make("check-nofloat", f"NOFLOAT_OBJS={obj}")
    assert proc.returncode != 0, "check-nofloat must fail on an object using soft float"
    assert "__aeabi_d" in proc.stdout and "__aeabi_i2f" in proc.stdout, proc.stdout


def test_m4_size_report() -> None:
    require_tool("arm-none-eabi-size")
    proc = _make("size")
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert re.search(r"text\s+data\s+bss", proc.stdout) and "(TOTALS)" in proc.stdout


def test_misra_clean() -> None:
    require_tool("cppcheck")
    proc = _make("misra")
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]


def test_misra_catches_violation(tmp_path: Path) -> None:
    require_tool("cppcheck")
    (tmp_path / "bad.c").write_text("#include <stdint.h>\nint32_t bad(int32_t x) { if (x) { return 1; } return 0; }\n")
    proc = _make("misra", f"MISRA_SRC={tmp_path}")
    assert proc.returncode != 0, "cppcheck --addon=misra must fail on a violation"
    assert "misra-c2012-" in proc.stdout + proc.stderr
