"""The closed-loop bench with ideal sampling (no bus): plant + sensors + the ECU task.

At each ECU tick k (t = kT): sample the sensors, run the ECU task (``ecu.interface.EcuAlgorithm``: model terms,
observer, controller, observer propagation) on the measurement, and apply u_k to the plant
(zero-order hold). The plant integrates with ``scenario.plant_substeps`` RK4 steps per period.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import replace

from ecu_emulator.bench import host_c
from ecu_emulator.bench.common import RunResult, initial_state, reference
from ecu_emulator.bench.plant_c import make_plant, make_true_d_ext
from ecu_emulator.bench.trace_rows import new_row, set_ecu, to_trace
from ecu_emulator.config import ParamSet
from ecu_emulator.ecu.factory import make_ecu
from ecu_emulator.ecu.interface import Echo, TaskInput
from ecu_emulator.report.metrics import compute
from ecu_emulator.scenario import Scenario
from plant_sim.params import PlantParams
from plant_sim.plant import PlantLimitError
from plant_sim.sensors import Sensors
from plant_sim.third_order import ThirdOrderModel


def run_closed_loop(
    sc: Scenario,
    ps: ParamSet,
    observer: str = "PABESO",
    controller: str = "DBLF-CFBC",
    progress: Callable[[float], None] | None = None,
    backend: str = "mil",
) -> RunResult:
    T = ps.ecu.T
    n = round(sc.duration / T)
    fw = host_c.load()
    plant = make_plant(fw, sc.plant, sc.build_disturbances())  # RK4 in C where it builds: same doubles
    s0 = initial_state(sc)
    plant.set_state(s0)
    sensors = Sensors(sc.sensors, seed=sc.seed)
    # Ideal sampling: each command acts from its own sample on, for one period. The ECU is told so
    # by the echo (the previous slot's command, in effect for exactly one period) and assumes no
    # delay before the first echo, so it runs the paper's algorithm with nothing to compensate.
    ps = replace(ps, ecu=replace(ps.ecu, d0_us=0))
    T_us = round(T * 1e6)
    ecu = make_ecu(backend, ps, observer, controller)
    model = ThirdOrderModel(PlantParams())  # the ECU's nominal model: d_ext is what it must estimate
    d_ext_of = make_true_d_ext(fw, plant, model)
    # The ECU starts its estimate at the first measured position, on the reference's velocity and
    # acceleration (it commands the trajectory from t = 0) and with no disturbance estimate.
    m0 = sensors.sample(s0[0], s0[2], s0[3])
    r0 = reference(sc, 0.0)
    ecu.reset((m0.x_L, r0.v, r0.a, 0.0))
    sensors = Sensors(sc.sensors, seed=sc.seed)
    rows: list[list[float]] = []
    diverged: str | None = None
    wall0 = time.perf_counter()
    sub = sc.plant_substeps
    quantize = sc.command_quantizer()  # None: as sent
    for k in range(n):
        t = k * T
        s = plant.s
        meas = sensors.sample(s[0], s[2], s[3])
        ref = reference(sc, t)
        echo = Echo(k - 1, T_us) if k > 0 else None
        out = ecu.task(TaskInput(k, ref, k * T_us, meas, echo))
        try:
            plant.advance(out.u if quantize is None else quantize(out.u), T, sub)
        except PlantLimitError as exc:
            diverged = str(exc)
        # true state and true jerk-channel residual d_ext of eq. 6 (from the first RK4 stage)
        acc, d_ext = d_ext_of(t, s, out.u, plant.start_rate)
        row = new_row(t, s, acc, ref.x, out.u, d_ext)
        set_ecu(row, out)
        rows.append(row)
        if diverged:
            break
        if not math.isfinite(sum(plant.s) + sum(out.z)):
            diverged = f"non-finite state at t = {t + T:.4f} s"
            break
        if progress is not None and k % 200 == 0:
            progress((k + 1) / n)
    wall = time.perf_counter() - wall0
    tr = to_trace(rows)
    m = compute(tr, T, sc.step_window(), sc.force_step_window())
    sim = len(tr.t) * T
    m.update({"sim_s": sim, "wall_s": wall, "rtf": sim / wall if wall > 0 else math.inf})
    if progress is not None:
        progress(1.0)
    return RunResult(sc.name, ecu.observer, ecu.controller, ps.name, tr, m, diverged, backend)
