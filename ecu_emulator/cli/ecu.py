"""``aseha ecu``: the Python virtual ECU as a wall-clock process on a python-can interface."""

from __future__ import annotations

import argparse
import json
from typing import Any

from ecu_emulator.cli.args import add_ecu_arguments, backend_of
from ecu_emulator.cli.realtime_args import add_node_arguments, node_setup
from ecu_emulator.realtime.epoch import parse_epoch


def add_parser(sub: Any) -> None:
    p: argparse.ArgumentParser = sub.add_parser("ecu", help="the virtual ECU, paced by the wall clock")
    add_node_arguments(p)
    add_ecu_arguments(p, "sil: the firmware through cffi (default); mil: the float reference")
    p.set_defaults(func=cmd)


def cmd(a: argparse.Namespace) -> int:
    from ecu_emulator.realtime.ecu_proc import run_ecu
    from ecu_emulator.report.outputs import json_safe

    backend = backend_of(a)
    sc, ps = node_setup(a)
    r = run_ecu(
        sc, ps, a.interface, a.channel, backend, a.observer, a.controller, parse_epoch(a.epoch), slowdown=a.slowdown
    )
    if a.json:
        print(json.dumps(json_safe(r)))
        return 0
    lat = r["latency_us"]
    print(f"ECU ({r['impl']}) on {a.interface}:{a.channel}, final mode {r['final_mode']}")
    print(f"  releases {r['releases']} (bridged {r['bridged']}), late samples {r['late']}")
    print(f"  frames: received {r['rx_frames']}, sent {r['tx_frames']}; receive counters {r['counters']}")
    print(
        f"  sample arrival -> command: p50 {lat['p50']:.0f} / p99 {lat['p99']:.0f} / max {lat['max']:.0f} us; "
        f"deadline misses {r['deadline_misses']}"
    )
    return 0
