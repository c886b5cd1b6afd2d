"""Building a ``metrics.Trace`` sample by sample, the one layout both benches (ideal sampling and
over the bus) write: the plant's true state at a sampling instant, then the ECU's output computed
from that sample (NaN until it exists)."""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import numpy as np

from ecu_emulator.ecu.interface import EcuOutput
from ecu_emulator.report.metrics import Trace

_COL = {c: i for i, c in enumerate(Trace.COLUMNS)}
_K, _Z1, _W, _WD, _PL, _CL = _COL["k"], _COL["z1"], _COL["w"], _COL["w_d"], _COL["P_L"], _COL["clamped"]
_MODE = _COL["mode"]
ACC, D_EXT = _COL["a"], _COL["d_ext"]  # the columns a bench may fill in after new_row


def new_row(t: float, s: Sequence[float], acc: float, xd: float, u: float, d_ext: float) -> list[float]:
    """The plant's part of one row (columns of ``Trace.COLUMNS``); the ECU's part is NaN."""
    nan = math.nan
    return [t, s[0], s[1], acc, s[2], s[3], xd, s[0] - xd, nan, u, nan, nan, nan, nan, nan, nan, nan, d_ext, 0.0, nan]


def set_ecu(row: list[float], out: EcuOutput) -> None:
    """Fill in what the ECU computed from this row's sample."""
    row[_K] = out.k
    row[_Z1 : _Z1 + 4] = out.z
    row[_W], row[_WD], row[_PL], row[_CL] = out.w, out.w_d, out.P_L, float(out.clamped)
    row[_MODE] = float(out.mode)


def to_trace(rows: Sequence[Sequence[float]]) -> Trace:
    """The rows as a ``Trace``, each a row of ``Trace.COLUMNS``. ``np.fromiter`` over the rows'
    values in turn converts them as ``np.asarray`` would (the same doubles), without its search
    for the nesting's shape: about a quarter less per row."""
    n = len(Trace.COLUMNS)
    if any(len(r) != n for r in rows):
        raise ValueError(f"every trace row has {n} columns")
    flat = np.fromiter(itertools.chain.from_iterable(rows), dtype=float, count=len(rows) * n)
    mat = flat.reshape(-1, n)
    return Trace(**{c: mat[:, i].copy() for i, c in enumerate(Trace.COLUMNS)})


def set_status(row: list[float], mode: int, k: float, z4: float, w: float) -> None:
    """Fill in what the ECU last reported on the bus (EcuStatus1/2) at this row's instant: the
    real-time bench's plant process sees the ECU only through its frames."""
    row[_K] = k
    row[_Z1 + 3] = z4
    row[_W] = w
    row[_MODE] = float(mode)
