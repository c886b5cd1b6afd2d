"""Percentiles of timing samples (microseconds), the one summary every real-time figure uses."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np


def percentiles(v: Sequence[float]) -> dict[str, float]:
    """``n``, ``p50``, ``p99``, ``max`` of ``v`` (NaN when empty)."""
    a = np.asarray(v, dtype=float)
    if a.size == 0:
        return {"n": 0, "p50": math.nan, "p99": math.nan, "max": math.nan}
    return {
        "n": int(a.size),
        "p50": float(np.percentile(a, 50)),
        "p99": float(np.percentile(a, 99)),
        "max": float(a.max()),
    }
