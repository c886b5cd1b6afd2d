"""Host instructions per ECU step of the firmware (callgrind), split by module.

    .venv/bin/python benchmarks/bench_sil.py [--json]

Compiles firmware/tests/bench_ecu.c with every firmware source and the host library's flags
(-std=c99 -O2, as `make -C firmware host`), runs it under `valgrind --tool=callgrind` once per
case, and prints (instructions in bench_window - instructions in bench_harness) / steps, i.e. one
ecu_step() including its call, and the inclusive cost of each module's entry point (each one
measured by its own run collecting only inside it, --toggle-collect=FUNC):

  model       aseha_model_base() + aseha_model_gamma() (eq. 6 terms, two square roots)
  observer    pabeso_estimate() + pabeso_advance() (bandwidth law, gains, one RK4 step)
  controller  dblf_cfbc_step() without aseha_model_gamma()
  fast_est    fast_est_step() + fast_est_rk4() (the delay compensator's estimator: its time
              update and the prediction's sub-steps; the applied input they need excluded)
  timing      ecu_timing_echo() + ecu_timing_hb() (the echo, the applied input of each step)
  glue        the rest of ecu_step() (range checks, nm -> Q31, mode machine, horizon,
              reference extrapolation, outputs)

Cases: "deadzone" (P_L inside PABESO's deadzone, w = w_min: the default scenarios),
"adapting" (P_L outside it: tanh and new gains every step), both without delay (horizon 0: the
paper's algorithm), and "delay500" / "delay4500" (the deadzone case with a constant echoed
sampling-to-actuation delay of 0.5 / 4.5 ms: horizon 500 / 4500 us, 1 / 5 prediction sub-steps).
The goal of the earlier firmware work was <= 1,500 instructions for observer + controller. Exit
code 2 names a missing tool (cc, valgrind).
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FW = ROOT / "firmware"
CFLAGS = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wconversion", "-Wsign-conversion", "-O2", "-g"]
CASES = ("deadzone", "adapting", "delay500", "delay4500")
N_WARM, N_MEAS = 200, 1000  # bench_ecu.c
FUNCS = (
    "aseha_model_base",
    "aseha_model_gamma",
    "pabeso_estimate",
    "pabeso_advance",
    "pabeso_bridge",
    "dblf_cfbc_step",
    "fast_est_step",
    "fast_est_rk4",
    "ecu_timing_echo",
    "ecu_timing_hb",
    "bench_window",
    "bench_harness",
)


class MissingToolError(RuntimeError):
    pass


def _tool(name: str) -> str:
    path = shutil.which(name)
    if path is None:
        raise MissingToolError(f"bench_sil needs `{name}`, which is not on PATH")
    return path


def build(out: Path) -> Path:
    cc = _tool("cc")
    srcs = sorted(map(str, (FW / "src").glob("*.c"))) + sorted(map(str, (FW / "generated").glob("*.c")))
    exe = out / "bench_ecu"
    cmd = [cc, *CFLAGS, f"-I{FW / 'src'}", f"-I{FW / 'generated'}", str(FW / "tests" / "bench_ecu.c"), *srcs, "-lm"]
    subprocess.run([*cmd, "-o", str(exe)], check=True)
    return exe


def collected(exe: Path, case: str, func: str, work: Path) -> int:
    """Instructions executed inside ``func`` (inclusive, all calls): callgrind collecting only there."""
    cg = work / f"callgrind.{case}.{func}.out"
    cmd = [_tool("valgrind"), "--tool=callgrind", f"--callgrind-out-file={cg}", f"--toggle-collect={func}"]
    subprocess.run([*cmd, str(exe), case], check=True, capture_output=True)
    for line in cg.read_text().splitlines():
        if line.startswith(("summary:", "totals:")):
            return int(line.split()[1])
    raise RuntimeError(f"no totals in {cg}")


def measure(exe: Path, case: str, work: Path, funcs: tuple[str, ...] = FUNCS) -> dict[str, float]:
    per = {f: collected(exe, case, f, work) / N_MEAS for f in funcs}
    step = per["bench_window"] - per["bench_harness"]
    if funcs != FUNCS:
        return {"ecu_step": step}
    # entry points run N_WARM + N_MEAS times in the process: scale to the measured window
    scale = N_MEAS / (N_WARM + N_MEAS)
    model = (per["aseha_model_base"] + per["aseha_model_gamma"]) * scale
    observer = (per["pabeso_estimate"] + per["pabeso_advance"] + per["pabeso_bridge"]) * scale
    controller = (per["dblf_cfbc_step"] - per["aseha_model_gamma"]) * scale
    fast_est = (per["fast_est_step"] + per["fast_est_rk4"]) * scale
    timing = (per["ecu_timing_echo"] + per["ecu_timing_hb"]) * scale
    return {
        "ecu_step": step,
        "model": model,
        "observer": observer,
        "controller": controller,
        "fast_est": fast_est,
        "timing": timing,
        "observer_plus_controller": observer + controller,
        "glue": step - model - observer - controller - fast_est - timing,
    }


def run(full: bool = True) -> dict[str, dict[str, float]]:
    """Per case: instructions per ecu_step (and, with ``full``, the split by module)."""
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        exe = build(work)
        funcs = FUNCS if full else ("bench_window", "bench_harness")
        return {case: measure(exe, case, work, funcs) for case in CASES}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    try:
        res = run()
    except MissingToolError as exc:
        print(f"bench_sil: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(res))
        return 0
    print("host instructions per ECU step (callgrind, -O2, default configuration)")
    keys = ("ecu_step", "model", "observer", "controller", "fast_est", "timing", "glue", "observer_plus_controller")
    print(f"  {'':<26}" + "".join(f"{c:>12}" for c in CASES))
    for k in keys:
        print(f"  {k:<26}" + "".join(f"{res[c][k]:>12.0f}" for c in CASES))
    print("  (earlier goal: observer + controller <= 1500)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
