"""The plant's fixed-step RK4 against scipy.integrate.solve_ivp at equal accuracy on the same run.

1. Record the valve command of a 6 s closed-loop run (default set, step scenario).
2. Replay it open loop (zero-order hold per 1 ms period) with: our RK4 at the bench default (2
   substeps), a fine reference (RK4, 64 substeps), and solve_ivp (RK45 and DOP853), which must restart
   at each period because u jumps there. solve_ivp's rtol is lowered until its maximum position error
   against the reference is no larger than ours; then the wall times are compared.
Prints medians over N repetitions and the ratio solve_ivp / ours, measured in the same run.
Run: .venv/bin/python benchmarks/bench_plant_integrator.py [N]
"""

from __future__ import annotations

import statistics
import sys
import time
from collections.abc import Callable

import numpy as np
from scipy.integrate import solve_ivp

from ecu_emulator.bench.common import initial_state
from ecu_emulator.bench.no_bus import run_closed_loop
from ecu_emulator.config import DEFAULT
from ecu_emulator.scenario import BUILTIN
from plant_sim.plant import Plant

T = DEFAULT.ecu.T


def replay_rk4(u: np.ndarray, substeps: int) -> np.ndarray:
    sc = BUILTIN["step"]
    p = Plant(sc.plant, sc.build_disturbances())
    p.set_state(initial_state(sc))
    xs = np.empty(len(u))
    for k, uk in enumerate(u):
        p.advance(float(uk), T, substeps)
        xs[k] = p.s[0]
    return xs


def replay_ivp(u: np.ndarray, method: str, rtol: float) -> np.ndarray:
    sc = BUILTIN["step"]
    p = Plant(sc.plant, sc.build_disturbances())
    s = np.array(initial_state(sc))
    xs = np.empty(len(u))
    for k, uk in enumerate(u):
        uu = float(uk)
        sol = solve_ivp(
            lambda t, y, uu=uu: p.rhs(t, y, uu),
            (k * T, (k + 1) * T),
            s,
            method=method,
            rtol=rtol,
            atol=rtol * np.array([1e-3, 1e-2, 1e6, 1e6, 1e-3]),
        )
        s = sol.y[:, -1]
        xs[k] = s[0]
    return xs


def timed(f: Callable[[], np.ndarray], n: int) -> tuple[float, np.ndarray]:
    walls, out = [], np.empty(0)
    for _ in range(n):
        t0 = time.perf_counter()
        out = f()
        walls.append(time.perf_counter() - t0)
    return statistics.median(walls), out


def main() -> None:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 3
    u = run_closed_loop(BUILTIN["step"], DEFAULT).trace.u
    ref = replay_rk4(u, 64)
    t_ours, ours = timed(lambda: replay_rk4(u, 2), n)
    err_ours = float(np.max(np.abs(ours - ref)))
    print(f"plant replay of a 6 s run ({len(u)} periods of {T * 1e3:.0f} ms), medians of {n}")
    print(f"  RK4, 2 substeps     : {t_ours * 1e3:8.1f} ms, max |x error| {err_ours:.2e} m")
    for method in ("RK45", "DOP853"):
        rtol = 1e-3
        while True:
            x = replay_ivp(u, method, rtol)
            err = float(np.max(np.abs(x - ref)))
            if err <= err_ours or rtol < 1e-13:
                break
            rtol /= 10.0
        t_ivp, _ = timed(lambda m=method, r=rtol: replay_ivp(u, m, r), n)
        print(
            f"  solve_ivp {method:<7}: {t_ivp * 1e3:8.1f} ms, max |x error| {err:.2e} m at rtol {rtol:.0e}"
            f"  -> ratio solve_ivp/RK4 = {t_ivp / t_ours:.1f}x"
        )


if __name__ == "__main__":
    main()
