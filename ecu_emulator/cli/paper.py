"""``aseha paper --out DIR``: Tables 2-4 and Figures 3-13 of the paper rerun, with a report."""

from __future__ import annotations

import argparse
from typing import Any

from ecu_emulator.cli.args import out_dir
from ecu_emulator.config import load_params


def add_parser(sub: Any) -> None:
    pp: argparse.ArgumentParser = sub.add_parser("paper", help="reproduce Tables 2-4 and Figures 3-13 with a report")
    pp.add_argument("--out", required=True)
    pp.add_argument("--params", default="default", help="printed | default | a TOML file")
    pp.add_argument("--quiet", action="store_true", help="no progress bar")
    pp.set_defaults(func=cmd)


def cmd(a: argparse.Namespace) -> int:
    from ecu_emulator.report.paper import reproduce

    out = out_dir(a.out)
    res = reproduce(load_params(a.params), out, progress=not a.quiet)
    print(f"wrote {out}/tables.json, {out}/report.md and {len(res['figures'])} figures")
    for line in res["verdicts"]:
        print(f"  {line}")
    return 0
