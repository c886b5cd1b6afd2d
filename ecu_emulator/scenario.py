"""The one scenario format of the bench: built-in names or a TOML file.

A scenario fixes what the ECU does not know: duration, reference trajectory, disturbances, plant
options, sensors, initial state and seed. TOML layout (every key optional, defaults as below)::

    name = "my-case"
    duration = 6.0            # s
    seed = 0
    start = "trajectory"      # "trajectory" (x = x_d(0), v = x_d'(0), balanced) | "rest"
    plant_substeps = 2        # RK4 steps per ECU period
    [reference]               # x_d = amplitude * sin(2 pi freq t)
    amplitude = 0.05
    freq_hz = 0.5
    [[disturbance]]           # any number of these; they add up per channel
    channel = "jerk"          # "jerk" (m/s^3, a chamber flow) | "force" (N on the sprung mass)
    kind = "step"             # "step" | "sine" | "noise"
    amplitude = 10.0          # step/sine amplitude, noise sigma
    t_on = 1.0                # step
    t_off = 5.0               # step
    freq_hz = 0.2             # sine
    phase = 0.0               # sine
    hold = 0.001              # noise hold, s
    [plant]                   # any PlantParams field, e.g. leakage = "physical", u_max = 0.02
    [sensors]
    position_resolution = 0.0 # m
    position_noise = 0.0      # m
    pressure_resolution = 0.0 # Pa
    pressure_noise = 0.0      # Pa

A wrong or unknown field raises ``ScenarioError`` naming it.

Built-ins: ``step`` and ``compound`` (the paper's jerk-channel disturbances of section 5), ``none``,
``force-step`` (8 kN), ``physical-leakage`` (the step with the physical leakage form), and the
force steps of the paper's companion tables (``aseha paper``): ``force+5kN``, ``force-5kN`` and
``force-15kN``, a force of +5, -5 or -15 kN on the sprung mass from 1 s to 5 s of a 6 s run, ideal
sensors. A positive force pushes the sprung mass down (it adds to the load, as a payload would); a
negative one lifts it. In eq. 6 a force F is no jerk-channel step of its own: it enters through the
leakage, which carries the load force, as ``d_ext = -cl F / m`` (about -7.5e-3 m/s^3 per N at
mid-stroke, ``force_step_window``), plus an impulse at each edge.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from plant_sim.disturbance import Disturbances, Noise, Profile, Sine, Step, Sum, Zero
from plant_sim.params import PlantParams
from plant_sim.sensors import SensorSpec, SensorSuite
from plant_sim.third_order import ThirdOrderModel


class ScenarioError(ValueError):
    """A scenario that cannot be run; the message names the offending field."""


@dataclass(frozen=True, slots=True)
class DisturbanceSpec:
    channel: str = "jerk"
    kind: str = "step"
    amplitude: float = 0.0
    t_on: float = 0.0
    t_off: float = math.inf
    freq_hz: float = 0.0
    phase: float = 0.0
    hold: float = 1e-3


@dataclass(frozen=True)
class Scenario:
    name: str = "step"
    duration: float = 6.0
    seed: int = 0
    start: str = "trajectory"
    plant_substeps: int = 2
    ref_amplitude: float = 0.05
    ref_freq_hz: float = 0.5
    disturbances: tuple[DisturbanceSpec, ...] = ()
    plant: PlantParams = field(default_factory=PlantParams)
    sensors: SensorSuite = field(default_factory=SensorSuite)

    def build_disturbances(self) -> Disturbances:
        chans: dict[str, list[Profile]] = {"jerk": [], "force": []}
        for i, d in enumerate(self.disturbances):
            prof: Profile
            if d.kind == "step":
                prof = Step(d.amplitude, d.t_on, d.t_off)
            elif d.kind == "sine":
                prof = Sine(d.amplitude, d.freq_hz, d.phase)
            elif d.kind == "noise":
                prof = Noise(d.amplitude, seed=self.seed * 1000 + i, hold=d.hold, duration=self.duration + 1.0)
            else:  # validated on load
                raise ScenarioError(f"disturbance[{i}].kind: {d.kind!r}")
            chans[d.channel].append(prof)

        def one(ps: list[Profile]) -> Profile:
            return Zero() if not ps else ps[0] if len(ps) == 1 else Sum(tuple(ps))

        return Disturbances(jerk=one(chans["jerk"]), force=one(chans["force"]))

    def step_window(self) -> tuple[float, float, float] | None:
        """(t_on, t_off, amplitude) of the first jerk step, for the convergence metrics."""
        for d in self.disturbances:
            if d.channel == "jerk" and d.kind == "step":
                return d.t_on, min(d.t_off, self.duration), d.amplitude
        return None

    def force_step_window(self) -> tuple[float, float, float] | None:
        """(t_on, t_off, D) of the first force step, D its image in eq. 6's jerk channel at
        mid-stroke, ``-cl(0) F / m`` (m/s^3): the scale of the convergence metrics, which then judge
        the estimate z4 against the true d_ext (``metrics.step_metrics``, target ``d_ext``)."""
        for d in self.disturbances:
            if d.channel == "force" and d.kind == "step":
                D = -ThirdOrderModel(self.plant).cl(0.0) * d.amplitude / self.plant.m_L
                return d.t_on, min(d.t_off, self.duration), D
        return None


def _paper_step() -> tuple[DisturbanceSpec, ...]:
    return (DisturbanceSpec("jerk", "step", 10.0, 1.0, 5.0),)


def _paper_compound() -> tuple[DisturbanceSpec, ...]:
    return (DisturbanceSpec("jerk", "sine", 3.0, freq_hz=0.2), DisturbanceSpec("jerk", "noise", 0.1, hold=1e-3))


def _force_step(newton: float) -> tuple[DisturbanceSpec, ...]:
    return (DisturbanceSpec("force", "step", newton, 1.0, 5.0),)


# the force steps of the paper's companion tables (aseha paper), 1 s to 5 s of a 6 s run
COMPANION_FORCE_STEPS: dict[str, float] = {"force+5kN": 5000.0, "force-5kN": -5000.0, "force-15kN": -15000.0}


BUILTIN: dict[str, Scenario] = {
    "step": Scenario("step", disturbances=_paper_step()),
    "compound": Scenario("compound", disturbances=_paper_compound()),
    "none": Scenario("none"),
    "force-step": Scenario("force-step", disturbances=(DisturbanceSpec("force", "step", 8000.0, 1.0, 5.0),)),
    "physical-leakage": Scenario("physical-leakage", disturbances=_paper_step(), plant=PlantParams(leakage="physical")),
    **{name: Scenario(name, disturbances=_force_step(f)) for name, f in COMPANION_FORCE_STEPS.items()},
}


def _num(where: str, v: Any, *, positive: bool = False, integer: bool = False) -> Any:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise ScenarioError(f"{where}: expected a number, got {v!r}")
    if integer and not isinstance(v, int):
        raise ScenarioError(f"{where}: expected an integer, got {v!r}")
    if not math.isfinite(float(v)) and not where.endswith("t_off"):
        raise ScenarioError(f"{where}: must be finite, got {v!r}")
    if positive and v <= 0:
        raise ScenarioError(f"{where}: must be > 0, got {v!r}")
    return v if integer else float(v)


def _check_keys(where: str, data: dict[str, Any], known: set[str]) -> None:
    for k in data:
        if k not in known:
            raise ScenarioError(f"{where}unknown field {k!r} (known: {', '.join(sorted(known))})")


def scenario_from_dict(data: dict[str, Any], default_name: str = "custom") -> Scenario:
    top = {"name", "duration", "seed", "start", "plant_substeps", "reference", "disturbance", "plant", "sensors"}
    _check_keys("", data, top)
    name = data.get("name", default_name)
    if not isinstance(name, str):
        raise ScenarioError(f"name: expected a string, got {name!r}")
    duration = _num("duration", data.get("duration", 6.0), positive=True)
    seed = _num("seed", data.get("seed", 0), integer=True)
    start = data.get("start", "trajectory")
    if start not in ("trajectory", "rest"):
        raise ScenarioError(f"start: {start!r} is not 'trajectory' or 'rest'")
    substeps = _num("plant_substeps", data.get("plant_substeps", 2), positive=True, integer=True)
    ref = data.get("reference", {})
    if not isinstance(ref, dict):
        raise ScenarioError("reference: must be a table")
    _check_keys("reference: ", ref, {"amplitude", "freq_hz"})
    amp = _num("reference.amplitude", ref.get("amplitude", 0.05))
    if abs(amp) > 0.08:
        raise ScenarioError(f"reference.amplitude: {amp} m leaves the +-0.08 m working stroke")
    freq = _num("reference.freq_hz", ref.get("freq_hz", 0.5))
    dists = []
    raw = data.get("disturbance", [])
    if not isinstance(raw, list):
        raise ScenarioError("disturbance: must be an array of tables ([[disturbance]])")
    dkeys = {f.name for f in fields(DisturbanceSpec)}
    for i, d in enumerate(raw):
        w = f"disturbance[{i}]"
        if not isinstance(d, dict):
            raise ScenarioError(f"{w}: must be a table")
        _check_keys(f"{w}: ", d, dkeys)
        ch = d.get("channel", "jerk")
        if ch not in ("jerk", "force"):
            raise ScenarioError(f"{w}.channel: {ch!r} is not 'jerk' or 'force'")
        kind = d.get("kind", "step")
        if kind not in ("step", "sine", "noise"):
            raise ScenarioError(f"{w}.kind: {kind!r} is not 'step', 'sine' or 'noise'")
        vals = {k: _num(f"{w}.{k}", v, positive=(k == "hold")) for k, v in d.items() if k not in ("channel", "kind")}
        dists.append(DisturbanceSpec(channel=ch, kind=kind, **vals))
    plant_data = data.get("plant", {})
    if not isinstance(plant_data, dict):
        raise ScenarioError("plant: must be a table")
    pkeys = {f.name for f in fields(PlantParams)}
    _check_keys("plant: ", plant_data, pkeys)
    pvals: dict[str, Any] = {}
    for k, v in plant_data.items():
        if k == "leakage":
            if v not in ("remark2", "physical"):
                raise ScenarioError(f"plant.leakage: {v!r} is not 'remark2' or 'physical'")
            pvals[k] = v
        else:
            pvals[k] = _num(f"plant.{k}", v, positive=k not in ("P_0", "tau_sv"))
    sens = data.get("sensors", {})
    if not isinstance(sens, dict):
        raise ScenarioError("sensors: must be a table")
    skeys = {"position_resolution", "position_noise", "pressure_resolution", "pressure_noise"}
    _check_keys("sensors: ", sens, skeys)
    sv = {k: _num(f"sensors.{k}", v) for k, v in sens.items()}
    for k, v in sv.items():
        if v < 0:
            raise ScenarioError(f"sensors.{k}: must be >= 0, got {v}")
    suite = SensorSuite(
        SensorSpec(sv.get("position_resolution", 0.0), sv.get("position_noise", 0.0)),
        SensorSpec(sv.get("pressure_resolution", 0.0), sv.get("pressure_noise", 0.0)),
    )
    return Scenario(name, duration, seed, start, substeps, amp, freq, tuple(dists), PlantParams(**pvals), suite)


def load_scenario(spec: str) -> Scenario:
    """A built-in name (``BUILTIN``: step, compound, none, force-step, physical-leakage, force+5kN,
    force-5kN, force-15kN) or a TOML file path."""
    if spec in BUILTIN:
        return BUILTIN[spec]
    path = Path(spec)
    if not path.is_file():
        raise ScenarioError(f"--scenario {spec!r}: not a built-in ({', '.join(BUILTIN)}) nor a file")
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from exc
    try:
        return scenario_from_dict(data, default_name=path.stem)
    except ScenarioError as exc:
        raise ScenarioError(f"{path}: {exc}") from None
