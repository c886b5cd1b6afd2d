"""``aseha paper --out DIR``: Tables 2-4 and Figures 3-13 of the paper rerun, with the companion
force-step Tables 2-bis and 4-bis, bus-free or also over the virtual CAN bus, and a report."""

from __future__ import annotations

import argparse
from typing import Any

from ecu_emulator.cli.args import out_dir
from ecu_emulator.config import load_params


def add_parser(sub: Any) -> None:
    pp: argparse.ArgumentParser = sub.add_parser(
        "paper", help="reproduce Tables 2-4 and Figures 3-13, with force-step companions, and a report"
    )
    pp.add_argument("--out", required=True)
    pp.add_argument("--params", default="default", help="printed | default | a TOML file")
    pp.add_argument(
        "--bus",
        default="none",
        metavar="none|virtual",
        help="none: ideal sampling (default); virtual: the same tables over the virtual CAN bus too, side by side",
    )
    pp.add_argument(
        "--backend",
        default="sil",
        metavar="sil|mil",
        help="sil: the firmware through cffi (default; CNISMC runs on mil); mil: the float reference",
    )
    pp.add_argument(
        "--duration-scale",
        type=float,
        default=1.0,
        metavar="S",
        help="shorten every run to S (0 < S <= 1) of its length: a quick look, not the paper's setup",
    )
    pp.add_argument("--quiet", action="store_true", help="no progress bar")
    pp.set_defaults(func=cmd)


def cmd(a: argparse.Namespace) -> int:
    from ecu_emulator.report.paper import check_options, reproduce

    check_options(a.bus, a.backend, a.duration_scale)  # before loading anything
    out = out_dir(a.out)
    res = reproduce(
        load_params(a.params),
        out,
        progress=not a.quiet,
        bus=a.bus,
        backend=a.backend,
        duration_scale=a.duration_scale,
    )
    print(f"wrote {out}/tables.json, {out}/report.md and {len(res['figures'])} figures")
    print(res["summary"])
    return 0
