"""``aseha plant``: the plant node as a wall-clock process on a python-can interface."""

from __future__ import annotations

import argparse
import json
from typing import Any

from ecu_emulator.cli.args import out_dir
from ecu_emulator.cli.realtime_args import add_node_arguments, node_setup
from ecu_emulator.realtime.epoch import parse_epoch


def add_parser(sub: Any) -> None:
    p: argparse.ArgumentParser = sub.add_parser("plant", help="the plant node, paced by the wall clock")
    add_node_arguments(p)
    p.add_argument("--out", default=None, help="directory for trace.csv and summary.json")
    p.set_defaults(func=cmd)


def cmd(a: argparse.Namespace) -> int:
    from ecu_emulator.realtime.plant_proc import run_plant
    from ecu_emulator.report.outputs import json_safe

    sc, ps = node_setup(a)
    if a.out is not None:
        out_dir(a.out)
    r = run_plant(sc, ps, a.interface, a.channel, parse_epoch(a.epoch), slowdown=a.slowdown)
    tr = r.pop("trace")
    if a.out is not None:
        from pathlib import Path

        from ecu_emulator.report.outputs import write_trace

        out = Path(a.out)
        out.mkdir(parents=True, exist_ok=True)
        write_trace(tr, out / "trace.csv")
        (out / "summary.json").write_text(json.dumps(json_safe(r), indent=2) + "\n")
    if a.json:
        print(json.dumps(json_safe(r)))
        return 0
    m, f, late = r["metrics"], r["frames"], r["lateness_us"]
    print(f"plant on {a.interface}:{a.channel}, {r['samples']} samples of {r['period_us']} us")
    if r["diverged"]:
        print(f"  DIVERGED: {r['diverged']}")
    if m:
        print(f"  RMSE(xi1) {m['rmse_xi1_m']:.4g} m, violations {m['violations']}, std(u) {m['std_u_A']:.4g} A")
    print(f"  frames: sent {f['tx']}, commands applied {f['applied']}, rejected {f['rejected']}, lost {f['lost']}")
    print(
        f"  sampling started late by p50 {late['p50']:.0f} / p99 {late['p99']:.0f} / max {late['max']:.0f} us; "
        f"deadline misses {r['deadline_misses']}"
    )
    return 0
