"""The closed-loop bench with ideal sampling (no bus): plant + sensors + the ECU task.

At each ECU tick k (t = kT): sample the sensors, run the ECU task (``ecu_algorithm``: model terms,
observer, controller, observer propagation) on the measurement, and apply u_k to the plant
(zero-order hold). The plant integrates with ``scenario.plant_substeps`` RK4 steps per period.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from ecu_emulator.config import ParamSet
from ecu_emulator.ecu_algorithm import make_ecu
from ecu_emulator.metrics import Trace, compute
from ecu_emulator.reference.controllers import Reference
from ecu_emulator.scenario import Scenario
from ecu_emulator.trace_rows import new_row, set_ecu, to_trace
from plant_sim.params import PlantParams
from plant_sim.plant import Plant, PlantLimitError, equilibrium_state
from plant_sim.sensors import Sensors
from plant_sim.third_order import ThirdOrderModel


def reference(sc: Scenario, t: float) -> Reference:
    A, w = sc.ref_amplitude, 2.0 * math.pi * sc.ref_freq_hz
    s, c = math.sin(w * t), math.cos(w * t)
    return Reference(A * s, A * w * c, -A * w * w * s, -A * w * w * w * c)


@dataclass
class RunResult:
    scenario: str
    observer: str
    controller: str
    params: str
    trace: Trace
    metrics: dict[str, float]
    diverged: str | None  # why the run stopped early, None if it completed
    backend: str = "mil"
    extra: dict[str, Any] = field(default_factory=dict)  # bus figures etc. (added to the summary)


def true_d_ext(
    plant: Plant, model: ThirdOrderModel, t: float, s: list[float], u_cmd: float, rate: tuple[float, ...]
) -> tuple[float, float]:
    """(acceleration, d_ext): the plant's jerk minus what the ECU's nominal eq. 6 model predicts from
    the true state and the applied current, i.e. the disturbance the observer has to estimate."""
    p = plant.p
    acc = rate[1]
    jerk = plant.jerk_from_rate(t, rate)
    tt = model.terms(s[0], s[2], s[3])
    u = s[4] if p.tau_sv > 0.0 else min(max(u_cmd, -p.u_max), p.u_max)
    return acc, jerk - (tt.alpha_h * s[1] + tt.beta_h * acc + tt.gamma(u) * u + tt.d_phy)


def initial_state(sc: Scenario) -> list[float]:
    r = reference(sc, 0.0)
    if sc.start == "trajectory":
        return equilibrium_state(sc.plant, r.x, r.v, r.a)
    return equilibrium_state(sc.plant, r.x, 0.0, 0.0)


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
    plant = Plant(sc.plant, sc.build_disturbances())
    s0 = initial_state(sc)
    plant.set_state(s0)
    sensors = Sensors(sc.sensors, seed=sc.seed)
    ecu = make_ecu(backend, ps, observer, controller)
    model = ThirdOrderModel(PlantParams())  # the ECU's nominal model: d_ext is what it must estimate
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
    for k in range(n):
        t = k * T
        s = plant.s
        meas = sensors.sample(s[0], s[2], s[3])
        ref = reference(sc, t)
        out = ecu.step(t, ref, meas)
        try:
            plant.advance(out.u, T, sub)
        except PlantLimitError as exc:
            diverged = str(exc)
        # true state and true jerk-channel residual d_ext of eq. 6 (from the first RK4 stage)
        acc, d_ext = true_d_ext(plant, model, t, s, out.u, plant.start_rate)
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
    m = compute(tr, T, sc.step_window())
    sim = len(tr.t) * T
    m.update({"sim_s": sim, "wall_s": wall, "rtf": sim / wall if wall > 0 else math.inf})
    if progress is not None:
        progress(1.0)
    return RunResult(sc.name, ecu.observer, ecu.controller, ps.name, tr, m, diverged, backend)
