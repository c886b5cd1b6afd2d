"""``CPlant`` (RK4 in firmware/host/bench_plant.c) gives plant_sim's doubles bit for bit: after
every advance the state, the time and the start rate are the same 64-bit patterns as Plant's, for
every built-in scenario's disturbances (none, jerk step, force step, compound: sine + noise + step),
both leakage forms, with and without the spool lag, for random commands (inside and beyond the
current limit), period lengths and substep counts; and a piston leaving its stroke raises the
same PlantLimitError. The C's own evaluation of the disturbance profiles runs under the
sanitizers (firmware/tests/host_bench_plant.c)."""

from __future__ import annotations

import math
import os
import re
import struct
import subprocess
from pathlib import Path

import pytest
from conftest import C_WARN, c_compiler, host_firmware, missing
from hypothesis import given, settings
from hypothesis import strategies as st

from ecu_emulator.bench.common import initial_state
from ecu_emulator.bench.plant_c import CPlant
from ecu_emulator.ecu.sil.ffi import Firmware
from ecu_emulator.scenario import BUILTIN
from plant_sim.plant import Plant, PlantLimitError


@pytest.fixture(scope="module")
def fw() -> Firmware:
    return host_firmware()


def bits(v: list[float] | tuple[float, ...]) -> bytes:
    return struct.pack(f"<{len(v)}d", *v)


STEPS = st.lists(
    st.tuples(
        st.one_of(st.floats(-0.2, 0.2), st.floats(-8.0, 8.0)),  # command, A (u_max is 2.5 A)
        st.one_of(st.sampled_from([1e-3, 4.7e-4, 5.3e-4, 1e-2]), st.floats(1e-6, 3e-3)),  # period, s
        st.integers(1, 4),  # substeps
    ),
    min_size=1,
    max_size=60,
)


@settings(max_examples=60, deadline=None)
@given(st.sampled_from(sorted(BUILTIN)), st.sampled_from([0.0, 2e-3]), STEPS)
def test_c_rk4_gives_the_same_doubles_as_plant_sim(
    fw: Firmware, name: str, tau: float, steps: list[tuple[float, float, int]]
) -> None:
    sc = BUILTIN[name]
    p = sc.plant.with_(tau_sv=tau)
    ref, c = Plant(p, sc.build_disturbances()), CPlant(fw, p, sc.build_disturbances())
    s0 = initial_state(sc)
    ref.set_state(s0, 0.9)  # the jerk and force steps switch on at 1 s
    c.set_state(s0, 0.9)
    for u, period, n in steps:
        try:
            ref.advance(u, period, n)
        except PlantLimitError as exc:
            with pytest.raises(PlantLimitError, match=re.escape(str(exc))):
                c.advance(u, period, n)
            return
        c.advance(u, period, n)
        assert bits(c.s) == bits(ref.s)
        assert c.t == ref.t
        assert bits(c.start_rate) == bits(ref.start_rate)
        if not all(map(math.isfinite, ref.s)):
            return


def test_both_leakage_forms_are_covered() -> None:
    forms = {sc.plant.leakage for sc in BUILTIN.values()}
    assert forms == {"remark2", "physical"}


@settings(max_examples=60, deadline=None)
@given(
    st.sampled_from(sorted(BUILTIN)),
    st.sampled_from([0.0, 2e-3]),
    st.floats(0.0, 3.0),
    st.one_of(st.floats(-0.2, 0.2), st.floats(-8.0, 8.0)),
    st.lists(st.floats(-1.0, 1.0), min_size=5, max_size=5),
)
def test_c_rhs_gives_the_same_doubles_as_plant_sim(
    fw: Firmware, name: str, tau: float, t: float, u: float, offsets: list[float]
) -> None:
    """The derivative the bench records at each sample: the same 64-bit patterns as Plant.rhs, at
    states around the initial one (pressures beyond the supply and below the tank included)."""
    sc = BUILTIN[name]
    p = sc.plant.with_(tau_sv=tau)
    ref, c = Plant(p, sc.build_disturbances()), CPlant(fw, p, sc.build_disturbances())
    s0 = initial_state(sc)
    scale = (0.05, 0.5, 0.6 * p.P_s, 0.6 * p.P_s, 3.0)
    s = [x + d * k for x, d, k in zip(s0, offsets, scale, strict=True)]
    assert bits(c.rhs(t, s, u)) == bits(ref.rhs(t, s, u))


def test_c_profiles_and_rk4_under_sanitizers(tmp_path: Path) -> None:
    """firmware/tests/host_bench_plant.c with host/bench_plant.c under ASan and UBSan (with the
    float-cast and float-division checks): every kind at the awkward doubles, malformed trees,
    the RK4 and right-hand side with the profiles in C equal to the ones given the values."""
    cc = c_compiler("gcc", "cc")
    exe = tmp_path / "host_bench_plant"
    fw_dir = Path(__file__).resolve().parents[1] / "firmware"
    san = ["-fsanitize=address,undefined,float-cast-overflow,float-divide-by-zero", "-fno-sanitize-recover=all"]
    args = [cc, *C_WARN, *san, "-O1", "-g", "-fno-omit-frame-pointer", "-ffp-contract=off"]
    args += [f"-I{fw_dir / 'host'}", f"-I{fw_dir / 'tests'}"]
    args += [
        str(fw_dir / "tests" / "host_bench_plant.c"),
        str(fw_dir / "host" / "bench_plant.c"),
        "-lm",
        "-o",
        str(exe),
    ]
    proc = subprocess.run(args, capture_output=True, text=True, check=False)
    if proc.returncode != 0 and ("asan" in proc.stderr or "ubsan" in proc.stderr):
        missing("the C compiler lacks the sanitizer runtimes (libasan, libubsan)")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    env = {**os.environ, "ASAN_OPTIONS": "detect_leaks=1", "UBSAN_OPTIONS": "print_stacktrace=1"}
    run = subprocess.run([str(exe)], capture_output=True, text=True, check=False, env=env, timeout=120)
    out = run.stdout + run.stderr
    assert run.returncode == 0, out
    m = re.fullmatch(r"host_bench_plant: (\d+) passed, (\d+) failed", run.stdout.strip().splitlines()[-1])
    assert m is not None and int(m.group(1)) > 200 and m.group(2) == "0", out
    assert "runtime error" not in out and "AddressSanitizer" not in out, out
