"""``aseha run --realtime``: the two-process bench on a real python-can bus, its metrics plus
latency (sample frame received -> command computed) and deadline misses of both tasks."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from ecu_emulator.cli.args import out_dir
from ecu_emulator.cli.realtime_args import node_setup
from ecu_emulator.report.outputs import json_safe
from ecu_emulator.scenario import ScenarioError


def _check(a: argparse.Namespace) -> None:
    if a.bus not in ("socketcan", "remote"):
        raise ScenarioError(f"--realtime needs a bus two processes share: --bus socketcan or remote, not {a.bus}")
    if a.ecu == "c" and a.bus != "socketcan":
        raise ScenarioError("--ecu c runs on SocketCAN only (--bus socketcan --channel vcan0)")
    if a.ecu == "c" and a.slowdown != round(a.slowdown):
        raise ScenarioError(f"--ecu c takes a whole --slowdown (the C ECU's -k), not {a.slowdown}")
    if a.latency_ms or a.loss or a.sensor_dropout or a.no_delay_comp:
        raise ScenarioError("--latency-ms, --loss, --sensor-dropout and --no-delay-comp are virtual-time options")


def cmd_realtime(a: argparse.Namespace) -> int:
    from ecu_emulator.realtime.pair import PairSpec, run_pair

    _check(a)
    if a.out is not None:
        out_dir(a.out)
    channel = a.channel or "vcan0"
    sc, ps = node_setup(a)  # the same checks the nodes make, before anything starts
    spec = PairSpec(
        a.bus,
        channel,
        a.scenario,
        a.params,
        sc.duration,
        a.period_us,
        a.ecu,
        a.backend or "sil",
        Path(a.out) if a.out is not None else None,
        a.slowdown,
    )
    c_cmd = None
    if a.ecu == "c":
        from ecu_emulator.realtime.c_ecu import c_ecu_command

        c_cmd = c_ecu_command(sc, ps, channel, round(a.slowdown))
    res = run_pair(spec, c_cmd)
    plant, ecu = res["plant"], res["ecu"]
    s: dict[str, Any] = {
        "scenario": sc.name,
        "bus": a.bus,
        "channel": channel,
        "ecu": ecu.get("impl", a.ecu),
        "diverged": plant["diverged"],
        **plant["metrics"],
        "realtime": {
            "latency_us": ecu["latency_us"],
            "deadline_misses": {"plant": plant["deadline_misses"], "ecu": ecu["deadline_misses"]},
            "plant": plant,
            "ecu": ecu,
        },
    }
    if a.out is not None:
        Path(a.out).mkdir(parents=True, exist_ok=True)
        (Path(a.out) / "metrics.json").write_text(json.dumps(json_safe(s), indent=2) + "\n")
    if a.json:
        print(json.dumps(json_safe(s)))
        return 0 if plant["diverged"] is None else 3
    m = plant["metrics"]
    lat = ecu["latency_us"]
    print(f"real-time pair on {a.bus}:{channel}: plant (Python) + ECU ({s['ecu']}), {plant['samples']} samples")
    if plant["diverged"]:
        print(f"DIVERGED: {plant['diverged']}")
    if m:
        print(f"  RMSE(xi1) {m['rmse_xi1_m']:.4g} m, violations {m['violations']} (against k held from EcuStatus2)")
        print(f"  std(u) {m['std_u_A']:.4g} A, RMS of xi1 at 130-180 rad/s {m['osc_rms_m']:.3g} m")
    print(f"  sample received -> command computed: p50 {lat['p50']:.0f}, p99 {lat['p99']:.0f}, max {lat['max']:.0f} us")
    print(f"  deadline misses: plant {plant['deadline_misses']}, ECU {ecu['deadline_misses']}")
    print(f"  ECU: releases {ecu['releases']} (bridged {ecu['bridged']}), late samples {ecu['late']}")
    return 0 if plant["diverged"] is None else 3
