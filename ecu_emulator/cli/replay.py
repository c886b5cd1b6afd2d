"""``aseha replay LOG``: feed a recorded log's sensor frames to a fresh ECU, compare its commands."""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path
from typing import Any

from ecu_emulator.cli.args import add_ecu_arguments, add_timing_argument, backend_of
from ecu_emulator.config import load_params
from ecu_emulator.scenario import load_scenario


def add_parser(sub: Any) -> None:
    rp: argparse.ArgumentParser = sub.add_parser(
        "replay", help="feed a recorded log's sensor frames to the ECU, compare its commands"
    )
    rp.add_argument("log")
    rp.add_argument("--scenario", default="step", help="the scenario of the recording (for the reference)")
    rp.add_argument("--params", default="default")
    add_ecu_arguments(rp, "as for run (default sil)")
    add_timing_argument(rp)
    rp.add_argument("--json", action="store_true")
    rp.set_defaults(func=cmd)


def cmd(a: argparse.Namespace) -> int:
    from ecu_emulator.bench.replay import replay

    a.backend = backend_of(a)
    rr = replay(
        Path(a.log), load_scenario(a.scenario), load_params(a.params), a.observer, a.controller, a.backend, a.timing
    )
    d = dataclasses.asdict(rr) | {"ok": rr.ok}
    if a.json:
        print(json.dumps(d))
    else:
        print(
            f"replay of {a.log}: {rr.sensor_frames} sensor frames -> {rr.replayed_commands} commands "
            f"({rr.recorded_commands} recorded)"
        )
        print(
            f"  identical frames {rr.identical}/{rr.compared}, max |du| {rr.max_abs_du_A:.3g} A"
            + (f", first mismatch at command {rr.first_mismatch}" if rr.first_mismatch is not None else "")
        )
    return 0 if rr.ok else 1
