"""Where the points of a sweep run: on Dask distributed (a ``LocalCluster`` of one single-threaded
worker process per core by default, or an existing scheduler at ``tcp://HOST:PORT``), or serially
in this process (``serial``: debugging, and the benchmark's baseline). Each finished record is
handed to ``on_done`` at once (the store writes it); a point whose worker died is recorded as an
error and the others go on.

The SIL firmware is built once here, before any point is submitted
(``ecu.sil.build.build_host_library``); each worker process then finds it up to date (its make is
a no-op under the build's file lock) and loads its own copy (``ecu.sil.ffi.load_firmware``).
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable, Sequence
from typing import Any

from ecu_emulator.sweep.grid import GridError, Point
from ecu_emulator.sweep.runner import run_point

OnDone = Callable[[dict[str, Any]], None]


def _failed(p: Point, exc: BaseException) -> dict[str, Any]:
    return {
        "key": p.key,
        "params": p.as_dict(),
        "seed": p.point_seed,
        "status": "error",
        "error": f"{type(exc).__name__}: {exc}",
        "metrics": {},
        "wall_s": 0.0,
    }


def prepare(points: Sequence[Point]) -> None:
    """Build what the points need before any worker starts (the SIL firmware)."""
    if any(p.backend == "sil" for p in points):
        from ecu_emulator.ecu.sil.build import build_host_library

        build_host_library()


def default_workers() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def run_serial(points: Sequence[Point], on_done: OnDone) -> None:
    for p in points:
        on_done(run_point(p))


def run_dask(points: Sequence[Point], on_done: OnDone, address: str | None, workers: int | None = None) -> None:
    """On a new LocalCluster (``address`` None) or the scheduler at ``address``."""
    from dask.distributed import Client, LocalCluster, as_completed  # untyped: calls marked below

    cluster = None
    if address is None:
        cluster = LocalCluster(  # type: ignore[no-untyped-call]
            n_workers=workers or default_workers(),
            threads_per_worker=1,
            processes=True,
            dashboard_address=":0",
            silence_logs=logging.ERROR,
        )
        client = Client(cluster)  # type: ignore[no-untyped-call]
    else:
        try:
            client = Client(address, timeout=10)  # type: ignore[no-untyped-call]
        except (OSError, TimeoutError, ValueError) as exc:
            raise GridError(f"--dask {address}: cannot reach the scheduler: {exc}") from None
    try:
        futures = {
            client.submit(run_point, p, pure=False, key=f"aseha-point-{p.point_seed:08x}-{i}"): p
            for i, p in enumerate(points)
        }
        for fut in as_completed(futures):  # type: ignore[no-untyped-call]
            p = futures[fut]
            try:
                rec = fut.result()
            except Exception as exc:  # the worker died (KilledWorker) or could not run the task
                rec = _failed(p, exc)
            on_done(rec)
            fut.release()
    finally:
        client.close()  # type: ignore[no-untyped-call]
        if cluster is not None:
            cluster.close()


def execute(points: Sequence[Point], on_done: OnDone, dask: str, workers: int | None = None) -> None:
    """``dask``: "local" (LocalCluster), "serial", or a scheduler address."""
    prepare(points)
    if not points:
        return
    if dask == "serial":
        run_serial(points, on_done)
    elif dask == "local":
        run_dask(points, on_done, None, workers)
    else:
        run_dask(points, on_done, dask, workers)
