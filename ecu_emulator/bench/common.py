"""What both benches (no bus, over the bus) share: the scenario's reference trajectory, the
initial state, the true disturbance d_ext the observer has to estimate, and the result of a run."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from ecu_emulator.ecu.interface import Reference
from ecu_emulator.report.metrics import Trace
from ecu_emulator.scenario import Scenario
from plant_sim.plant import Plant, equilibrium_state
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
    plant: Plant, model: ThirdOrderModel, t: float, s: Sequence[float], u_cmd: float, rate: Sequence[float]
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
