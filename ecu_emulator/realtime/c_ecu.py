"""The C virtual ECU (firmware/targets/linux): built with ``make -C firmware linux``, and its
command line for a scenario and parameter set. Its configuration is the firmware's own
``aseha_config_t``, filled through cffi exactly as the SIL ECU fills it and written as raw bytes
(the program and the cffi library are built by the same host compiler, so the layout is one)."""

from __future__ import annotations

import tempfile
from pathlib import Path

from ecu_emulator.config import ParamSet
from ecu_emulator.ecu.sil.build import FIRMWARE_DIR, FirmwareBuildError, run_make
from ecu_emulator.ecu.sil.ffi import load_firmware
from ecu_emulator.ecu.sil.fw_config import build_config
from ecu_emulator.ecu.sil.task import new_config
from ecu_emulator.realtime.pair import START_LEAD_US
from ecu_emulator.scenario import Scenario

BINARY = FIRMWARE_DIR / "build" / "linux" / "aseha-ecu-linux"
TAIL_S = 0.005  # the ECU runs this long past the plant's last sample (less than its FAULT timeout)


def build_c_ecu() -> Path:
    run_make("linux")
    if not BINARY.is_file():
        raise FirmwareBuildError(f"make linux succeeded but {BINARY} does not exist")
    return BINARY


def config_bytes(ps: ParamSet, observer: str = "PABESO", controller: str = "DBLF-CFBC") -> bytes:
    fw = load_firmware()
    cfg = new_config(fw, build_config(ps, observer, controller))
    return bytes(fw.ffi.buffer(cfg))


def c_ecu_command(
    sc: Scenario, ps: ParamSet, channel: str, slowdown: int = 1, workdir: Path | None = None
) -> list[str]:
    """``aseha-ecu-linux`` for this run (without ``-e``, which the pair adds); ``slowdown`` as
    ``aseha run --slowdown`` (an integer for the C program: ``-k``)."""
    exe = build_c_ecu()
    wd = workdir if workdir is not None else Path(tempfile.mkdtemp(prefix="aseha-c-ecu-"))
    cfg = wd / "aseha_config.bin"
    cfg.write_bytes(config_bytes(ps))
    return [
        str(exe),
        "-i",
        channel,
        "-d",
        f"{(sc.duration + TAIL_S) * slowdown + START_LEAD_US * 1e-6 + 0.2:.6f}",  # -d counts from its start
        "-k",
        str(slowdown),
        "-c",
        str(cfg),
        "-A",
        repr(sc.ref_amplitude),
        "-F",
        repr(sc.ref_freq_hz),
    ]
