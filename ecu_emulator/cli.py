"""The ``aseha`` command line: ``run`` (one closed-loop run), ``replay``, ``paper`` (Tables 2-4,
Figures 3-13) and ``firmware size`` (text/data/bss of the Cortex-M4 build)."""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from ecu_emulator.canbus.vtime import BusUnavailableError
from ecu_emulator.config import ConfigError, load_params
from ecu_emulator.reference.controllers import CONTROLLERS
from ecu_emulator.reference.observers import OBSERVERS
from ecu_emulator.scenario import BUILTIN, ScenarioError, load_scenario

SUMMARY_KEYS = (
    ("rmse_xi1_m", "RMSE tracking error xi1", "m"),
    ("max_abs_xi1_m", "max |xi1|", "m"),
    ("iae_xi1", "IAE xi1 (time integral)", "m s"),
    ("min_margin_m", "min barrier margin k - |xi1|", "m"),
    ("violations", "barrier violations", "samples"),
    ("std_u_A", "std of u", "A"),
    ("iae_u", "IAE u (time integral)", "A s"),
    ("rmse_e1_m", "RMSE position estimate e1", "m"),
    ("rmse_e4", "RMSE disturbance estimate e4", "m/s^3"),
    ("hf_frac", "xi1 energy share 130-180 rad/s", ""),
    ("rtf", "real-time factor", "x"),
)


def _resolve_backend(a: argparse.Namespace) -> str:
    """SIL (the firmware) unless the controller has no firmware implementation and no backend was
    asked for; asking for SIL with one is an error that says so."""
    from ecu_emulator.sil import SilUnsupportedError, check_supported

    if a.backend == "mil":
        return "mil"
    try:
        check_supported(a.observer, a.controller)
    except SilUnsupportedError as exc:
        if a.backend == "sil":
            raise
        print(f"aseha: note: {exc}; running it on the float reference (MIL)", file=sys.stderr)
        return "mil"
    return "sil"


def _cmd_run(a: argparse.Namespace) -> int:
    from ecu_emulator.bench import run_closed_loop
    from ecu_emulator.outputs import summary, write_run
    from ecu_emulator.progress import Progress

    a.backend = _resolve_backend(a)
    sc = load_scenario(a.scenario)
    if a.duration is not None:
        if a.duration <= 0:
            raise ScenarioError("--duration must be > 0")
        sc = dataclasses.replace(sc, duration=a.duration)
    ps = load_params(a.params)
    bar = Progress(1, enabled=None if not a.json else False)
    bar.start(f"{a.controller} + {a.observer} on {sc.name} ({a.bus} bus)")
    if a.bus == "none":
        r = run_closed_loop(sc, ps, a.observer, a.controller, progress=bar.draw, backend=a.backend)
    else:
        from ecu_emulator.bus_bench import BusOptions, run_over_bus

        opts = BusOptions(
            interface=a.bus,
            channel=a.channel or ("aseha-bench" if a.bus == "virtual" else "vcan0"),
            timing=a.timing,
            release=a.release,
            ecu_phase_us=a.ecu_phase_us,
            compute_us=a.compute_us,
            log_dir=Path(a.out) if a.out is not None else None,
            log_format=a.log_format,
        )
        r = run_over_bus(sc, ps, a.observer, a.controller, a.backend, opts, progress=bar.draw)
    bar.close()
    s = summary(r)
    s["backend"] = r.backend
    if a.out is not None:
        paths = write_run(r, Path(a.out))
        s["out"] = {k: str(v) for k, v in paths.items()}
    if a.json:
        print(json.dumps(s))
    else:
        print(
            f"{r.controller} + {r.observer} ({r.backend.upper()}), scenario {r.scenario}, params {r.params}, "
            f"bus {a.bus}, {r.metrics['sim_s']:.3f} s"
        )
        if r.diverged:
            print(f"DIVERGED: {r.diverged}")
        for key, label, unit in SUMMARY_KEYS:
            v = s.get(key)
            txt = "n/a" if v is None else (f"{v:d}" if isinstance(v, int) else f"{v:.4g}")
            print(f"  {label:<34} {txt:>12} {unit}")
        if r.extra:
            fr = r.extra["frames"]
            print(f"  {'frames':<34} " + ", ".join(f"{k} {v}" for k, v in fr.items()))
            print(f"  {'bus load':<34} {r.extra['bus_load_pct']:>12.1f} % of {a.bus} at 500 kbit/s")
        if s.get("hf_frac") is not None and s["hf_frac"] > 0.5:
            print("  NOTE: most of xi1's energy sits at the 130-180 rad/s hydraulic mode: the loop oscillates")
            print("        (sampling-to-actuation delay is not compensated; see DESIGN.md section 3)")
        if a.out is not None:
            print(f"  written to {a.out}/ (metrics.json, trace.csv, overview.png{', bus log' if r.extra else ''})")
    return 0 if r.diverged is None else 3


def _cmd_replay(a: argparse.Namespace) -> int:
    from ecu_emulator.replay import replay

    a.backend = _resolve_backend(a)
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


