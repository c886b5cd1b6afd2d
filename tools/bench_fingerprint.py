#!/usr/bin/env python3
"""Fingerprints of the bench's behaviour: for each of a set of seeded runs (SIL and MIL, over the
bus with every timing, release, latency and fault kind, and bus-free), the sha256 of the bus log,
of the trace's float64 columns, of the metrics and of the run's figures (``extra``).

    python tools/bench_fingerprint.py                  # this tree, one line per run
    python tools/bench_fingerprint.py --tree DIR       # another checkout (a git worktree of an
                                                       # older commit), in a fresh interpreter

A change meant only to make the bench faster must leave every line the same: compare the output
of two trees with ``diff``. The pinned reference trace (tests/test_reference_trace.py) covers one
run per backend in the tests; this covers the fault, timing and release paths as well, in about
ten seconds per tree.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

DURATION_S = 0.6
# name -> BusOptions keywords
RUNS: dict[str, dict[str, Any]] = {
    "clean": {},
    "loss": {"loss": 0.2},
    "dropout": {"sensor_dropout": (0.3, 0.33)},
    "plant_busoff": {"plant_rx_faults": {"busoff_window_s": (0.3, 0.33)}},
    "plant_busoff_long": {"plant_rx_faults": {"busoff_window_s": (0.2, 0.45)}},  # the valve's fail-safe
    "latency": {"latency_ms": 0.3},
    "latency_valve": {"latency_us": {"ValveCommand": 700}},
    "compute": {"compute_us": 200},
    "timer": {"release": "timer"},
    "timer_compute": {"release": "timer", "compute_us": 300},
    "ecu_faults": {"ecu_rx_faults": {"reorder": 0.1, "duplicate": 0.1, "corrupt": 0.05, "latency_sigma_ms": 0.2}},
    "plant_faults": {"plant_rx_faults": {"loss": 0.3, "duplicate": 0.1, "reorder": 0.1}},
    "foreign": {"ecu_rx_faults": {"foreign_load": 0.2}},
    "babble": {"ecu_rx_faults": {"babble_hz": 200.0}},
    "short_hold": {"plant_hold_us": 1500, "loss": 0.3},
    "status_every_release": {"status_every": 1},
    "worst": {"timing": "worst"},
    "ideal": {"timing": "ideal"},
}
MIL_RUNS = ("clean", "loss", "plant_busoff_long", "ecu_faults", "timer")
COMPOUND_RUNS = ("clean", "plant_busoff_long", "ecu_faults")


def _digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()[:16]


def fingerprints() -> list[str]:
    import numpy as np

    from ecu_emulator.bench.no_bus import run_closed_loop
    from ecu_emulator.bench.over_bus import BusOptions, run_over_bus
    from ecu_emulator.config import DEFAULT
    from ecu_emulator.report.metrics import Trace
    from ecu_emulator.scenario import BUILTIN

    def trace(tr: Trace) -> str:
        cols = b"".join(np.ascontiguousarray(getattr(tr, c), dtype="<f8").tobytes() for c in Trace.COLUMNS)
        return _digest(cols)

    def as_json(d: dict[str, Any]) -> bytes:
        return json.dumps(d, sort_keys=True, default=str).encode()

    lines: list[str] = []
    for backend in ("sil", "mil"):
        for scenario in ("step", "compound"):
            sc = dataclasses.replace(BUILTIN[scenario], duration=DURATION_S)
            for name, kw in RUNS.items():
                if (backend == "mil" and name not in MIL_RUNS) or (
                    scenario == "compound" and name not in COMPOUND_RUNS
                ):
                    continue
                with tempfile.TemporaryDirectory() as d:
                    r = run_over_bus(sc, DEFAULT, backend=backend, opts=BusOptions(log_dir=Path(d), **kw))
                    log = _digest((Path(d) / "bus.log").read_bytes())
                metrics = {k: v for k, v in r.metrics.items() if k not in ("wall_s", "rtf")}
                extra = {k: v for k, v in r.extra.items() if k != "log"}  # the log's path is a temporary one
                lines.append(
                    f"{backend} {scenario} {name} log {log} trace {trace(r.trace)} "
                    f"metrics {_digest(as_json(metrics))} extra {_digest(as_json(extra))}"
                )
        r = run_closed_loop(dataclasses.replace(BUILTIN["step"], duration=DURATION_S), DEFAULT, backend=backend)
        lines.append(f"{backend} step bus-free trace {trace(r.trace)}")
    return lines


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--tree", type=Path, help="the checkout to fingerprint (default: this one)")
    a = ap.parse_args()
    if a.tree is not None:
        tree = a.tree.resolve()
        if not (tree / "ecu_emulator").is_dir():
            print(f"bench_fingerprint: {tree} is not a checkout of this project (no ecu_emulator/)", file=sys.stderr)
            return 2
        env = {**os.environ, "PYTHONPATH": str(tree)}
        script = Path(__file__).resolve()
        return subprocess.run([sys.executable, str(script)], cwd=tree, env=env, check=False).returncode
    for line in fingerprints():
        print(line, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
