"""``aseha run``: one closed-loop run (over the bus by default, or with ideal sampling), its
summary table or JSON, and with ``--out`` metrics, trace, plot and bus log."""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path
from typing import Any

from tqdm import tqdm

from ecu_emulator.cli.args import add_ecu_arguments, add_timing_argument, backend_of
from ecu_emulator.config import load_params
from ecu_emulator.options import LOG_FORMATS, RELEASES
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


def add_parser(sub: Any) -> None:
    r: argparse.ArgumentParser = sub.add_parser("run", help="one closed-loop run")
    r.add_argument("--scenario", default="step", help=f"built-in ({', '.join(BUILTIN)}) or a TOML file")
    r.add_argument("--params", default="default", help="printed | default | a TOML file")
    add_ecu_arguments(
        r,
        "sil: the fixed-point firmware through cffi (default); mil: the float reference "
        "(the default for CNISMC, which has no firmware implementation)",
    )
    r.add_argument("--duration", type=float, default=None, help="override the scenario duration (s)")
    r.add_argument("--out", default=None, help="directory for metrics.json, trace.csv and plots")
    r.add_argument("--json", action="store_true", help="print one JSON object")
    r.add_argument(
        "--bus",
        default="virtual",
        choices=["virtual", "socketcan", "remote", "none"],
        help="python-can interface between plant and ECU (none: ideal sampling, no frames)",
    )
    r.add_argument("--channel", default=None, help="bus channel (default aseha-bench, vcan0 for socketcan)")
    add_timing_argument(r, "frame transmission time: bit-stuffed length, worst-case stuffing, or zero")
    r.add_argument("--release", default="arrival", choices=list(RELEASES), help="ECU task release")
    r.add_argument("--compute-us", type=int, default=0, help="ECU task time before its frames are queued")
    r.add_argument("--ecu-phase-us", type=int, default=500, help="timer release: ECU task offset from sampling")
    r.add_argument("--log-format", default="log", choices=list(LOG_FORMATS), help="bus log format (with --out)")
    r.set_defaults(func=cmd)


def cmd(a: argparse.Namespace) -> int:
    from ecu_emulator.bench.no_bus import run_closed_loop
    from ecu_emulator.report.outputs import summary, write_run

    a.backend = backend_of(a)
    sc = load_scenario(a.scenario)
    if a.duration is not None:
        if a.duration <= 0:
            raise ScenarioError("--duration must be > 0")
        sc = dataclasses.replace(sc, duration=a.duration)
    ps = load_params(a.params)
    # a bar on a terminal only (tqdm's disable=None), never with --json
    bar = tqdm(
        total=1.0,
        desc=f"{a.controller} + {a.observer} on {sc.name} ({a.bus} bus)",
        bar_format="{desc}: {percentage:5.1f}% |{bar:30}| {elapsed}",
        disable=True if a.json else None,
        file=sys.stderr,
    )

    def progress(frac: float) -> None:
        bar.update(max(0.0, min(max(frac, 0.0), 1.0) - bar.n))

    try:
        if a.bus == "none":
            r = run_closed_loop(sc, ps, a.observer, a.controller, progress=progress, backend=a.backend)
        else:
            from ecu_emulator.bench.over_bus import BusOptions, run_over_bus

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
            r = run_over_bus(sc, ps, a.observer, a.controller, a.backend, opts, progress=progress)
    finally:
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
            print("        (sampling-to-actuation delay is not compensated; see docs/reconstruction.md)")
        if a.out is not None:
            print(f"  written to {a.out}/ (metrics.json, trace.csv, overview.png{', bus log' if r.extra else ''})")
    return 0 if r.diverged is None else 3
