"""``ecu.matexp.expm``: the filters' matrix exponential in plain Python floats.

It replaced ``scipy.linalg.expm``, whose products go through OpenBLAS: OpenBLAS chooses its
kernels by CPU, and on one machine the SkylakeX (AVX-512), Haswell and Sandybridge kernels gave
three different last bits of the command filter's coefficients, hence three MIL reference traces.
Checked here: the accuracy against a 40-digit reference (mpmath) and closed forms, and that the
coefficients do not depend on the BLAS kernel."""

from __future__ import annotations

import math
import os
import platform
import subprocess
import sys
from pathlib import Path

import mpmath
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ecu_emulator.ecu.filters import CommandFilter
from ecu_emulator.ecu.matexp import expm

ROOT = Path(__file__).resolve().parents[1]


def filter_matrix(wn: float, zeta: float, T: float) -> list[list[float]]:
    """Van Loan's augmented matrix of the command filter (ecu/filters.py, _discretize)."""
    return [
        [0.0, 1.0 * T, 0.0, 0.0],
        [-wn * wn * T, -2.0 * zeta * wn * T, wn * wn * T, 0.0],
        [0.0, 0.0, 0.0, 1.0],
        [0.0, 0.0, 0.0, 0.0],
    ]


def rel_err(a: list[list[float]], ref: np.ndarray) -> float:
    return float(np.max(np.abs(np.array(a) - ref)) / np.max(np.abs(ref)))


def reference(m: list[list[float]]) -> np.ndarray:
    """exp(m) to 40 digits, rounded to doubles."""
    mpmath.mp.dps = 40
    return np.array(mpmath.expm(mpmath.matrix(m)).tolist(), dtype=float)


@settings(max_examples=150, deadline=None)
@given(st.floats(1.0, 3.7), st.floats(0.2, 1.5), st.floats(-4.0, -2.0))
def test_filter_matrices_to_a_few_ulp_of_the_largest_entry(log_wn: float, zeta: float, log_T: float) -> None:
    """Over the filters' range (wn 10-5000 rad/s, T 0.1-10 ms: 1-norms up to 2.5e5, far from
    normal) against a 40-digit reference: within 2e-14 of the largest entry (5.5e-15 was the worst
    of 400 random draws; scipy's expm reached 3.8e-13 on the same draws, and puts entries of
    4e-13 where the exact result has zeros)."""
    m = filter_matrix(10.0**log_wn, zeta, 10.0**log_T)
    e = expm(m)
    assert rel_err(e, reference(m)) < 2e-14
    assert e[3] == [0.0, 0.0, 0.0, 1.0] and e[2][:3] == [0.0, 0.0, 1.0]  # the input's rows, exactly


@given(st.lists(st.floats(-30.0, 30.0), min_size=1, max_size=5))
def test_a_diagonal_gives_the_exponentials_of_its_entries(diag: list[float]) -> None:
    """To within 3e-13 (measured over 40 000 draws: 1.2e-13 for negative entries, 1.4e-13 for
    positive ones): near the 1-norm theta_13 the Pade numerator p(x) is an alternating sum for
    x < 0, the denominator q(x) for x > 0, and either cancels by a factor of 30 to 100. The
    filters' matrices, balanced, lose far less (above)."""
    n = len(diag)
    e = expm([[diag[i] if i == j else 0.0 for j in range(n)] for i in range(n)])
    for i in range(n):
        assert math.isclose(e[i][i], math.exp(diag[i]), rel_tol=3e-13)
        assert all(e[i][j] == 0.0 for j in range(n) if j != i)


@given(st.floats(-5.0, 5.0), st.floats(-5.0, 5.0), st.floats(-5.0, 5.0))
def test_a_nilpotent_matrix_gives_its_finite_series(a: float, b: float, c: float) -> None:
    """exp of a strictly upper triangular 3x3 N is I + N + N^2/2 exactly in real arithmetic."""
    e = expm([[0.0, a, b], [0.0, 0.0, c], [0.0, 0.0, 0.0]])
    want = [[1.0, a, b + a * c / 2.0], [0.0, 1.0, c], [0.0, 0.0, 1.0]]
    for i in range(3):
        for j in range(3):
            assert math.isclose(e[i][j], want[i][j], rel_tol=1e-13, abs_tol=1e-13)


@pytest.mark.parametrize("bad", [[[1.0, 2.0]], [[math.nan]], [[1.0, math.inf], [0.0, 1.0]]])
def test_bad_matrices_are_refused(bad: list[list[float]]) -> None:
    with pytest.raises(ValueError):
        expm(bad)


_COEFS = (
    "from ecu_emulator.ecu.filters import CommandFilter\n"
    "f = CommandFilter(0.7, 1000.0, 1e-3, 'pfoh')\n"
    "print(' '.join(v.hex() for v in f.phi + f.g0 + f.g1))\n"
)


def _has_avx2() -> bool:
    try:
        return " avx2 " in Path("/proc/cpuinfo").read_text().replace("\n", " ")
    except OSError:
        return False


@pytest.mark.skipif(platform.machine() not in ("x86_64", "AMD64"), reason="OpenBLAS core types are x86 names")
def test_the_coefficients_do_not_depend_on_the_blas_kernel() -> None:
    cores = ["Sandybridge", "Haswell"] if _has_avx2() else ["Prescott", "Sandybridge"]
    out = set()
    for core in cores:
        env = {**os.environ, "OPENBLAS_CORETYPE": core}
        p = subprocess.run([sys.executable, "-c", _COEFS], env=env, capture_output=True, text=True, cwd=ROOT)
        assert p.returncode == 0, p.stderr
        out.add(p.stdout.strip())
    assert len(out) == 1, out
    f = CommandFilter(0.7, 1000.0, 1e-3, "pfoh")
    assert out == {" ".join(v.hex() for v in f.phi + f.g0 + f.g1)}
