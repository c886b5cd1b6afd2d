"""The SIL's one cffi loader (ecu_emulator/ecu/sil/ffi.py): the cdef read from the headers, and a
rebuild seen by the ECU task and the CAN layer alike.

The CAN layer used to cache its library by path: after a rebuild of the firmware in the same
process, a new ECU task ran the new library while a new CAN layer still got the old one. The loader
now keys its cache by the library's content; the test rebuilds a copy of the firmware with a changed
range limit and checks the CAN layers made before and after the rebuild decide differently.
"""

from __future__ import annotations

import os
import re
import shutil
from pathlib import Path

import pytest
import sil_support as sup

from ecu_emulator.canbus import codec
from ecu_emulator.config import DEFAULT
from ecu_emulator.ecu.sil.build import FIRMWARE_DIR
from ecu_emulator.ecu.sil.can_layer import CCanLayer
from ecu_emulator.ecu.sil.ffi import CAN_CDEF, header_cdef, load_firmware
from ecu_emulator.ecu.sil.task import SilEcu

SENSORS_ID = codec.message(codec.PLANT_SENSORS).frame_id
_X_MAX_DEFAULT = re.compile(r"(#define\s+ECU_CAN_X_L_ABS_MAX_RAW_DEFAULT\s+\(\(int32_t\))(\d+)\)")


def test_cdef_comes_from_the_headers() -> None:
    text, macros = header_cdef(("e2e_p02.h", "ecu_can.h"))
    assert text == CAN_CDEF
    assert 'extern "C"' not in text and "#" not in text and "E2E_P02_DATA_ID_LIST_LEN" not in text
    assert "uint8_t data_id_list[16];" in text  # the macro length substituted
    assert macros["ECU_CAN_X_L_ABS_MAX_RAW_DEFAULT"] == 500_000


def test_task_and_can_layer_share_one_binding() -> None:
    sup.require_c_toolchain()
    can_layer = CCanLayer()
    ecu = SilEcu(DEFAULT, "PABESO", "DBLF-CFBC")
    assert can_layer.fw is ecu.fw is load_firmware()


def _frame_at(x_m: float, counter: int) -> bytes:
    return codec.encode_plant_sensors(x_m, 3e6, 1e6, counter)


def test_a_rebuild_reaches_every_new_can_layer(tmp_path: Path) -> None:
    sup.require_c_toolchain()
    fw_dir = tmp_path / "firmware"
    shutil.copytree(FIRMWARE_DIR, fw_dir, ignore=shutil.ignore_patterns("build"))
    before = load_firmware(fw_dir)
    assert load_firmware(fw_dir) is before  # unchanged library: the cached binding

    header = fw_dir / "src" / "ecu_can.h"
    text = header.read_text()
    assert _X_MAX_DEFAULT.search(text), "ecu_can.h no longer defines ECU_CAN_X_L_ABS_MAX_RAW_DEFAULT as expected"
    header.write_text(_X_MAX_DEFAULT.sub(r"\g<1>400000)", text))  # 0.1 m -> 0.08 m
    later = header.stat().st_mtime + 5.0
    os.utime(header, (later, later))

    after = load_firmware(fw_dir)
    assert after is not before and after.digest != before.digest
    old_layer, new_layer = CCanLayer(fw=before), CCanLayer(fw=after)
    new_task = SilEcu(DEFAULT, "PABESO", "DBLF-CFBC", fw=after)
    assert new_task.fw is new_layer.fw
    assert (old_layer.ecu.cfg.x_l_abs_max_raw, new_layer.ecu.cfg.x_l_abs_max_raw) == (500_000, 400_000)
    # x_L = 0.09 m: inside the old stroke limit, outside the rebuilt one
    frame = _frame_at(0.09, 1)
    assert old_layer.rx(0, SENSORS_ID, frame) is not None
    assert new_layer.rx(0, SENSORS_ID, frame) is None
    assert (old_layer.counters.range, new_layer.counters.range) == (0, 1)
    # and a CAN layer made now, the way the bench makes it, gets the rebuilt library
    assert CCanLayer(fw=load_firmware(fw_dir)).fw is after


@pytest.mark.parametrize("bad", ["x", "Sil "])
def test_backend_names_are_checked_in_one_place(bad: str) -> None:
    from ecu_emulator.ecu.factory import make_can_layer

    with pytest.raises(ValueError, match="backend must be one of mil, sil"):
        make_can_layer(bad)
