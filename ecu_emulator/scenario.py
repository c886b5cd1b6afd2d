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
    [valve]
    command_resolution = 0.0  # A: the valve driver applies round(u / q) q (0: the DBC's 1 nA)
    [[fault]]                 # any number of these: CAN faults of the bench's bus (docs/fault-injection.md)
    kind = "loss"             # see FAULT_KINDS: latency, jitter, loss, burst_loss, corruption, duplicate,
                              # reorder, frozen_counter, skipped_counter, busoff, foreign, babble
    stream = "PlantSensors"   # a DBC message (at its receiver), or a node ("ECU", "PLANT": every frame it
                              # receives; busoff: the node is off the bus); none for foreign and babble
    window = [1.0, 2.0]       # s, optional: the fault acts on frames that reach it in [t0, t1)
    p = 0.05                  # the kind's parameters (FAULT_KINDS)

A wrong or unknown field raises ``ScenarioError`` naming it. The ``[[fault]]`` tables are checked
here for their fields and value types and ranges; their stream names against the DBC when a bench
builds them (``bench/fault_plan.py``), before the run starts.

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
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from plant_sim.disturbance import Disturbances, Noise, Profile, Sine, Step, Sum, Zero
from plant_sim.params import PlantParams
from plant_sim.sensors import SensorSpec, SensorSuite
from plant_sim.third_order import ThirdOrderModel


class ScenarioError(ValueError):
    """A scenario that cannot be run; the message names the offending field."""


FaultValue = float | int | bool | tuple[float, float]

# Parameter types of the [[fault]] tables: (type, lo, hi); type: "prob" (a number in [0, 1]),
# "num" (a number in [lo, hi]), "int" (a whole number in [lo, hi]), "bool", "pair" (two numbers
# [a, b], lo <= a <= b <= hi), "ipair" (two whole numbers, likewise).
_INF = math.inf
_P = ("prob", 0.0, 1.0)
FAULT_KINDS: dict[str, dict[str, tuple[str, float, float]]] = {
    "latency": {"ms": ("num", 0.0, 1e4), "uniform_ms": ("pair", 0.0, 1e4), "sigma_ms": ("num", 0.0, 1e4)},
    "jitter": {"ms": ("num", 0.0, 1e4), "uniform_ms": ("pair", 0.0, 1e4), "sigma_ms": ("num", 0.0, 1e4)},
    "loss": {"p": _P},
    "burst_loss": {"p_gb": _P, "p_bg": ("num", 1e-12, 1.0), "loss_good": _P, "loss_bad": _P},
    "corruption": {"p": _P, "bits": ("int", 1, 3)},
    "duplicate": {"p": _P},
    "reorder": {"p": _P, "max_ms": ("num", 0.0, 1e6)},
    "frozen_counter": {"p": _P, "recrc": ("bool", 0, 1)},
    "skipped_counter": {"p": _P, "max_skip": ("int", 2, 15), "recrc": ("bool", 0, 1)},
    "busoff": {},
    "foreign": {"load": ("num", 1e-12, 1.0), "id_range": ("ipair", 0, 0x7FF)},
    "babble": {"hz": ("num", 1e-12, 1e6), "id": ("int", 0, 0x7FF), "dlc": ("int", 0, 8)},
}
FAULT_REQUIRED: dict[str, tuple[str, ...]] = {
    "loss": ("p",),
    "burst_loss": ("p_gb", "p_bg"),
    "corruption": ("p",),
    "duplicate": ("p",),
    "reorder": ("p",),
    "skipped_counter": ("p",),
    "foreign": ("load",),
    "babble": ("hz",),
}
BUS_SOURCES = ("foreign", "babble")  # other nodes on the bus: no stream


@dataclass(frozen=True, slots=True)
class FaultSpec:
    """One ``[[fault]]`` table: ``kind`` acting on ``stream`` ("" for the bus sources) in
    ``window`` (s, ``None``: always) with ``params`` (sorted (name, value) pairs, FAULT_KINDS)."""

    kind: str
    stream: str = ""
    window: tuple[float, float] | None = None
    params: tuple[tuple[str, FaultValue], ...] = ()

    def param(self, name: str, default: FaultValue | None = None) -> FaultValue | None:
        return dict(self.params).get(name, default)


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
    command_resolution: float = 0.0  # A, the valve driver's current resolution (0: as sent)
    faults: tuple[FaultSpec, ...] = ()

    def quantize_command(self, u: float) -> float:
        """The valve current the driver applies for the commanded ``u``."""
        q = self.command_resolution
        return round(u / q) * q if q > 0.0 else u

    def command_quantizer(self) -> Callable[[float], float] | None:
        """``quantize_command``, or None where it gives every ``u`` back as it is (no resolution):
        a loop then applies the command as sent, without a call per command."""
        return self.quantize_command if self.command_resolution > 0.0 else None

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


