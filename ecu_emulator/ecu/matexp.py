"""The matrix exponential of a small matrix, in plain Python floats: the same doubles on every
machine.

The filters' discretization (``ecu.filters``) needs exp(M) of a 4 x 4 matrix, once per filter. It
used ``scipy.linalg.expm``, whose matrix products go through OpenBLAS; OpenBLAS picks its kernels
by CPU (AVX-512 or AVX2, say), and they round differently in the last bits. The MIL's reference
traces then depended on the machine they ran on (a SkylakeX kernel gave another trace than a
Haswell or Zen one, with the same libraries). Here every operation is a Python float + or *, in a
fixed order: IEEE 754 binary64, correctly rounded, with no fused multiply-add.

Method: scaling and squaring with the [13/13] Pade approximant (Higham, "The scaling and
squaring method for the matrix exponential revisited", SIAM J. Matrix Anal. Appl. 26 (2005),
Algorithm 2.3, the degree scipy uses for matrices of this size and norm): M is divided by 2^s
(exact) so that its 1-norm is at most theta_13 = 5.37, r = q(M)^-1 p(M) is solved by Gaussian
elimination with partial pivoting, and r is squared s times. Its accuracy is that of scipy's
for the filters' matrices (tests/test_matexp.py).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

Matrix = list[list[float]]

# Higham (2005), table 2.3 and eq. 2.9: the [13/13] Pade coefficients and the norm it serves
THETA_13 = 5.371920351148152
_B = (
    64764752532480000.0,
    32382376266240000.0,
    7771770303897600.0,
    1187353796428800.0,
    129060195264000.0,
    10559470521600.0,
    670442572800.0,
    33522128640.0,
    1323241920.0,
    40840800.0,
    960960.0,
    16380.0,
    182.0,
    1.0,
)


def _matmul(a: Matrix, b: Matrix) -> Matrix:
    n = len(a)
    out: Matrix = []
    for i in range(n):
        row = a[i]
        out_row = []
        for j in range(n):
            acc = 0.0
            for k in range(n):
                acc += row[k] * b[k][j]
            out_row.append(acc)
        out.append(out_row)
    return out


def _comb(terms: Sequence[tuple[float, Matrix]], n: int) -> Matrix:
    """sum of c * X over ``terms``, in their order."""
    out = [[0.0] * n for _ in range(n)]
    for c, x in terms:
        for i in range(n):
            oi, xi = out[i], x[i]
            for j in range(n):
                oi[j] += c * xi[j]
    return out


def _solve(a: Matrix, b: Matrix) -> Matrix:
    """X with a X = b: Gaussian elimination with partial pivoting (the first largest pivot)."""
    n = len(a)
    m = [a[i][:] + b[i][:] for i in range(n)]
    for col in range(n):
        piv = max(range(col, n), key=lambda r: abs(m[r][col]))
        if m[piv][col] == 0.0:
            raise ValueError("expm: the Pade denominator is singular")
        m[col], m[piv] = m[piv], m[col]
        p = m[col]
        for r in range(col + 1, n):
            f = m[r][col] / p[col]
            if f != 0.0:
                mr = m[r]
                for j in range(col, 2 * n):
                    mr[j] -= f * p[j]
    x = [[0.0] * n for _ in range(n)]
    for i in range(n - 1, -1, -1):
        for j in range(n):
            acc = m[i][n + j]
            for k in range(i + 1, n):
                acc -= m[i][k] * x[k][j]
            x[i][j] = acc / m[i][i]
    return x


def _balance(a: Matrix) -> list[float]:
    """Balance ``a`` in place by a diagonal similarity of powers of two (Parlett and Reinsch, the
    radix-2 iteration of LAPACK's dgebal): a <- D^-1 a D, every scaling exact. Returns D."""
    n = len(a)
    d = [1.0] * n
    done = False
    while not done:
        done = True
        for i in range(n):
            c = sum(abs(a[j][i]) for j in range(n) if j != i)
            r = sum(abs(a[i][j]) for j in range(n) if j != i)
            if c == 0.0 or r == 0.0:
                continue
            total, f = c + r, 1.0
            while c < r / 2.0:  # c and r become c f and r / f: c is tracked as c f^2
                c, f = c * 4.0, f * 2.0
            while c >= r * 2.0:
                c, f = c / 4.0, f / 2.0
            if (c + r) / f < 0.95 * total:  # the new c f + r / f: at least 5 % smaller
                done = False
                d[i] *= f
                for j in range(n):
                    a[i][j] /= f
                    a[j][i] *= f
    return d


def norm1(m: Sequence[Sequence[float]]) -> float:
    """The largest column sum of absolute values."""
    n = len(m)
    return max((sum(abs(m[i][j]) for i in range(n)) for j in range(n)), default=0.0)


def expm(m: Sequence[Sequence[float]]) -> Matrix:
    """exp(``m``) for a square matrix of finite floats (a few rows: it is O(n^3) Python).

    @param m  the matrix, rows of floats
    @return   exp(m) as rows of floats
    @raise ValueError for a matrix that is not square or not finite
    Scaling and overflow behaviour: m / 2^s with s the smallest integer >= 0 making the 1-norm
    at most THETA_13 (a power of two: exact); a result too large for a double overflows to inf.
    """
    n = len(m)
    if any(len(r) != n for r in m):
        raise ValueError("expm needs a square matrix")
    a = [[float(v) for v in r] for r in m]
    if not all(math.isfinite(v) for r in a for v in r):
        raise ValueError("expm needs finite entries")
    d = _balance(a)
    nrm = norm1(a)
    s = max(0, math.frexp(nrm / THETA_13)[1]) if nrm > THETA_13 else 0  # nrm / 2^s <= THETA_13
    scale = math.ldexp(1.0, -s)
    x = [[v * scale for v in r] for r in a]
    eye = [[1.0 if i == j else 0.0 for j in range(n)] for i in range(n)]
    b = _B
    x2 = _matmul(x, x)
    x4 = _matmul(x2, x2)
    x6 = _matmul(x4, x2)
    u_in = _comb(((b[13], x6), (b[11], x4), (b[9], x2)), n)
    u = _matmul(x, _comb(((1.0, _matmul(x6, u_in)), (b[7], x6), (b[5], x4), (b[3], x2), (b[1], eye)), n))
    v_in = _comb(((b[12], x6), (b[10], x4), (b[8], x2)), n)
    v = _comb(((1.0, _matmul(x6, v_in)), (b[6], x6), (b[4], x4), (b[2], x2), (b[0], eye)), n)
    e = _solve(_comb(((1.0, v), (-1.0, u)), n), _comb(((1.0, v), (1.0, u)), n))
    for _ in range(s):
        e = _matmul(e, e)
    return [[e[i][j] * d[i] / d[j] for j in range(n)] for i in range(n)]  # D exp(D^-1 m D) D^-1
