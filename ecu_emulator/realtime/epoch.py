"""The instant both processes of the real-time bench call slot 0 (CLOCK_REALTIME us).

``--epoch`` takes a number (Unix time in seconds), ``stdin`` (the process prints ``ready`` on
stdout once its bus is open and reads the epoch as one line from stdin: how ``aseha run
--realtime`` starts the pair), or nothing: the plant starts at the next whole second, and the ECU
takes the whole second of the first sample it receives, so the ECU must be started first.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable

from ecu_emulator.realtime.clock import realtime_us
from ecu_emulator.scenario import ScenarioError

EpochSource = Callable[[], int]


class EpochError(ScenarioError):
    """An epoch that cannot be used (malformed, or already past when the process was ready)."""


def parse_epoch(spec: str | None) -> EpochSource | None:
    """The epoch source of an ``--epoch`` value; None: the node's default (see the module)."""
    if spec is None:
        return None
    if spec == "stdin":
        return _from_stdin
    try:
        v = float(spec)
    except ValueError:
        raise EpochError(f"--epoch {spec!r}: expected Unix time in seconds, or 'stdin'") from None
    if not math.isfinite(v) or v <= 0:
        raise EpochError(f"--epoch {spec!r}: expected a positive Unix time in seconds")
    us = round(v * 1e6)
    return lambda: us


def _from_stdin() -> int:
    print("ready", flush=True)
    line = sys.stdin.readline()
    try:
        return round(float(line) * 1e6)
    except ValueError:
        raise EpochError(f"epoch on stdin: expected Unix time in seconds, got {line.strip()!r}") from None


def next_whole_second() -> int:
    return (realtime_us() // 1_000_000 + 1) * 1_000_000


def check_not_past(epoch_us: int, what: str) -> None:
    late = realtime_us() - epoch_us
    if late > 100_000:
        raise EpochError(f"{what} was ready {late / 1e6:.3f} s after the epoch: give a later --epoch")