def _fault_value(where: str, v: Any, spec: tuple[str, float, float]) -> FaultValue:
    kind, lo, hi = spec
    if kind == "bool":
        if not isinstance(v, bool):
            raise ScenarioError(f"{where}: expected true or false, got {v!r}")
        return v
    if kind in ("pair", "ipair"):
        if not isinstance(v, list) or len(v) != 2:
            raise ScenarioError(f"{where}: expected a pair [a, b], got {v!r}")
        a: float = _num(where, v[0], integer=kind == "ipair")
        b: float = _num(where, v[1], integer=kind == "ipair")
        if not lo <= a <= b <= hi:
            raise ScenarioError(f"{where}: needs {lo:g} <= a <= b <= {hi:g}, got {v!r}")
        return (a, b)
    x: float = _num(where, v, integer=kind == "int")
    if not lo <= x <= hi:
        what = "a probability in [0, 1]" if kind == "prob" else f"in [{lo:g}, {hi:g}]"
        raise ScenarioError(f"{where}: must be {what}, got {v!r}")
    return x


def fault_from_dict(i: int, d: Any) -> FaultSpec:
    """One ``[[fault]]`` table (index ``i``, for the messages)."""
    w = f"fault[{i}]"
    if not isinstance(d, dict):
        raise ScenarioError(f"{w}: must be a table")
    kind = d.get("kind")
    if kind not in FAULT_KINDS:
        raise ScenarioError(f"{w}.kind: {kind!r} is not one of {', '.join(FAULT_KINDS)}")
    params = FAULT_KINDS[kind]
    _check_keys(f"{w} ({kind}): ", d, {"kind", "stream", "window", *params})
    stream = d.get("stream", "")
    if not isinstance(stream, str):
        raise ScenarioError(f"{w}.stream: expected a message or node name, got {stream!r}")
    if kind in BUS_SOURCES and stream not in ("", "bus"):
        raise ScenarioError(f"{w}.stream: {kind} is another node on the bus, it takes no stream (got {stream!r})")
    if kind not in BUS_SOURCES and not stream:
        raise ScenarioError(f"{w}.stream: missing (a DBC message such as 'PlantSensors', or 'ECU' / 'PLANT')")
    window = None
    if "window" in d:
        win = _fault_value(f"{w}.window", d["window"], ("pair", 0.0, _INF))
        assert isinstance(win, tuple)
        a, b = win
        if not a < b:
            raise ScenarioError(f"{w}.window: needs t0 < t1, got {d['window']!r}")
        window = (float(a), float(b))
    elif kind == "busoff":
        raise ScenarioError(f"{w}.window: missing (busoff needs [t0, t1] in s)")
    for req in FAULT_REQUIRED.get(kind, ()):
        if req not in d:
            raise ScenarioError(f"{w}.{req}: missing ({kind} needs {', '.join(FAULT_REQUIRED[kind])})")
    vals = {k: _fault_value(f"{w}.{k}", v, params[k]) for k, v in d.items() if k in params}
    if "uniform_ms" in vals and "sigma_ms" in vals:
        raise ScenarioError(f"{w}: uniform_ms and sigma_ms exclude each other")
    if kind == "jitter" and not ("uniform_ms" in vals or "sigma_ms" in vals):
        raise ScenarioError(f"{w}: jitter needs uniform_ms = [a, b] or sigma_ms")
    if kind == "latency" and not vals:
        raise ScenarioError(f"{w}: latency needs ms, uniform_ms or sigma_ms")
    return FaultSpec(kind, "" if stream == "bus" else stream, window, tuple(sorted(vals.items())))


def scenario_from_dict(data: dict[str, Any], default_name: str = "custom") -> Scenario:
    top = {
        "name",
        "duration",
        "seed",
        "start",
        "plant_substeps",
        "reference",
        "disturbance",
        "plant",
        "sensors",
        "valve",
        "fault",
    }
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
    valve = data.get("valve", {})
    if not isinstance(valve, dict):
        raise ScenarioError("valve: must be a table")
    _check_keys("valve: ", valve, {"command_resolution"})
    q_u = _num("valve.command_resolution", valve.get("command_resolution", 0.0))
    if not 0.0 <= q_u <= 0.01:
        raise ScenarioError(f"valve.command_resolution: must be in [0, 0.01] A, got {q_u}")
    raw_faults = data.get("fault", [])
    if not isinstance(raw_faults, list):
        raise ScenarioError("fault: must be an array of tables ([[fault]])")
    faults = tuple(fault_from_dict(i, d) for i, d in enumerate(raw_faults))
    return Scenario(
        name, duration, seed, start, substeps, amp, freq, tuple(dists), PlantParams(**pvals), suite, q_u, faults
    )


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
