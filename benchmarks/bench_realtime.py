"""Latency and deadline misses of the real-time two-process bench (``aseha run --realtime``).

Runs the pair (plant process + ECU process, paced by the wall clock) REPEAT times and reports, per
run and as medians: the latency from a sample frame's receipt at the ECU (the kernel's stamp on
SocketCAN) to the command computed from it, p50 / p99 / max; how late each task event started
(plant sampling, ECU bridging deadline), p99; deadline misses (an event more than half a period
late) of both; and RMSE(xi1) / violations of the run, so that the timing is read beside what it
did to the loop. Timing is of this machine at this moment: report it with the load it ran under.

  .venv/bin/python benchmarks/bench_realtime.py                      # python-can-remote on 127.0.0.1
  .venv/bin/python benchmarks/bench_realtime.py --interface socketcan --channel vcan0 [--ecu c]
  tools/vm/run.sh -- .venv/bin/python benchmarks/bench_realtime.py --interface socketcan --period-us 2000
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import socket
import statistics
import subprocess
import sys
import time
from collections.abc import Iterator
from typing import Any

from ecu_emulator.realtime.pair import PairSpec, run_pair


@contextlib.contextmanager
def remote_server() -> Iterator[str]:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    cmd = [sys.executable, "-m", "can_remote", "-H", "127.0.0.1", "-p", str(port), "-i", "virtual", "-c", "rt"]
    srv = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(2.0)
    try:
        yield f"127.0.0.1:{port}"
    finally:
        srv.terminate()
        srv.wait(10)


def one(spec: PairSpec) -> dict[str, Any]:
    c_cmd = None
    if spec.ecu == "c":
        from ecu_emulator.cli.realtime_args import scenario_and_params
        from ecu_emulator.realtime.c_ecu import c_ecu_command

        sc, ps = scenario_and_params(spec.scenario, spec.params, spec.duration, spec.period_us, spec.slowdown)
        c_cmd = c_ecu_command(sc, ps, spec.channel, round(spec.slowdown))
    r = run_pair(spec, c_cmd)
    p, e = r["plant"], r["ecu"]
    return {
        "latency_us": e["latency_us"],
        "plant_lateness_p99_us": p["lateness_us"]["p99"],
        "ecu_lateness_p99_us": e.get("lateness_us", {}).get("p99"),
        "deadline_misses": {"plant": p["deadline_misses"], "ecu": e["deadline_misses"]},
        "samples": p["samples"],
        "bridged": e["bridged"],
        "late": e["late"],
        "rmse_xi1_m": p["metrics"].get("rmse_xi1_m"),
        "violations": p["metrics"].get("violations"),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--interface", default="remote", choices=["remote", "socketcan"])
    ap.add_argument("--channel", default=None)
    ap.add_argument("--ecu", default="py", choices=["py", "c"])
    ap.add_argument("--period-us", type=int, default=None)
    ap.add_argument("--duration", type=float, default=5.0)
    ap.add_argument("--slowdown", type=float, default=1.0, help="a bench ms lasts K wall ms (aseha run --slowdown)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    with contextlib.ExitStack() as stack:
        channel = a.channel
        if a.interface == "remote" and channel is None:
            channel = stack.enter_context(remote_server())
        spec = PairSpec(
            a.interface, channel or "vcan0", duration=a.duration, period_us=a.period_us, ecu=a.ecu, slowdown=a.slowdown
        )
        runs = [one(spec) for _ in range(a.repeat)]
    med = {k: statistics.median(r["latency_us"][k] for r in runs) for k in ("p50", "p99", "max")}
    res = {
        "interface": a.interface,
        "ecu": a.ecu,
        "period_us": a.period_us or 1000,
        "slowdown": a.slowdown,
        "duration_s": a.duration,
        "in_vm": os.environ.get("ASEHA_IN_VM") == "1",
        "load1": os.getloadavg()[0],
        "latency_us_median_of_runs": med,
        "runs": runs,
    }
    if a.json:
        print(json.dumps(res))
        return
    where = "emulated vcan0 in the TCG guest" if res["in_vm"] else f"{a.interface} on this host"
    print(f"real-time pair ({a.ecu} ECU), {where}, T = {res['period_us']} us (slowdown {a.slowdown}), "
          f"{a.repeat} x {a.duration} s, "
          f"load average {res['load1']:.1f}")  # fmt: skip
    for i, r in enumerate(runs):
        lat = r["latency_us"]
        print(
            f"  run {i}: latency p50 {lat['p50']:.0f} / p99 {lat['p99']:.0f} / max {lat['max']:.0f} us; "
            f"deadline misses plant {r['deadline_misses']['plant']}, ECU {r['deadline_misses']['ecu']}; "
            f"bridged {r['bridged']}, late {r['late']}; RMSE(xi1) {r['rmse_xi1_m']:.3g} m, violations {r['violations']}"
        )
    print(f"  median of runs: latency p50 {med['p50']:.0f} / p99 {med['p99']:.0f} / max {med['max']:.0f} us")


if __name__ == "__main__":
    main()
