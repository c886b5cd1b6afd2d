"""Firmware configuration, SIL binding, CLI and build tools.

- The committed default configuration (firmware/src/aseha_config_default.c) is what
  tools/gen_fw_config.py generates from the Python DEFAULT set (``--check``), and the generator's
  field set is exactly the C struct's (so Python and C cannot drift).
- The SIL's cffi view of the structs matches the library (sizes), every supported observer /
  controller pair runs, CNISMC is refused with a message naming the MIL backend.
- A missing C compiler or ARM tool gives an error naming it (not a traceback).
- ``aseha run`` defaults to the SIL backend; ``aseha firmware size`` prints text/data/bss of the
  Cortex-M4 build (needs arm-none-eabi-gcc: skipped on a developer machine, failing under CI=true).
- Host instructions per ECU step (callgrind, needs valgrind): a regression guard, with the project's
  goal stated beside it.
"""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import sil_support as sup

from ecu_emulator.bench.no_bus import run_closed_loop
from ecu_emulator.cli import main
from ecu_emulator.config import DEFAULT, PRINTED, ParamSet
from ecu_emulator.ecu.sil import build as firmware_build
from ecu_emulator.ecu.sil.fw_config import FIELDS, FwConfigError, build_config, flatten
from ecu_emulator.scenario import BUILTIN

ROOT = Path(__file__).resolve().parents[1]

# regression guards of benchmarks/bench_sil.py, about 15 % above the measured cost of the
# delay-aware task (3450 / 3667 without delay, 4432 / 7382 with an echoed 0.5 / 4.5 ms delay;
# the paper's task alone was 1937 / 2154: the second estimator's RK4, the time-aligned applied
# input and the echo handling are the difference, firmware/README.md "Performance")
MAX_INSTR_PER_STEP = {"deadzone": 4000, "adapting": 4250, "delay500": 5100, "delay4500": 8500}


