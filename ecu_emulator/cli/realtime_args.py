"""Arguments of the wall-clock node commands (``aseha plant``, ``aseha ecu``) and their checks."""

from __future__ import annotations

import argparse
import dataclasses
import math

from ecu_emulator.config import ParamSet, load_params
from ecu_emulator.scenario import BUILTIN, Scenario, ScenarioError, load_scenario

INTERFACES = ("socketcan", "remote", "virtual")


def add_node_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--interface", default="socketcan", choices=list(INTERFACES), help="python-can interface")
    p.add_argument("--channel", default="vcan0", help="vcan0 (socketcan), 127.0.0.1:PORT (remote)")
    p.add_argument("--scenario", default="step", help=f"built-in ({', '.join(BUILTIN)}) or a TOML file")
    p.add_argument("--params", default="default", help="printed | default | a TOML file")
    p.add_argument("--duration", type=float, default=None, help="seconds from the epoch (default: the scenario's)")
    p.add_argument("--period-us", type=int, default=None, help="control period (default: the parameter set's)")
    p.add_argument(
        "--epoch",
        default=None,
        help="Unix time (s) of slot 0, or 'stdin'; default: the plant starts at the next whole second and "
        "the ECU (started first) takes the whole second of the first sample",
    )
    add_slowdown_argument(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")


def add_slowdown_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--slowdown",
        type=float,
        default=1.0,
        help="run K times slower than real time (a bench ms lasts K ms: for an emulated, slower machine)",
    )


def node_setup(a: argparse.Namespace) -> tuple[Scenario, ParamSet]:
    return scenario_and_params(a.scenario, a.params, a.duration, a.period_us, a.slowdown)


def scenario_and_params(
    scenario: str, params: str, duration: float | None, period_us: int | None, slowdown: float = 1.0
) -> tuple[Scenario, ParamSet]:
    """The scenario and parameter set of a real-time run, checked (``ScenarioError`` naming the
    option): the scenario's duration and the set's period overridden when given."""
    sc = load_scenario(scenario)
    if duration is not None:
        if not duration > 0:
            raise ScenarioError(f"--duration must be > 0, got {duration}")
        sc = dataclasses.replace(sc, duration=duration)
    if not (slowdown >= 1.0 and math.isfinite(slowdown)):
        raise ScenarioError(f"--slowdown must be a number >= 1, got {slowdown}")
    ps = load_params(params)
    if period_us is not None:
        if not 100 <= period_us <= 3900:
            raise ScenarioError(f"--period-us must be in 100..3900 (the firmware's slot length), got {period_us}")
        ps = dataclasses.replace(ps, ecu=dataclasses.replace(ps.ecu, T=period_us * 1e-6))
    return sc, ps