def _cmd_firmware_size(a: argparse.Namespace) -> int:
    """make -C firmware m4, then arm-none-eabi-size of every object (text/data/bss)."""
    import shutil
    import subprocess

    from ecu_emulator.firmware_build import FIRMWARE_DIR, MissingToolError, run_make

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
    task = ("aseha_config_default.o", "aseha_model.o", "pabeso.o", "dblf_cfbc.o", "ecu.o", "fixmath.o")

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
        ("ECU task (model, observer, controller, ecu, fixmath, config)", task),
        ("all objects", None),
    ):
        t, d, b = total(names)
        print(f"  {'total':<26} {t:>7} {d:>6} {b:>6}   {label}")
    return 0


def _cmd_paper(a: argparse.Namespace) -> int:
    from ecu_emulator.paper import reproduce

    out = Path(a.out)
    res = reproduce(load_params(a.params), out, progress=not a.quiet)
    print(f"wrote {out}/tables.json, {out}/report.md and {len(res['figures'])} figures")
    for line in res["verdicts"]:
        print(f"  {line}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="aseha", description="Virtual suspension ECU bench (ASEHA, PABESO + DBLF-CFBC)")
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="one closed-loop run")
    r.add_argument("--scenario", default="step", help=f"built-in ({', '.join(BUILTIN)}) or a TOML file")
    r.add_argument("--observer", default="PABESO", type=str.upper, choices=list(OBSERVERS))
    r.add_argument("--controller", default="DBLF-CFBC", type=str.upper, choices=list(CONTROLLERS))
    r.add_argument("--params", default="default", help="printed | default | a TOML file")
    r.add_argument("--duration", type=float, default=None, help="override the scenario duration (s)")
    r.add_argument("--out", default=None, help="directory for metrics.json, trace.csv and plots")
    r.add_argument("--json", action="store_true", help="print one JSON object")
    r.add_argument(
        "--backend",
        default=None,
        choices=["sil", "mil"],
        help="sil: the fixed-point firmware through cffi (default); mil: the float reference "
        "(the default for CNISMC, which has no firmware implementation)",
    )
    r.add_argument(
        "--bus",
        default="virtual",
        choices=["virtual", "socketcan", "remote", "none"],
        help="python-can interface between plant and ECU (none: ideal sampling, no frames)",
    )
    r.add_argument("--channel", default=None, help="bus channel (default aseha-bench, vcan0 for socketcan)")
    r.add_argument(
        "--timing",
        default="exact",
        choices=["exact", "worst", "ideal"],
        help="frame transmission time: bit-stuffed length, worst-case stuffing, or zero",
    )
    r.add_argument("--release", default="arrival", choices=["arrival", "timer"], help="ECU task release")
    r.add_argument("--compute-us", type=int, default=0, help="ECU task time before its frames are queued")
    r.add_argument("--ecu-phase-us", type=int, default=500, help="timer release: ECU task offset from sampling")
    r.add_argument("--log-format", default="log", choices=["asc", "blf", "log"], help="bus log format (with --out)")
    r.set_defaults(func=_cmd_run)
    rp = sub.add_parser("replay", help="feed a recorded log's sensor frames to the ECU, compare its commands")
    rp.add_argument("log")
    rp.add_argument("--scenario", default="step", help="the scenario of the recording (for the reference)")
    rp.add_argument("--observer", default="PABESO", type=str.upper, choices=list(OBSERVERS))
    rp.add_argument("--controller", default="DBLF-CFBC", type=str.upper, choices=list(CONTROLLERS))
    rp.add_argument("--params", default="default")
    rp.add_argument("--backend", default=None, choices=["sil", "mil"], help="as for run (default sil)")
    rp.add_argument("--timing", default="exact", choices=["exact", "worst", "ideal"])
    rp.add_argument("--json", action="store_true")
    rp.set_defaults(func=_cmd_replay)
    pp = sub.add_parser("paper", help="reproduce Tables 2-4 and Figures 3-13 with a report")
    pp.add_argument("--out", required=True)
    pp.add_argument("--params", default="default", help="printed | default | a TOML file")
    pp.add_argument("--quiet", action="store_true", help="no progress bar")
    pp.set_defaults(func=_cmd_paper)
    fw = sub.add_parser("firmware", help="firmware tools")
    fws = fw.add_subparsers(dest="fwcmd", required=True)
    fsz = fws.add_parser("size", help="text/data/bss of the Cortex-M4 build (make -C firmware m4 + arm-none-eabi-size)")
    fsz.add_argument("--json", action="store_true", help="print one JSON object")
    fsz.set_defaults(func=_cmd_firmware_size)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    from ecu_emulator.firmware_build import FirmwareBuildError
    from ecu_emulator.sil import SilUnsupportedError

    args = build_parser().parse_args(argv)
    try:
        rc: int = args.func(args)
    except (ConfigError, ScenarioError, BusUnavailableError, FileNotFoundError, SilUnsupportedError) as exc:
        print(f"aseha: error: {exc}", file=sys.stderr)
        return 2
    except FirmwareBuildError as exc:  # includes MissingToolError (names the tool)
        print(f"aseha: error: {exc}", file=sys.stderr)
        return 2
    return rc


if __name__ == "__main__":
    sys.exit(main())
