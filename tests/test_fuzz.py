"""libFuzzer harness of the ECU's receive path and task (firmware/fuzz).

A short fuzzing run (~20 s) must find nothing; the committed regression inputs and seeds must
replay cleanly; and the harness must report a violated invariant (built once with a 1 nA current
limit, the steady seed trips it). Under CI=true a missing clang fails; elsewhere it skips.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path
from typing import NoReturn

import pytest

from ecu_emulator.ecu.sil.build import FIRMWARE_DIR

FUZZ = FIRMWARE_DIR / "fuzz"
BIN = FIRMWARE_DIR / "build" / "fuzz" / "fuzz_ecu"
SECONDS = 20


def _missing(reason: str) -> NoReturn:
    if os.environ.get("CI", "").lower() == "true":
        pytest.fail(f"{reason} (CI=true: the tool must be installed, see tools/install_ci_deps.sh)")
    pytest.skip(reason)


@pytest.fixture(scope="module")
def fuzzer() -> Path:
    if shutil.which("clang") is None:
        _missing("`clang` not on PATH: the libFuzzer harness needs clang with compiler-rt")
    proc = subprocess.run(["make", "-s", "-C", str(FIRMWARE_DIR), "fuzz-build"], capture_output=True, text=True)
    if proc.returncode != 0:
        _missing(f"the libFuzzer harness does not link (libclang-rt missing?): {proc.stderr.strip()[-300:]}")
    return BIN


def test_short_fuzzing_run_finds_nothing(fuzzer: Path, tmp_path: Path) -> None:
    corpus = tmp_path / "corpus"
    corpus.mkdir()
    cmd = [str(fuzzer), f"-max_total_time={SECONDS}", "-max_len=320", "-print_final_stats=1"]
    cmd += [f"-artifact_prefix={tmp_path}/", str(corpus), str(FUZZ / "corpus")]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=SECONDS + 120)
    crashes = sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(("crash-", "leak-", "timeout-", "oom-")))
    assert proc.returncode == 0 and not crashes, (crashes, proc.stderr[-2000:])
    runs = int(re.search(r"stat::number_of_executed_units:\s+(\d+)", proc.stderr).group(1))  # type: ignore[union-attr]
    assert runs >= 1000


def test_regressions_and_seeds_replay_cleanly(fuzzer: Path) -> None:
    inputs = sorted((FUZZ / "regressions").glob("*.bin")) + sorted((FUZZ / "corpus").iterdir())
    assert len(inputs) >= 2
    proc = subprocess.run([str(fuzzer), *map(str, inputs)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stderr.count("Executed ") == len(inputs)


def test_harness_reports_a_violated_invariant(fuzzer: Path, tmp_path: Path) -> None:
    exe = tmp_path / "fuzz_strict"
    srcs = [str(p) for d in ("src", "generated") for p in sorted((FIRMWARE_DIR / d).glob("*.c"))]
    inc = [f"-I{FIRMWARE_DIR / 'src'}", f"-I{FIRMWARE_DIR / 'generated'}"]
    flags = ["-O1", "-g", "-fsanitize=fuzzer,address,undefined", "-DFUZZ_U_LIMIT_NA=1"]
    cmd = ["clang", *inc, *flags, str(FUZZ / "fuzz_ecu.c"), *srcs, "-o", str(exe)]
    subprocess.run(cmd, check=True, capture_output=True)
    proc = subprocess.run([str(exe), str(FUZZ / "corpus" / "steady.bin")], capture_output=True, text=True, timeout=60)
    assert proc.returncode != 0
    assert "deadly signal" in proc.stderr or "ERROR: libFuzzer" in proc.stderr
