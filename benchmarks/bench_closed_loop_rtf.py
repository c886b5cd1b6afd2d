"""Real-time factor of one 6 s closed-loop run (MIL, default set, step scenario).

Prints the median wall time over N runs and the real-time factor 6 s / median; the goal is
>= 20x on this 2-core machine. Run: .venv/bin/python benchmarks/bench_closed_loop_rtf.py [N]
"""

from __future__ import annotations

import statistics
import sys
import time

from ecu_emulator.bench.no_bus import run_closed_loop
from ecu_emulator.config import DEFAULT
from ecu_emulator.scenario import BUILTIN


def main() -> None:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 7
    sc = BUILTIN["step"]
    walls = []
    for _ in range(n):
        t0 = time.perf_counter()
        r = run_closed_loop(sc, DEFAULT)
        walls.append(time.perf_counter() - t0)
    med = statistics.median(walls)
    print(f"closed loop MIL, {sc.duration:.0f} s step scenario, {n} runs")
    print(f"  wall time median {med * 1e3:.1f} ms (min {min(walls) * 1e3:.1f}, max {max(walls) * 1e3:.1f})")
    print(f"  real-time factor {sc.duration / med:.1f}x (goal >= 20x); loop-only rtf {r.metrics['rtf']:.1f}x")


if __name__ == "__main__":
    main()
