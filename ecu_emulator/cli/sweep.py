"""``aseha sweep``: a grid of fault and scenario parameters, every point seeded from (seed, its
parameters), run on Dask (a LocalCluster by default) or serially; results, heatmaps and the
constraint-satisfaction envelope in ``--out DIR``; an interrupted sweep resumes from DIR.
See docs/fault-envelope.md."""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

from tqdm import tqdm

from ecu_emulator.cli.args import add_ecu_arguments, backend_of, out_dir

_AXIS_HELP = {
    "--scenario": "scenarios: built-in names or TOML files, comma-separated (default step)",
    "--duration": "simulated seconds per point (default: the scenario's)",
    "--latency-ms": "extra latency of every frame, each direction, ms (default 0)",
    "--loss": "Bernoulli loss of PlantSensors on its way to the ECU (default 0)",
    "--burst": "Gilbert-Elliott loss rate of PlantSensors, bursts of --burst-len frames (default: off)",
    "--quant-um": "position sensor resolution, um (default: the scenario's)",
    "--cmd-res-ua": "valve driver current resolution, uA (default: the scenario's)",
    "--ecu-period-ms": "ECU period T, ms; the plant samples on it (default: the parameter set's, 1 ms)",
    "--delay-comp": "the ECU's delay compensation: on, off or on,off (default on)",
}


def add_parser(sub: Any) -> None:
    s: argparse.ArgumentParser = sub.add_parser(
        "sweep", help="a grid of fault and scenario parameters, its heatmaps and envelope (Dask)"
    )
    defaults = {"--scenario": "step", "--latency-ms": "0", "--loss": "0", "--delay-comp": "on"}
    for opt, text in _AXIS_HELP.items():
        s.add_argument(opt, default=defaults.get(opt), metavar="V[,V...]", help=text)
    s.add_argument("--burst-len", type=float, default=5.0, help="mean burst length of --burst, frames (default 5)")
    s.add_argument("--params", default="default", help="printed | default | a TOML file")
    add_ecu_arguments(s, "sil: the firmware through cffi (default); mil: the float reference")
    s.add_argument(
        "--seed", type=int, default=0, help="base seed; each point's seed derives from it and its parameters"
    )
    s.add_argument("--out", required=True, help="output directory (also the resume state)")
    s.add_argument(
        "--dask",
        default="local",
        help="local (a LocalCluster, one process per core; default), serial (in this process), or tcp://HOST:PORT",
    )
    s.add_argument("--workers", type=int, default=None, help="LocalCluster workers (default: the cores)")
    s.add_argument("--no-plots", action="store_true", help="skip the heatmaps")
    s.set_defaults(func=cmd)


def _check(a: argparse.Namespace) -> Any:
    """The grid, after every check that can fail before a point runs (one line, exit 2)."""
    from ecu_emulator.bench.fault_plan import plan_faults
    from ecu_emulator.config import load_params
    from ecu_emulator.scenario import load_scenario
    from ecu_emulator.sweep.grid import AXES, GridError, build_grid

    if a.dask not in ("local", "serial") and "://" not in a.dask:
        raise GridError(f"--dask {a.dask!r}: expected local, serial or a scheduler address tcp://HOST:PORT")
    if a.workers is not None and a.workers < 1:
        raise GridError(f"--workers {a.workers}: must be >= 1")
    if not a.burst_len >= 1.0:
        raise GridError(f"--burst-len {a.burst_len}: must be >= 1 frame")
    backend = backend_of(a)
    fixed = {
        "backend": backend,
        "params": a.params,
        "observer": a.observer,
        "controller": a.controller,
        "seed": a.seed,
        "burst_len": a.burst_len,
    }
    grid = build_grid({opt: getattr(a, opt[2:].replace("-", "_")) for opt, _ in AXES}, fixed)
    for rate in grid.axes.get("burst", []):
        if rate > 0 and rate / (1.0 - rate) / a.burst_len > 1.0:
            raise GridError(
                f"--burst {rate:g} with --burst-len {a.burst_len:g}: needs rate / (1 - rate) <= burst length"
            )
    for name in grid.axes.get("scenario", ["step"]):
        plan_faults(load_scenario(name).faults)  # bad [[fault]] tables fail here
    load_params(a.params)
    return grid


def cmd(a: argparse.Namespace) -> int:
    from ecu_emulator.sweep import envelope as env_mod
    from ecu_emulator.sweep import table
    from ecu_emulator.sweep.execute import execute
    from ecu_emulator.sweep.grid import unique_references
    from ecu_emulator.sweep.heatmaps import write_heatmaps
    from ecu_emulator.sweep.store import Store

    grid = _check(a)
    out = out_dir(a.out)
    points = grid.points()
    refs = unique_references(points)
    store = Store(out)
    todo = [p for p in (*refs, *points) if p.key not in store]
    total = len(refs) + len(points)
    bar = tqdm(total=total, initial=total - len(todo), desc="sweep", unit="pt", file=sys.stderr, disable=None)
    failed = 0

    def on_done(rec: dict[str, Any]) -> None:
        nonlocal failed
        store.add(rec)
        failed += rec["status"] != "ok"
        bar.update(1)
        bar.set_postfix(failed=failed, refresh=False)

    t0 = time.perf_counter()
    try:
        execute(todo, on_done, a.dask, a.workers)
    except KeyboardInterrupt:
        bar.close()
        print(
            f"aseha sweep: interrupted; {len(store.records)} finished points are in {out}/points.jsonl, "
            "the same command resumes",
            file=sys.stderr,
        )
        return 130
    finally:
        bar.close()
    elapsed = time.perf_counter() - t0
    rows = table.rows(points, store.records)
    ref_rows = table.rows(refs, store.records)
    env = env_mod.envelope(rows)
    doc = {
        "grid": {k: v for k, v in grid.axes.items()},
        "fixed": grid.fixed,
        "oscillation": {
            "factor": table.OSC_FACTOR,
            "definition": "osc_rms_m > factor x osc_rms_m of the bus-free reference run (osc_ref_m)",
        },
        "references": ref_rows,
        "rows": rows,
    }
    table.write_csv(rows, out / "sweep.csv")
    table.write_json(doc, out / "sweep.json")
    table.write_json({"envelope": env}, out / "envelope.json")
    table.write_csv(env_mod.flat(env), out / "envelope.csv")
    env_mod.write_markdown(env, out / "envelope.md")
    figs = [] if a.no_plots else write_heatmaps(rows, out)
    n_bad = sum(r["status"] != "ok" for r in rows)
    verdicts = {v: sum(r["verdict"] == v for r in rows) for v in table.VERDICTS}
    print(
        f"{len(rows)} points ({len(todo)} run now in {elapsed:.1f} s on {a.dask}, {n_bad} failed) in {out}/: "
        f"sweep.csv, sweep.json, envelope.csv/json/md, {len(figs)} heatmaps"
    )
    print("verdicts: " + ", ".join(f"{k} {v}" for k, v in verdicts.items() if v))
    print(env_mod.markdown(env), end="")
    return 0


__all__ = ["add_parser", "cmd"]
