"""PIL: the firmware on a Cortex-M4 under QEMU (mps2-an386) is bit-exact with the host build.

Closed-loop SIL runs over the bus are recorded call by call (``pil.DEFAULT_RUNS``: step released
on arrival and force-step released by the timer, 6 s each; 2 s of step over a bus with 2 ms
latency and 5 % sensor-frame loss; 2 s of step with a 200 ms sensor dropout): >= 10^4 ECU steps.
The same replayer C file runs them natively and under QEMU, and the integration skeleton (the
C twin of the bench's ECU node) runs every recorded run on its received frames. Under CI=true a
missing arm-none-eabi-gcc or qemu-system-arm fails the test; elsewhere it skips.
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


def _run(result: dict[str, Any], pred: str) -> dict[str, Any]:
    return next(r for r in result["runs"] if pred in r["run"])


def test_pil_bit_exact_over_ten_thousand_steps(result: dict[str, Any]) -> None:
    assert all(r["diverged"] is None for r in result["runs"]), result["runs"]
    assert result["steps"] >= 10_000
    assert result["vectors"] >= 10_000
    assert result["mismatches"] == 0, result["first_mismatch"]
    assert result["host_vs_sil_mismatches"] == 0
    assert result["qemu_vs_host_mismatches"] == 0
    assert result["qemu_output_identical"]


def test_recorded_runs_cover_delay_bridging_fault_and_recovery(result: dict[str, Any]) -> None:
    lossy = _run(result, "latency 2 ms")
    # a 2 ms bus latency: the echoed delay makes the horizon exceed the latency
    assert lossy["max_horizon_us"] > 2000
    assert lossy["bridged"] > 0 and lossy["echoes"] > 0
    assert "RUN->DEGRADED" in lossy["transitions"] and "DEGRADED->RUN" in lossy["transitions"]
    dropout = _run(result, "sensor dropout")
    # 200 ms without samples: every slot in it bridged, FAULT (u_safe), then back to RUN
    assert dropout["bridged"] >= 190
    assert dropout["modes"].get("FAULT", 0) > 0
    assert {"RUN->DEGRADED", "DEGRADED->FAULT", "FAULT->RUN"} <= set(dropout["transitions"])


def test_skeleton_transmits_what_the_sil_node_did(result: dict[str, Any]) -> None:
    app = result["app"]
    assert app["exit_code"] == 0
    assert app["mismatches"] == 0, app["first_mismatch"]
    for run, rec in zip(app["runs"], result["runs"], strict=True):
        steps = rec["steps"]
        assert run["exit_code"] == 0 and run["mismatches"] == 0, run
        # one ValveCommand per computed release plus EcuStatus1/2 every 10th release
        assert run["frames"] == steps + 2 * ((steps + 9) // 10)
        assert run["releases"] == steps and run["bridged"] == rec["bridged"]
    timed = app["timing_ticks"]
    assert timed["releases"] > 0.9 * result["steps"]
    assert timed["errors"] == 0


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


def test_skeleton_detects_a_changed_frame(tools: None, tmp_path: Path) -> None:
    exes = pil.build()
    rec = pil.record((pil.Run("step", "arrival", duration=0.3),))
    seg = rec.segments[0]
    i = next(i for i, (op, _, _) in enumerate(seg.records) if op == pil.OPS["can_rx"][0] and i > len(seg.records) // 2)
    op, args, res = seg.records[i]
    seg.records[i] = (op, (*args[:4], args[4] + 400), res)  # received 400 us later
    app = pil.run_app(exes["app"], rec, tmp_path)
    assert app["mismatches"] >= 1  # a different release time: another horizon, or a refused order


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
