"""Instructions per ECU task step on the Cortex-M4 (QEMU mps2-an386); flash and RAM.

    .venv/bin/python benchmarks/bench_m4_insns.py [--json] [--opt O2|Os] [--duration S]

Method (firmware/targets/cortex-m4/README.md, "Instruction budget"): closed-loop SIL runs over
the bus (step and compound released on arrival, force-step released by the timer: PABESO adapts
while the force acts; step over a bus with 2 ms latency and 5 % loss: horizons of 2-5 ms) are
recorded as PIL vectors; pil_bench.elf replays them under ``qemu-system-arm -icount shift=3``
(virtual time 8 ns per executed instruction) and brackets every call with two reads of SysTick,
which QEMU clocks at 25 MHz: 1 tick = 40 / 2^3 = 5 instructions. The bracket around nothing is
subtracted; a loop of known length (2 instructions per iteration) checks the factor. Each
bracket is exact to one tick, a mean over N calls to 5/N.

  deadzone / adapting  ecu_step with P_L inside PABESO's deadzone and w = w_min / outside it
  horizon n            ecu_step by the prediction's sub-steps n = ceil(H / 1 ms) (0: H = 0, the
                       controller on PABESO's estimate; 1: H <= 1 ms, e.g. 0.5 ms; 5: 4-5 ms)
The old per-module split (model, observer, controller, glue) is not measured: the delay-aware
ecu_step interleaves the time update, the bridge, the prediction and the history with them.
The whole task per release is measured in the integration skeleton (app/: the receive
interrupt that releases the task on arrival, or SysTick at the bridging deadline: note_release,
ecu_step, ValveCommand and every 10th release EcuStatus1/2). Flash / RAM: ``arm-none-eabi-size``
of the task alone (app/ecu_task.c and what it reaches, --gc-sections), RAM = .data + .bss + the
interrupts' stack high-water (painted stack in the skeleton). Exit code 2 names a missing tool.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

from ecu_emulator import pil

SHIFT = 3
INSNS_PER_TICK = 40 / 2**SHIFT  # 25 MHz SysTick, 2^SHIFT ns per instruction
RUNS = (
    pil.Run("step", "arrival"),
    pil.Run("compound", "arrival"),
    pil.Run("force-step", "timer"),
    pil.Run("step", "arrival", latency_ms=2.0, loss=0.05, duration=3.0),
    pil.Run("step", "arrival", latency_ms=4.0, duration=3.0),
)
CAN_OPS = (
    "can_rx",
    "can_note_release",
    "can_sensors",
    "can_set_sensor_counter",
    "can_pack_valve",
    "can_pack_status1",
    "can_pack_status2",
)
GOALS = {"task_per_release": 3000, "flash_bytes": 16 * 1024, "ram_bytes": 2 * 1024}


def _parse(text: str) -> dict[str, int]:
    return {k: int(v) for k, v in (line.split() for line in text.splitlines() if line.strip())}


def measure(opt: str = "O2", duration: float | None = None) -> dict[str, Any]:
    exes = pil.build(opt)
    rec = pil.record(RUNS, duration)
    with tempfile.TemporaryDirectory(prefix="aseha-m4-") as tmp:
        work = Path(tmp)
        vec, out = work / "vectors.bin", work / "bench.txt"
        vec.write_bytes(pil.vector_bytes(rec.records))
        rc = pil.qemu(exes["bench"], vec, out, icount=f"shift={SHIFT}")
        if rc != 0:
            raise pil.PilError(f"pil_bench.elf exit code {rc}")
        raw = _parse(out.read_text())
        app = pil.run_app(exes["app"], rec, work)
    over = raw["empty_ticks"] / raw["empty_calls"]

    def insns(kind: str) -> float:
        n = raw[f"{kind}_calls"]
        return (raw[f"{kind}_ticks"] / n - over) * INSNS_PER_TICK if n else float("nan")

    per_iter = (insns("calib_3000") - insns("calib_1000")) / 2000
    cases = {
        case: {"steps": raw[f"step_{sfx}_calls"], "ecu_step": insns(f"step_{sfx}")}
        for case, sfx in (("deadzone", "dz"), ("adapting", "ad"))
    }
    horizon = {n: {"steps": raw[f"step_h{n}_calls"], "ecu_step": insns(f"step_h{n}")} for n in range(7)}
    can = {k: insns(k) for k in CAN_OPS}
    t = app.get("timing_ticks", {})
    task = t["task"] / t["releases"] * INSNS_PER_TICK if t.get("releases") else float("nan")
    rx = t["rx"] / t["rx_irqs"] * INSNS_PER_TICK if t.get("rx_irqs") else float("nan")
    size = _size(exes["app"].parent / "task_only.elf", opt)
    stack = int(t.get("stack_bytes", 0))
    inst = _symbol_size(exes["app"], "g_task")  # the caller-owned ecu_task_t of the skeleton
    mem = {**size, "task_instance_bytes": inst, "stack_bytes": stack}
    mem["flash_bytes"] = size["text"] + size["data"]
    mem["ram_bytes"] = size["data"] + size["bss"] + inst + stack
    per_release = task + rx * t.get("rx_irqs", 0) / max(1, t.get("releases", 1))
    values = {
        "task_per_release": per_release,
        "flash_bytes": mem["flash_bytes"],
        "ram_bytes": mem["ram_bytes"],
    }
    method = {
        "icount_shift": SHIFT,
        "insns_per_tick": INSNS_PER_TICK,
        "overhead_insns": over * INSNS_PER_TICK,
        "calib_insns_per_iteration": per_iter,
    }
    skeleton = {
        "task_release": task,
        "rx_irq": rx,
        "task_per_release": per_release,
        "releases": t.get("releases"),
        "task_max": t.get("task_max", 0) * INSNS_PER_TICK,
        "mismatches": app["mismatches"],
    }
    return {
        "opt": opt,
        "method": method,
        "cases": cases,
        "horizon_substeps": horizon,
        "can": can,
        "app": skeleton,
        "memory": mem,
        "goals": {k: {"goal": GOALS[k], "value": v, "met": v <= GOALS[k]} for k, v in values.items()},
        "vectors": len(rec.records),
    }


def _size(elf: Path, opt: str) -> dict[str, int]:
    subprocess.run(["make", "-s", "-C", str(pil.TARGET_DIR), f"OPT={opt}", "size"], check=True, capture_output=True)
    size = pil.ARM_CC.replace("gcc", "size")
    line = subprocess.run([size, str(elf)], check=True, capture_output=True, text=True).stdout.splitlines()[1]
    text, data, bss = (int(v) for v in line.split()[:3])
    return {"text": text, "data": data, "bss": bss}


def _symbol_size(elf: Path, name: str) -> int:
    nm = pil.ARM_CC.replace("gcc", "nm")
    out = subprocess.run([nm, "-S", str(elf)], check=True, capture_output=True, text=True).stdout
    sizes = [int(f[1], 16) for f in (line.split() for line in out.splitlines()) if len(f) == 4 and f[3] == name]
    if not sizes:
        raise pil.PilError(f"{name} not in {elf.name}")
    return sizes[0]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--opt", choices=("O2", "Os"), default="O2")
    ap.add_argument("--duration", type=float, default=None, help="seconds per recorded run (default: the scenario's)")
    args = ap.parse_args(argv)
    try:
        res = measure(args.opt, args.duration)
    except (pil.PilError, subprocess.CalledProcessError, OSError) as exc:
        print(f"bench_m4_insns: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(res))
        return 0
    m = res["method"]
    print(f"Cortex-M4 instructions per call (QEMU -icount shift={m['icount_shift']}, -{res['opt']})")
    print(f"  {res['vectors']} vectors; check: {m['calib_insns_per_iteration']:.3f} per 2-instruction loop iteration")
    print(f"  bracket overhead {m['overhead_insns']:.1f} (subtracted)")
    cs = res["cases"]
    print(f"  {'':<26}{'deadzone':>12}{'adapting':>12}")
    for k in ("steps", "ecu_step"):
        print(f"  {k:<26}" + "".join(f"{cs[c][k]:>12.0f}" for c in ("deadzone", "adapting")))
    for n, h in res["horizon_substeps"].items():
        if h["steps"]:
            print(f"  ecu_step with {n} prediction sub-steps: {h['ecu_step']:>8.0f}  ({h['steps']} steps)")
    print("  CAN layer: " + ", ".join(f"{k.removeprefix('can_')} {v:.0f}" for k, v in res["can"].items()))
    a = res["app"]
    print(f"  skeleton: task release {a['task_release']:.0f} (max {a['task_max']:.0f}), rx irq {a['rx_irq']:.0f}")
    print(f"  skeleton: per 1 ms period {a['task_per_release']:.0f}")
    mem = res["memory"]
    print(f"  task image: text {mem['text']} B, data {mem['data']} B, bss {mem['bss']} B")
    print(f"  task instance (ecu_task_t) {mem['task_instance_bytes']} B, stack high-water {mem['stack_bytes']} B")
    for k, g in res["goals"].items():
        print(f"  goal {k:<26} <= {g['goal']:>6}: {g['value']:>8.0f}  {'met' if g['met'] else 'NOT met'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
