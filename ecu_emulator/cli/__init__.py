"""The ``aseha`` command line: the parser is assembled here from one module per subcommand
(``run``, ``replay``, ``paper``, ``firmware``, ``sweep``, ``plant``, ``ecu``), each with its
``add_parser`` and its command."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import NoReturn

from ecu_emulator.canbus.buslog import LogReadError
from ecu_emulator.canbus.csched import SchedulerBuildError
from ecu_emulator.canbus.faults import FaultConfigError
from ecu_emulator.canbus.vtime import BusUnavailableError
from ecu_emulator.cli import ecu, firmware, paper, plant, replay, run, sweep
from ecu_emulator.cli.args import OutputDirError
from ecu_emulator.config import ConfigError
from ecu_emulator.ecu.factory import SilUnsupportedError
from ecu_emulator.ecu.sil.build import FirmwareBuildError
from ecu_emulator.options import EnvOptionError
from ecu_emulator.report.paper import PaperOptionError
from ecu_emulator.scenario import ScenarioError
from ecu_emulator.sweep.grid import GridError

SUBCOMMANDS = (run, replay, paper, firmware, sweep, plant, ecu)


class OneLineParser(argparse.ArgumentParser):
    """A bad option is one line naming it (and where the help is), exit code 2: no usage dump."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog="aseha", description="Virtual suspension ECU bench (ASEHA, PABESO + DBLF-CFBC)")
    sub = p.add_subparsers(dest="cmd", required=True)
    for module in SUBCOMMANDS:
        module.add_parser(sub)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        rc: int = args.func(args)
    except (
        ConfigError,
        ScenarioError,
        BusUnavailableError,
        FileNotFoundError,
        SilUnsupportedError,
        LogReadError,
        OutputDirError,
        PaperOptionError,
        GridError,
        FaultConfigError,
        SchedulerBuildError,
        EnvOptionError,
    ) as exc:
        print(f"aseha: error: {exc}", file=sys.stderr)
        return 2
    except FirmwareBuildError as exc:  # includes MissingToolError (names the tool)
        print(f"aseha: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("aseha: interrupted", file=sys.stderr)
        return 130
    return rc
