"""``trace_rows.to_trace``: the rows of a run become a ``Trace`` column by column, with the same
doubles ``np.asarray`` would give (NaN, -0.0, numpy scalars and ints included), and a row of the
wrong width is refused instead of shifting every column after it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ecu_emulator.bench.trace_rows import new_row, to_trace
from ecu_emulator.report.metrics import Trace

N = len(Trace.COLUMNS)


def _rows() -> list[list[float]]:
    rng = np.random.default_rng(5)
    rows = [new_row(k * 1e-3, [*rng.normal(size=5)], float(rng.normal()), 1e-3 * k, -0.0, math.nan) for k in range(50)]
    rows[3][1] = np.float64(2.5)  # a numpy scalar, as a Python plant's state gives
    rows[4][2] = 7  # an int
    rows[5][3] = math.inf
    return rows


def test_to_trace_gives_asarray_doubles_bit_for_bit() -> None:
    rows = _rows()
    ref = np.asarray(rows, dtype=float).reshape(-1, N)
    tr = to_trace(rows)
    for i, c in enumerate(Trace.COLUMNS):
        col = getattr(tr, c)
        assert col.dtype == np.float64 and col.shape == (len(rows),)
        assert col.tobytes() == ref[:, i].tobytes(), c  # bits: NaN and -0.0 stay what they are


def test_to_trace_refuses_a_row_of_the_wrong_width() -> None:
    rows = _rows()
    rows[7] = rows[7][:-1]
    with pytest.raises(ValueError, match=f"{N} columns"):
        to_trace(rows)


def test_to_trace_of_no_rows_is_an_empty_trace() -> None:
    tr = to_trace([])
    assert all(getattr(tr, c).shape == (0,) for c in Trace.COLUMNS)