def test_generated_default_config_is_current() -> None:
    proc = subprocess.run(
        [sys.executable, str(ROOT / "tools" / "gen_fw_config.py"), "--check"], capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_generator_notices_a_change() -> None:
    assert build_config(PRINTED) != build_config(DEFAULT)
    sys.path.insert(0, str(ROOT / "tools"))
    import gen_fw_config

    assert "aseha_config_default" in gen_fw_config.render()


def _fields(ffi: Any, ctype: Any, prefix: str = "") -> set[str]:
    out: set[str] = set()
    for name, f in ctype.fields:
        t = f.type
        if t.kind == "struct":
            out |= _fields(ffi, t, f"{prefix}{name}.")
        else:
            out.add(f"{prefix}{name}")
    return out


def test_generator_fields_are_the_c_struct() -> None:
    fw = sup.firmware()
    c_fields = _fields(fw.ffi, fw.ffi.typeof("aseha_config_t"))
    py_fields = set(flatten(build_config(DEFAULT)))
    assert c_fields == py_fields
    assert py_fields == set(FIELDS)


def test_abi_sizes_and_config_version() -> None:
    fw = sup.firmware()
    from ecu_emulator.ecu.sil.ffi import ABI_STRUCTS
    from ecu_emulator.ecu.sil.task import new_config

    for i, name in enumerate(ABI_STRUCTS):
        assert fw.lib.ecu_abi_size(i) == fw.ffi.sizeof(name)
    assert new_config(fw, build_config(DEFAULT)).version == fw.macros["ASEHA_CONFIG_VERSION"]
    # the compiled-in default is the generated one
    assert build_config(DEFAULT)["ctl"]["K3"] == fw.lib.aseha_config_default.ctl.K3


@pytest.mark.parametrize(
    ("obs", "ctl"), [(o, c) for o in ("PABESO", "SESO", "VBESO") for c in ("DBLF-CFBC", "FBLF", "ABLF")]
)
def test_every_firmware_pair_runs(obs: str, ctl: str) -> None:
    sup.firmware()
    r = run_closed_loop(dataclasses.replace(BUILTIN["step"], duration=1.0), DEFAULT, obs, ctl, backend="sil")
    assert r.diverged is None and r.metrics["violations"] == 0
    assert r.metrics["max_abs_xi1_m"] < 1e-3


def _modes_of_run(backend: str, ps: ParamSet, sc: Any) -> tuple[Any, list[int]]:
    """A no-bus run and the mode of every release (the task wrapped to record them)."""
    from ecu_emulator.ecu.mil.task import MilEcu
    from ecu_emulator.ecu.sil.task import SilEcu

    cls: Any = SilEcu if backend == "sil" else MilEcu
    modes: list[int] = []
    orig = cls.task

    def task(self: Any, inp: Any) -> Any:
        out = orig(self, inp)
        modes.append(out.mode)
        return out

    cls.task = task
    try:
        r = run_closed_loop(sc, ps, backend=backend)
    finally:
        cls.task = orig
    return r, modes


def test_printed_set_runs_in_the_firmware_and_leaves_run_like_the_reference() -> None:
    """The printed set is linearly unstable (docs/reconstruction.md, section 3): in both the MIL
    and the SIL the oscillation grows until the pressure readings leave the sensor range (the
    plant model lets them go negative), those samples are bridged (DEGRADED) and, after
    n_fault of them, the valve is safe-stated (FAULT). Both leave RUN at the same slot and both
    reach FAULT; past that point the regime is chaotic and the two need not agree (the MIL
    leaves the stroke, the SIL's restarts happen to hold it)."""
    sup.firmware()
    sc = dataclasses.replace(BUILTIN["step"], duration=2.0)
    _, ms = _modes_of_run("sil", PRINTED, sc)
    mil, mm = _modes_of_run("mil", PRINTED, sc)
    first_s = next(i for i, m in enumerate(ms) if m != 1 and i > 0)
    first_m = next(i for i, m in enumerate(mm) if m != 1 and i > 0)
    assert first_s == first_m and 0.3 < first_s * DEFAULT.ecu.T < 1.0
    assert 3 in ms and 3 in mm
    assert mil.diverged is not None and "stroke" in mil.diverged


def test_unrepresentable_parameters_are_named() -> None:
    bad = dataclasses.replace(DEFAULT, observer=dataclasses.replace(DEFAULT.observer, w_max=300.0))
    with pytest.raises(FwConfigError, match="w_max"):
        build_config(bad)
    bad = dataclasses.replace(DEFAULT, controller=dataclasses.replace(DEFAULT.controller, k_inf=1e-4))
    with pytest.raises(FwConfigError, match="k_inf"):
        build_config(bad)


def test_cnismc_is_refused_by_the_sil_and_defaults_to_mil(capsys: pytest.CaptureFixture[str]) -> None:
    from ecu_emulator.ecu.sil.task import SilEcu, SilUnsupportedError

    with pytest.raises(SilUnsupportedError, match="mil"):
        SilEcu(DEFAULT, "PABESO", "CNISMC")
    assert main(["run", "--controller", "CNISMC", "--duration", "0.2", "--bus", "none", "--json"]) == 0
    cap = capsys.readouterr()
    assert json.loads(cap.out)["backend"] == "mil" and "float reference" in cap.err
    assert main(["run", "--controller", "CNISMC", "--backend", "sil", "--duration", "0.2", "--bus", "none"]) == 2
    assert "CNISMC" in capsys.readouterr().err


def test_run_defaults_to_sil(capsys: pytest.CaptureFixture[str]) -> None:
    sup.firmware()
    assert main(["run", "--duration", "0.3", "--bus", "none", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["backend"] == "sil" and d["violations"] == 0


def test_missing_compiler_is_named(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setattr(firmware_build.shutil, "which", lambda _name: None)
    with pytest.raises(firmware_build.MissingToolError, match="cc or gcc"):
        firmware_build.find_c_compiler()

    import ecu_emulator.ecu.sil.task as sil

    def no_cc() -> Any:
        raise firmware_build.MissingToolError("cc or gcc", "install a C99 compiler")

    monkeypatch.setattr(sil, "load_firmware", no_cc)
    assert main(["run", "--duration", "0.1", "--bus", "none"]) == 2
    assert "`cc or gcc`" in capsys.readouterr().err


def test_missing_arm_tool_is_named(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    import shutil

    real = shutil.which
    monkeypatch.setattr(shutil, "which", lambda name: None if name.startswith("arm-none-eabi") else real(name))
    assert main(["firmware", "size"]) == 2
    assert "arm-none-eabi-gcc" in capsys.readouterr().err


def test_firmware_size(capsys: pytest.CaptureFixture[str]) -> None:
    for tool in ("make", "arm-none-eabi-gcc", "arm-none-eabi-size"):
        sup.require_tool(tool)
    assert main(["firmware", "size", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    task = d["ecu_task"]
    assert 2000 < task["text"] < 20000 and task["data"] == 0 and task["bss"] == 0
    for obj in ("pabeso.o", "dblf_cfbc.o", "aseha_model.o", "ecu.o", "fixmath.o"):
        assert d["objects"][obj]["text"] > 0
    assert main(["firmware", "size"]) == 0
    text = capsys.readouterr().out
    assert "text" in text and "data" in text and "bss" in text


def test_instructions_per_step_regression_guard() -> None:
    sup.require_tool("valgrind")
    sup.require_tool("cc")
    sys.path.insert(0, str(ROOT / "benchmarks"))
    import bench_sil

    res = bench_sil.run(full=False)
    for case, limit in MAX_INSTR_PER_STEP.items():
        assert 500 < res[case]["ecu_step"] < limit, (case, res[case])


def test_generator_reads_the_observer_formats_from_pabeso_h(tmp_path: Path) -> None:
    from ecu_emulator.ecu.sil import fw_config

    f = fw_config.header_formats()
    # the RK4 increment formats are the state formats plus the extra bits (pabeso.h), as used
    assert [f[f"PABESO_Q_INC{i}"] for i in range(1, 5)] == [f[f"PABESO_Q_Z{i}"] + f["PABESO_XB"] for i in range(1, 5)]
    assert fw_config._Q_INC == (47, 45, 38, 36) and fw_config.FIELDS["obs.h"][0] == f["PABESO_Q_H"]
    hdr = tmp_path / "pabeso.h"
    hdr.write_text("#define PABESO_H\n#define PABESO_Q_A 3U /**< a */\n#define PABESO_Q_B (PABESO_Q_A + 4U)\n")
    assert fw_config.header_formats(hdr) == {"PABESO_Q_A": 3, "PABESO_Q_B": 7}
    bad = tmp_path / "bad.h"
    bad.write_text("#define PABESO_Q_C (1U << 2U)\n")
    with pytest.raises(ValueError, match="cannot evaluate"):
        fw_config.header_formats(bad)


def test_firmware_c_style_is_clang_formatted(tmp_path: Path) -> None:
    """`make -C firmware format-check` (firmware/.clang-format on src/, tests/, host/) passes; a
    misformatted file fails."""
    sup.require_tool("make")
    sup.require_tool("clang-format")  # skips on a developer machine, fails under CI=true
    proc = firmware_build.run_make("format-check", check=False)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    bad = tmp_path / "bad.c"
    bad.write_text("int f(int x){if(x){return 1;}return 0;}\n")
    style = f"--style=file:{firmware_build.FIRMWARE_DIR / '.clang-format'}"
    proc = subprocess.run(["clang-format", style, "--dry-run", "--Werror", str(bad)], capture_output=True, text=True)
    assert proc.returncode != 0 and "clang-format-violations" in proc.stderr
