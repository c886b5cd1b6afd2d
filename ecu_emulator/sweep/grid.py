"""The grid of a sweep: axes parsed from the command line, the points (their cartesian product,
in a fixed order), and every point's key and seed.

A point's key is the canonical JSON of all its parameters (base seed included), so the same
command names the same points on every run and machine; its seed is the first 4 bytes of the
key's SHA-256: a deterministic function of (seed, point parameters). Each point also has a
bus-free reference run (same scenario, duration and quantization, no bus) whose ``osc_rms_m`` is
the oscillation yardstick (``envelope``).
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

# the axes a grid can span: (command-line name, Point field)
AXES: tuple[tuple[str, str], ...] = (
    ("--scenario", "scenario"),
    ("--duration", "duration"),
    ("--latency-ms", "latency_ms"),
    ("--loss", "loss"),
    ("--burst", "burst"),
    ("--quant-um", "quant_um"),
    ("--cmd-res-ua", "cmd_res_ua"),
    ("--ecu-period-ms", "ecu_period_ms"),
    ("--delay-comp", "delay_comp"),
)


class GridError(ValueError):
    """A grid value that cannot be used; the message names the option and the value."""


@dataclass(frozen=True, slots=True)
class Point:
    """One run of a sweep. ``None``: the scenario's / parameter set's own value."""

    scenario: str = "step"
    duration: float | None = None  # s
    latency_ms: float = 0.0  # every frame, both directions (BusOptions.latency_ms)
    loss: float = 0.0  # Bernoulli loss of PlantSensors on the way to the ECU
    burst: float | None = None  # Gilbert-Elliott loss rate of PlantSensors (mean burst burst_len)
    burst_len: float = 5.0  # frames, mean burst length of --burst
    quant_um: float | None = None  # position sensor resolution, um
    cmd_res_ua: float | None = None  # valve driver current resolution, uA
    ecu_period_ms: float | None = None  # ECU period T (the plant samples on it too), ms
    delay_comp: bool = True
    bus: bool = True  # False: the bus-free reference run
    backend: str = "sil"
    params: str = "default"
    observer: str = "PABESO"
    controller: str = "DBLF-CFBC"
    seed: int = 0

    def as_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @property
    def key(self) -> str:
        return json.dumps(self.as_dict(), sort_keys=True, separators=(",", ":"))

    @property
    def point_seed(self) -> int:
        return int.from_bytes(hashlib.sha256(self.key.encode()).digest()[:4], "big")

    def reference(self) -> Point:
        """The bus-free run of the same scenario, duration and quantization."""
        return dataclasses.replace(self, latency_ms=0.0, loss=0.0, burst=None, delay_comp=True, bus=False)


def _numbers(opt: str, text: str, ok: Callable[[float], bool], why: str) -> list[float]:
    out: list[float] = []
    for item in text.split(","):
        s = item.strip()
        try:
            v = float(s)
        except ValueError:
            raise GridError(f"{opt} {text!r}: {s!r} is not a number") from None
        if not math.isfinite(v) or not ok(v):
            raise GridError(f"{opt} {text!r}: {s} {why}")
        if v not in out:
            out.append(v)
    return out


def _switch(opt: str, text: str) -> list[bool]:
    words = {"on": True, "off": False, "true": True, "false": False, "1": True, "0": False}
    out: list[bool] = []
    for item in text.split(","):
        s = item.strip().lower()
        if s not in words:
            raise GridError(f"{opt} {text!r}: {item.strip()!r} is not on or off")
        if words[s] not in out:
            out.append(words[s])
    return out


def _names(opt: str, text: str) -> list[str]:
    out = [s.strip() for s in text.split(",") if s.strip()]
    if not out:
        raise GridError(f"{opt} {text!r}: no value")
    return list(dict.fromkeys(out))


def parse_axis(opt: str, text: str) -> list[Any]:
    """The values of one axis (comma-separated), checked; duplicates removed, order kept."""
    if opt == "--scenario":
        return _names(opt, text)
    if opt == "--delay-comp":
        return _switch(opt, text)
    if opt == "--duration":
        return _numbers(opt, text, lambda v: 0.0 < v <= 3600.0, "must be in (0, 3600] s")
    if opt == "--latency-ms":
        return _numbers(opt, text, lambda v: 0.0 <= v <= 1000.0, "must be in [0, 1000] ms")
    if opt == "--loss":
        return _numbers(opt, text, lambda v: 0.0 <= v <= 1.0, "must be a probability in [0, 1]")
    if opt == "--burst":
        return _numbers(opt, text, lambda v: 0.0 <= v < 1.0, "must be a loss rate in [0, 1)")
    if opt == "--quant-um":
        return _numbers(opt, text, lambda v: 0.0 <= v <= 1000.0, "must be in [0, 1000] um")
    if opt == "--cmd-res-ua":
        return _numbers(opt, text, lambda v: 0.0 <= v <= 10000.0, "must be in [0, 10000] uA")
    if opt == "--ecu-period-ms":
        return _numbers(opt, text, lambda v: 0.0 < v < 3.9, "must be in (0, 3.9) ms (the firmware's Q formats)")
    raise GridError(f"unknown axis {opt}")


@dataclass(frozen=True)
class Grid:
    """Axis values by Point field (an axis not given keeps the Point default), and the fixed
    fields every point shares."""

    axes: dict[str, list[Any]]
    fixed: dict[str, Any]

    def points(self) -> list[Point]:
        names = [f for _, f in AXES if f in self.axes]
        combos = itertools.product(*(self.axes[n] for n in names))
        return [Point(**self.fixed, **dict(zip(names, c, strict=True))) for c in combos]

    def spanned(self) -> list[str]:
        """The Point fields the grid spans (more than one value), in AXES order."""
        return [f for _, f in AXES if len(self.axes.get(f, ())) > 1]


def build_grid(values: dict[str, str | None], fixed: dict[str, Any]) -> Grid:
    """``values``: command-line text per axis option (``None``: not given)."""
    axes: dict[str, list[Any]] = {}
    for opt, fname in AXES:
        text = values.get(opt)
        if text is not None:
            axes[fname] = parse_axis(opt, text)
    return Grid(axes, fixed)


def unique_references(points: Sequence[Point]) -> list[Point]:
    return list(dict.fromkeys(p.reference() for p in points))
