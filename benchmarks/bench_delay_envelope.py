"""How much bus delay the ECU holds: for each extra latency (every frame, both directions) with and
without delay compensation, at sensor loss 0 and 0.05, one seeded run of the step scenario over
the virtual bus, judged against the same scenario without a bus:

  oscillating = osc_rms_m > 3 x that of the bus-free run; a point "holds" when it neither
  oscillates nor violates the barrier (and did not diverge).

Prints a table and the envelope (largest latency that holds, and the total sampling-to-actuation
delay the plant measured there), or one JSON object with --json.

    .venv/bin/python benchmarks/bench_delay_envelope.py [--backend sil|mil] [--duration 6]
        [--latencies 0,0.5,1,1.5,2,2.25,2.5,3] [--json]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
from typing import Any

from ecu_emulator.bench.no_bus import run_closed_loop
from ecu_emulator.bench.over_bus import BusOptions, run_over_bus
from ecu_emulator.config import DEFAULT
from ecu_emulator.scenario import load_scenario


def point(sc: Any, backend: str, latency_ms: float, loss: float, comp: bool, osc_ref: float) -> dict[str, Any]:
    ps = dataclasses.replace(DEFAULT, ecu=dataclasses.replace(DEFAULT.ecu, delay_comp=comp))
    r = run_over_bus(sc, ps, backend=backend, opts=BusOptions(latency_ms=latency_ms, loss=loss))
    m = r.metrics
    osc = m["osc_rms_m"]
    oscillating = not math.isfinite(osc) or osc > 3.0 * osc_ref
    holds = r.diverged is None and not oscillating and m["violations"] == 0
    return {
        "latency_ms": latency_ms,
        "loss": loss,
        "comp": comp,
        "delay_us_median": r.extra["delay_us"]["actuation"]["median"],
        "rmse_xi1_m": m["rmse_xi1_m"],
        "osc_rms_m": osc,
        "std_u_A": m["std_u_A"],
        "violations": m["violations"],
        "diverged": r.diverged,
        "oscillating": oscillating,
        "holds": holds,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--backend", default="sil", choices=("sil", "mil"))
    ap.add_argument("--duration", type=float, default=6.0)
    ap.add_argument("--latencies", default="0,0.5,1,1.5,2,2.25,2.5,3")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    sc = dataclasses.replace(load_scenario("step"), duration=a.duration)
    ref = run_closed_loop(sc, DEFAULT, backend=a.backend).metrics
    lats = [float(v) for v in a.latencies.split(",")]
    rows = [
        point(sc, a.backend, lat, loss, comp, ref["osc_rms_m"])
        for loss in (0.0, 0.05)
        for comp in (True, False)
        for lat in lats
    ]
    env: dict[str, Any] = {}
    for loss in (0.0, 0.05):
        for comp in (True, False):
            ok = [r for r in rows if r["loss"] == loss and r["comp"] == comp and r["holds"]]
            best = max(ok, key=lambda r: r["latency_ms"]) if ok else None
            env[f"loss={loss:g} comp={'on' if comp else 'off'}"] = (
                None if best is None else {"latency_ms": best["latency_ms"], "delay_us": best["delay_us_median"]}
            )
    out = {
        "backend": a.backend,
        "duration_s": a.duration,
        "no_bus": {k: ref[k] for k in ("rmse_xi1_m", "osc_rms_m", "std_u_A")},
        "points": rows,
        "envelope": env,
    }
    if a.json:
        print(json.dumps(out))
        return
    nb = f"no bus: RMSE {ref['rmse_xi1_m']:.3g} m, osc {ref['osc_rms_m']:.3g} m"
    print(f"backend {a.backend}, step scenario {a.duration:g} s; {nb}")
    head = ("loss", "comp", "lat ms", "delay us", "RMSE m", "osc m", "std u A", "viol")
    print(" ".join(f"{h:>{w}}" for h, w in zip(head, (5, 4, 6, 8, 9, 9, 9, 5), strict=True)) + "  verdict")
    for r in rows:
        verdict = (
            "holds"
            if r["holds"]
            else ("diverged" if r["diverged"] else ("oscillates" if r["oscillating"] else "violates"))
        )
        print(
            f"{r['loss']:>5g} {'on' if r['comp'] else 'off':>4} {r['latency_ms']:>6g} {r['delay_us_median']:>8.0f} "
            f"{r['rmse_xi1_m']:>9.3g} {r['osc_rms_m']:>9.3g} {r['std_u_A']:>9.4g} {r['violations']:>5}  {verdict}"
        )
    print("envelope (largest latency that holds):")
    for k, v in env.items():
        print(
            f"  {k}: "
            + (
                "none"
                if v is None
                else f"{v['latency_ms']:g} ms each way, {v['delay_us']:.0f} us sampling to actuation"
            )
        )


if __name__ == "__main__":
    main()
