"""Sweep throughput: the same N points (6 s each by default, step scenario, SIL) on a Dask
LocalCluster of one single-threaded worker process per core, and serially in this process.

Prints points per minute for both, the cluster's start-up time, and the Dask overhead ratio

    overhead = T_dask x workers / T_serial      (1.0: perfect scaling; > 1: time lost)

with T_dask from the first submission to the last result (cluster start-up excluded; the workers'
imports and firmware loads included, as in a real sweep) and T_serial for the same points after a
warm-up run. The per-point wall times inside the workers against the serial ones split the loss
into core sharing (points run slower side by side) and Dask's own scheduling/transfer time.

    .venv/bin/python benchmarks/bench_sweep.py [--points 16] [--duration 6] [--workers N]
        [--backend sil|mil] [--json]
"""

from __future__ import annotations

import argparse
import itertools
import json
import logging
import time
from typing import Any

from ecu_emulator.sweep.execute import default_workers, prepare, run_serial
from ecu_emulator.sweep.grid import Point
from ecu_emulator.sweep.runner import run_point


def points(n: int, duration: float, backend: str) -> list[Point]:
    grid = itertools.product((0.0, 0.5, 1.0, 1.5, 2.0, 3.0, 5.0, 8.0), (0.0, 0.05, 0.2), (True, False))
    out = [
        Point(duration=duration, latency_ms=lat, loss=loss, delay_comp=comp, backend=backend)
        for lat, loss, comp in itertools.islice(grid, n)
    ]
    if len(out) < n:
        raise SystemExit(f"--points {n}: at most {len(out)}")
    return out


def on_dask(pts: list[Point], workers: int) -> dict[str, Any]:
    from dask.distributed import Client, LocalCluster, as_completed

    t0 = time.perf_counter()
    cluster = LocalCluster(
        n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=":0", silence_logs=logging.ERROR
    )
    client = Client(cluster)
    client.wait_for_workers(workers)
    started = time.perf_counter() - t0
    t1 = time.perf_counter()
    futures = [client.submit(run_point, p, pure=False) for p in pts]
    recs = [f.result() for f in as_completed(futures)]
    wall = time.perf_counter() - t1
    client.close()
    cluster.close()
    return {"start_s": started, "wall_s": wall, "point_wall_s": sum(r["wall_s"] for r in recs), "records": recs}


def serially(pts: list[Point]) -> dict[str, Any]:
    run_point(Point(duration=0.2, backend=pts[0].backend))  # warm-up: imports, firmware load
    recs: list[dict[str, Any]] = []
    t0 = time.perf_counter()
    run_serial(pts, recs.append)
    wall = time.perf_counter() - t0
    return {"wall_s": wall, "point_wall_s": sum(r["wall_s"] for r in recs), "records": recs}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=16)
    ap.add_argument("--duration", type=float, default=6.0)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--backend", default="sil", choices=("sil", "mil"))
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    workers = a.workers or default_workers()
    pts = points(a.points, a.duration, a.backend)
    prepare(pts)
    d = on_dask(pts, workers)
    s = serially(pts)
    failed = sum(r["status"] == "error" for r in d["records"] + s["records"])
    n = len(pts)
    res = {
        "points": n,
        "duration_s": a.duration,
        "backend": a.backend,
        "workers": workers,
        "cluster_start_s": d["start_s"],
        "dask_wall_s": d["wall_s"],
        "serial_wall_s": s["wall_s"],
        "dask_points_per_min": 60.0 * n / d["wall_s"],
        "dask_points_per_min_with_start": 60.0 * n / (d["wall_s"] + d["start_s"]),
        "serial_points_per_min": 60.0 * n / s["wall_s"],
        "overhead_ratio": d["wall_s"] * workers / s["wall_s"],
        "mean_point_s_on_dask": d["point_wall_s"] / n,
        "mean_point_s_serial": s["point_wall_s"] / n,
        "dask_own_s_per_point": (d["wall_s"] * workers - d["point_wall_s"]) / n,
        "failed": failed,
    }
    if a.json:
        print(json.dumps(res))
        return
    print(f"{n} points of {a.duration:g} s ({a.backend}), {workers} workers; {failed} failed")
    print(f"  LocalCluster start-up        {res['cluster_start_s']:8.1f} s")
    print(
        f"  Dask                         {res['dask_wall_s']:8.1f} s  {res['dask_points_per_min']:6.1f} points/min"
        f"  ({res['dask_points_per_min_with_start']:.1f} with start-up)"
    )
    serial = f"{res['serial_wall_s']:8.1f} s  {res['serial_points_per_min']:6.1f} points/min"
    print(f"  serial, one process          {serial}")
    print(f"  overhead ratio T_dask x workers / T_serial = {res['overhead_ratio']:.2f}")
    print(
        f"  per point: {res['mean_point_s_on_dask']:.2f} s inside a worker vs {res['mean_point_s_serial']:.2f} s "
        f"serially; Dask's own time {res['dask_own_s_per_point']:.2f} worker-s per point"
    )


if __name__ == "__main__":
    main()
