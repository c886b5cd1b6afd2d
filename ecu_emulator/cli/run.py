"""``aseha run``: one closed-loop run (over the bus by default, or with ideal sampling), its
summary table or JSON, and with ``--out`` metrics, trace, plot and bus log."""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from pathlib import Path
from typing import Any

from tqdm import tqdm

from ecu_emulator.cli.args import add_ecu_arguments, add_timing_argument, backend_of, out_dir
from ecu_emulator.cli.realtime_args import add_slowdown_argument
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
    ("osc_rms_m", "RMS of xi1 in 130-180 rad/s", "m"),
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
    r.add_argument("--latency-ms", type=float, default=0.0, help="deliver every frame L ms after its end (both ways)")
    r.add_argument("--loss", type=float, default=0.0, help="probability that a PlantSensors frame is lost")
    r.add_argument(
        "--sensor-dropout", default=None, metavar="T0:T1", help="no PlantSensors reaches the ECU in [T0, T1) s"
    )
    r.add_argument("--no-delay-comp", action="store_true", help="do not compensate the sampling-to-actuation delay")
    r.add_argument(
        "--realtime",
        action="store_true",
        help="plant and ECU as two processes paced by the wall clock (--bus socketcan or remote)",
    )
    r.add_argument("--ecu", default="py", choices=["py", "c"], help="--realtime: the Python ECU or the C virtual ECU")
    r.add_argument("--period-us", type=int, default=None, help="--realtime: control period (default 1000)")
    add_slowdown_argument(r)
    r.set_defaults(func=cmd)


def _dropout(spec: str | None) -> tuple[float, float] | None:
    if spec is None:
        return None
    try:
        t0, t1 = (float(v) for v in spec.split(":"))
    except ValueError:
        raise ScenarioError(f"--sensor-dropout {spec!r}: expected T0:T1 in seconds, e.g. 3:3.2") from None
    if not 0.0 <= t0 < t1:
        raise ScenarioError(f"--sensor-dropout {spec!r}: needs 0 <= T0 < T1")
    return t0, t1


def cmd(a: argparse.Namespace) -> int:
    if a.realtime:
        from ecu_emulator.cli.run_realtime import cmd_realtime

        return cmd_realtime(a)
    if a.ecu != "py" or a.period_us is not None or a.slowdown != 1.0:
        raise ScenarioError("--ecu, --period-us and --slowdown apply to --realtime runs")
    from ecu_emulator.bench.no_bus import run_closed_loop
    from ecu_emulator.report.outputs import summary, write_run

    a.backend = backend_of(a)
    if a.out is not None:
        out_dir(a.out)
    sc = load_scenario(a.scenario)
    if a.duration is not None:
        if a.duration <= 0:
            raise ScenarioError("--duration must be > 0")
        sc = dataclasses.replace(sc, duration=a.duration)
    ps = load_params(a.params)
    if a.no_delay_comp:
        ps = dataclasses.replace(ps, ecu=dataclasses.replace(ps.ecu, delay_comp=False))
    if a.latency_ms < 0.0 or not math.isfinite(a.latency_ms):
        raise ScenarioError(f"--latency-ms must be >= 0, got {a.latency_ms}")
    if not 0.0 <= a.loss <= 1.0:
        raise ScenarioError(f"--loss must be a probability in [0, 1], got {a.loss}")
    dropout = _dropout(a.sensor_dropout)
    if a.bus == "none" and (a.latency_ms or a.loss or dropout):
        raise ScenarioError("--latency-ms, --loss and --sensor-dropout need a bus (not --bus none)")
    if a.bus == "none" and sc.faults:
        raise ScenarioError(f"scenario {sc.name}: its [[fault]] tables need a bus (not --bus none)")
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
                latency_ms=a.latency_ms,
                loss=a.loss,
                sensor_dropout=dropout,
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
            md = r.extra["modes"]["time_s"]
            dl = r.extra["delay_us"]["actuation"]
            modes = f"{md['RUN']:.3f} / {md['DEGRADED']:.3f} / {md['FAULT']:.3f} s"
            print(f"  {'time in RUN / DEGRADED / FAULT':<34} {modes}")
            delays = f"{dl['min']:.0f} / {dl['median']:.0f} / {dl['max']:.0f} us (min/median/max)"
            print(f"  {'sampling to actuation':<34} {delays}")
        if s.get("hf_frac") is not None and s["hf_frac"] > 0.5 and s.get("osc_rms_m", 0.0) > 1e-5:
            print("  NOTE: most of xi1's energy sits at the 130-180 rad/s hydraulic mode: the loop oscillates")
            print("        (see docs/delay-compensation.md)")
        if a.out is not None:
            print(f"  written to {a.out}/ (metrics.json, trace.csv, overview.png{', bus log' if r.extra else ''})")
    return 0 if r.diverged is None else 3
