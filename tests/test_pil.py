"""PIL: the firmware on a Cortex-M4 under QEMU (mps2-an386) is bit-exact with the host build.

Closed-loop SIL runs over the bus (step released on arrival, force-step released by the timer;
6 s each, >= 10^4 ECU steps) are recorded call by call; the same replayer C file runs them
natively and under QEMU, and the integration skeleton runs the timer-released one. Under CI=true
a missing arm-none-eabi-gcc or qemu-system-arm fails the test; elsewhere it skips.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path
from typing import Any, NoReturn

import pytest

from ecu_emulator import pil


def _missing(reason: str) -> NoReturn:
    if os.environ.get("CI", "").lower() == "true":
        pytest.fail(f"{reason} (CI=true: the tool must be installed, see tools/install_ci_deps.sh)")
    pytest.skip(reason)


@pytest.fixture(scope="module")
def tools() -> None:
    for tool in (pil.ARM_CC, pil.QEMU, "make"):
        if shutil.which(tool) is None:
            _missing(f"`{tool}` not on PATH: PIL needs the Cortex-M4 cross compiler and QEMU")


@pytest.fixture(scope="module")
def result(tools: None, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    return pil.run_pil(work=tmp_path_factory.mktemp("pil"))


def test_pil_bit_exact_over_ten_thousand_steps(result: dict[str, Any]) -> None:
    assert all(r["diverged"] is None for r in result["runs"]), result["runs"]
    assert result["steps"] >= 10_000
    assert result["vectors"] >= 10_000
    assert result["mismatches"] == 0, result["first_mismatch"]
    assert result["host_vs_sil_mismatches"] == 0
    assert result["qemu_vs_host_mismatches"] == 0
    assert result["qemu_output_identical"]


def test_skeleton_transmits_what_the_sil_node_did(result: dict[str, Any]) -> None:
    app = result["app"]
    timer_steps = next(r["steps"] for r in result["runs"] if r["release"] == "timer")
    assert app["exit_code"] == 0
    assert app["mismatches"] == 0, app["first_mismatch"]
    # one ValveCommand per computed release plus EcuStatus1/2 every 10th release
    assert app["frames"] == timer_steps + 2 * ((timer_steps + 9) // 10)
    assert app["timing_ticks"]["releases"] > 0.9 * timer_steps
    assert app["timing_ticks"]["errors"] == 0


def test_comparison_detects_a_changed_input(tools: None, tmp_path: Path) -> None:
    exes = pil.build()
    rec = pil.record((("step", "arrival"),), duration=0.3)
    records = rec.records
    k = next(i for i, (op, _, _) in enumerate(records) if op == pil.OPS["ecu_step"][0] and i > len(records) // 2)
    op, args, res = records[k]
    records[k] = (op, (args[0] ^ 0x40000, *args[1:]), res)  # x_L 262 um off: u must change
    vec, out = tmp_path / "v.bin", tmp_path / "h.out"
    vec.write_bytes(pil.vector_bytes(records))
    assert subprocess.run([str(exes["host_replay"]), str(vec), str(out)]).returncode == 0
    bad, first = pil.compare(pil.parse_output(pil.expected_bytes(records)), pil.parse_output(out.read_bytes()), "test")
    assert bad >= 1
    assert first is not None and first["record"] == k and first["op"] == "ecu_step"


@pytest.mark.parametrize("target", ["host", "qemu"])
def test_replayer_rejects_an_unknown_op(tools: None, tmp_path: Path, target: str) -> None:
    exes = pil.build()
    vec, out = tmp_path / "v.bin", tmp_path / "o.bin"
    vec.write_bytes(pil.vector_bytes([(pil.OPS["ecu_init"][0], (), ()), (0x7E, (1, 2), ())]))
    if target == "host":
        rc = subprocess.run([str(exes["host_replay"]), str(vec), str(out)]).returncode
    else:
        rc = pil.qemu(exes["replay"], vec, out)
    assert rc == 4  # PIL_EXIT_BAD_OP
    got = pil.parse_output(out.read_bytes())
    assert got and got[0][0] == pil.OPS["ecu_init"][0]  # the valid record before it was replayed
