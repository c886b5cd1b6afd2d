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
    sc = load_scenario(a.scenario)
    if a.duration is not None:
        if not a.duration > 0:
            raise ScenarioError(f"--duration must be > 0, got {a.duration}")
        sc = dataclasses.replace(sc, duration=a.duration)
    if not (a.slowdown >= 1.0 and math.isfinite(a.slowdown)):
        raise ScenarioError(f"--slowdown must be a number >= 1, got {a.slowdown}")
    ps = load_params(a.params)
    if a.period_us is not None:
        if not 100 <= a.period_us <= 3900:
            raise ScenarioError(f"--period-us must be in 100..3900 (the firmware's slot length), got {a.period_us}")
        ps = dataclasses.replace(ps, ecu=dataclasses.replace(ps.ecu, T=a.period_us * 1e-6))
    return sc, ps
