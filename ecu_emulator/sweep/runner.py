"""One point of a sweep: the scenario, parameter set and bus options it stands for, the run, and
its record (what the store keeps and the tables show).

Record: ``key``, ``params`` (the Point), ``seed`` (the point's own), ``status`` (``ok``,
``diverged``: the run stopped early, e.g. ``PlantLimitError``; ``error``: an exception, its type
and message in ``error``), ``metrics`` (the summary ``aseha run --json`` prints, nested dicts
flattened to dotted keys, without the mode transitions, the bus-log path and the wall-clock
figures) and ``wall_s`` (kept apart: a timing, not a result, so equal seeds give equal rows).
"""

from __future__ import annotations

import dataclasses
import time
import traceback
from typing import Any

from ecu_emulator.bench.common import RunResult
from ecu_emulator.bench.over_bus import BusOptions
from ecu_emulator.config import ParamSet, load_params
from ecu_emulator.report.outputs import summary
from ecu_emulator.scenario import Scenario, load_scenario
from ecu_emulator.sweep.grid import Point

TIMING_KEYS = ("wall_s", "rtf")
DROPPED_KEYS = ("log", "modes.transitions", "out")


def burst_keywords(rate: float, mean_len: float) -> dict[str, object]:
    """Gilbert-Elliott (loss 0 in the good state, 1 in the bad) with long-run loss ``rate`` and
    bursts of ``mean_len`` frames on average: p_bg = 1 / mean_len, p_gb = rate p_bg / (1 - rate)."""
    p_bg = 1.0 / mean_len
    return {"burst_p_gb": min(1.0, rate * p_bg / (1.0 - rate)), "burst_p_bg": p_bg}


def build(p: Point) -> tuple[Scenario, ParamSet, BusOptions]:
    """The scenario, parameters and bus options of a point (bad names raise the loaders' errors)."""
    sc = load_scenario(p.scenario)
    changes: dict[str, Any] = {"seed": p.point_seed}
    if p.duration is not None:
        changes["duration"] = p.duration
    if p.quant_um is not None:
        pos = dataclasses.replace(sc.sensors.position, resolution=p.quant_um * 1e-6)
        changes["sensors"] = dataclasses.replace(sc.sensors, position=pos)
    if p.cmd_res_ua is not None:
        changes["command_resolution"] = p.cmd_res_ua * 1e-6
    sc = dataclasses.replace(sc, **changes)
    ps = load_params(p.params)
    ecu = dataclasses.replace(ps.ecu, delay_comp=p.delay_comp)
    if p.ecu_period_ms is not None:
        ecu = dataclasses.replace(ecu, T=round(p.ecu_period_ms * 1000.0) * 1e-6)
    ps = dataclasses.replace(ps, ecu=ecu)
    rx: dict[str, object] = {}
    if p.burst:
        from ecu_emulator.canbus import codec

        rx = {**burst_keywords(p.burst, p.burst_len), "burst_ids": codec.message(codec.PLANT_SENSORS).frame_id}
    opts = BusOptions(latency_ms=p.latency_ms, loss=p.loss, ecu_rx_faults=rx)
    return sc, ps, opts


def _flatten(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        name = f"{prefix}{k}"
        if name in DROPPED_KEYS:
            continue
        if isinstance(v, dict):
            out.update(_flatten(v, f"{name}."))
        else:
            out[name] = v
    return out


def run(p: Point) -> RunResult:
    sc, ps, opts = build(p)
    if not p.bus:
        from ecu_emulator.bench.no_bus import run_closed_loop

        return run_closed_loop(sc, ps, p.observer, p.controller, backend=p.backend)
    from ecu_emulator.bench.over_bus import run_over_bus

    return run_over_bus(sc, ps, p.observer, p.controller, p.backend, opts)


def run_point(p: Point) -> dict[str, Any]:
    """Run one point and return its record; never raises (an exception becomes ``error``)."""
    t0 = time.perf_counter()
    rec: dict[str, Any] = {"key": p.key, "params": p.as_dict(), "seed": p.point_seed}
    try:
        r = run(p)
    except Exception as exc:  # a failed point is recorded and the sweep goes on
        last = traceback.extract_tb(exc.__traceback__)[-1]
        where = f" ({last.filename.rsplit('/', 1)[-1]}:{last.lineno})"
        rec.update(status="error", error=f"{type(exc).__name__}: {exc}{where}", metrics={})
    else:
        m = _flatten(summary(r))
        for k in TIMING_KEYS:
            m.pop(k, None)
        rec.update(status="ok" if r.diverged is None else "diverged", error=r.diverged, metrics=m)
    rec["wall_s"] = time.perf_counter() - t0
    return rec
