"""``aseha firmware size``: text/data/bss of the Cortex-M4 build (make -C firmware m4 +
arm-none-eabi-size); ``aseha firmware pil``: the firmware on a Cortex-M4 under QEMU, compared
output word for output word with the host build (``ecu_emulator.pil``)."""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any


def add_parser(sub: Any) -> None:
    fw: argparse.ArgumentParser = sub.add_parser("firmware", help="firmware tools")
    fws = fw.add_subparsers(dest="fwcmd", required=True)
    fsz = fws.add_parser("size", help="text/data/bss of the Cortex-M4 build (make -C firmware m4 + arm-none-eabi-size)")
    fsz.add_argument("--json", action="store_true", help="print one JSON object")
    fsz.set_defaults(func=cmd_size)
    fpil = fws.add_parser("pil", help="record SIL runs, replay them on the Cortex-M4 under QEMU, compare")
    fpil.add_argument("--json", action="store_true", help="print one JSON object")
    fpil.add_argument("--keep", default=None, help="write the vector and output files to this directory")
    fpil.set_defaults(func=cmd_pil)


def cmd_pil(a: argparse.Namespace) -> int:
    from ecu_emulator import pil

    return pil.main((["--json"] if a.json else []) + (["--keep", a.keep] if a.keep else []))


def cmd_size(a: argparse.Namespace) -> int:
    """make -C firmware m4, then arm-none-eabi-size of every object (text/data/bss)."""
    import shutil
    import subprocess

    from ecu_emulator.ecu.sil.build import FIRMWARE_DIR, MissingToolError, run_make

    hint = "Debian: apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi (tools/install_ci_deps.sh)"
    for tool in ("arm-none-eabi-gcc", "arm-none-eabi-ar", "arm-none-eabi-size"):
        if shutil.which(tool) is None:
            raise MissingToolError(tool, hint)
    run_make("m4")
    objs = sorted((FIRMWARE_DIR / "build" / "m4" / "obj").rglob("*.o"))
    proc = subprocess.run(["arm-none-eabi-size", *map(str, objs)], capture_output=True, text=True, check=True)
    rows: list[tuple[str, int, int, int]] = []
    for line in proc.stdout.splitlines()[1:]:
        f = line.split()
        rows.append((Path(f[5]).name, int(f[0]), int(f[1]), int(f[2])))
    task = (
        "aseha_config_default.o",
        "aseha_model.o",
        "pabeso.o",
        "dblf_cfbc.o",
        "ecu.o",
        "ecu_timing.o",
        "fast_est.o",
        "fixmath.o",
    )

    def total(names: Sequence[str] | None) -> tuple[int, int, int]:
        sel = [r for r in rows if names is None or r[0] in names]
        return sum(r[1] for r in sel), sum(r[2] for r in sel), sum(r[3] for r in sel)

    if a.json:
        t, d, b = total(None)
        tt, td, tb = total(task)
        print(
            json.dumps(
                {
                    "objects": {r[0]: {"text": r[1], "data": r[2], "bss": r[3]} for r in rows},
                    "total": {"text": t, "data": d, "bss": b},
                    "ecu_task": {"text": tt, "data": td, "bss": tb},
                }
            )
        )
        return 0
    print("Cortex-M4 build (-mcpu=cortex-m4 -mthumb -mfloat-abi=soft -Os), arm-none-eabi-size, bytes:")
    print(f"  {'object':<26} {'text':>7} {'data':>6} {'bss':>6}")
    for name, t, d, b in rows:
        print(f"  {name:<26} {t:>7} {d:>6} {b:>6}")
    for label, names in (
        ("ECU task (model, observer, controller, timing, fast estimator, ecu, fixmath, config)", task),
        ("all objects", None),
    ):
        t, d, b = total(names)
        print(f"  {'total':<26} {t:>7} {d:>6} {b:>6}   {label}")
    return 0
