"""The generated C codec (firmware/generated/): up to date with the DBC, warning-free, and
bit-identical with the Python codec."""

from __future__ import annotations

import random
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from cffi import FFI
from conftest import C_WARN, c_compiler

from ecu_emulator.canbus import codec
from ecu_emulator.canbus.codec import DB, E2E

ROOT = Path(__file__).resolve().parents[1]
GEN = ROOT / "firmware" / "generated"
CFLAGS = C_WARN


def _cc() -> str:
    return c_compiler("gcc", "cc")


def test_generated_code_is_up_to_date() -> None:
    proc = subprocess.run(
        [sys.executable, str(ROOT / "tools" / "gen_dbc_c.py"), "--check"], capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_generated_code_compiles_warning_free(tmp_path: Path) -> None:
    subprocess.run([_cc(), *CFLAGS, "-c", str(GEN / "aseha.c"), "-o", str(tmp_path / "aseha.o")], check=True)


def _cdef_from_header(text: str) -> str:
    """The struct definitions and pack/unpack/init prototypes of aseha.h, for cffi."""
    text = re.sub(r"/\*.*?\*/", "", text, flags=re.DOTALL)
    structs = re.findall(r"^struct aseha_\w+_t \{.*?^\};", text, flags=re.DOTALL | re.MULTILINE)
    protos = re.findall(r"^int aseha_\w+_(?:pack|unpack|init)\(.*?\);", text, flags=re.DOTALL | re.MULTILINE)
    assert len(structs) == len(DB.messages) and len(protos) == 3 * len(DB.messages)
    return "\n".join(structs + protos)


@pytest.fixture(scope="module")
def cgen(tmp_path_factory: pytest.TempPathFactory) -> tuple[FFI, Any]:
    out = tmp_path_factory.mktemp("gen") / "libaseha.so"
    subprocess.run([_cc(), *CFLAGS, "-O2", "-shared", "-fPIC", str(GEN / "aseha.c"), "-o", str(out)], check=True)
    ffi = FFI()
    ffi.cdef(_cdef_from_header((GEN / "aseha.h").read_text()))
    return ffi, ffi.dlopen(str(out))


def _c_name(name: str) -> str:
    from cantools.database.can.c_source import camel_to_snake_case

    return camel_to_snake_case(name)


def _random_values(msg_name: str, rng: random.Random) -> dict[str, float | int]:
    values: dict[str, float | int] = {}
    for sig in codec.payload_signals(msg_name):
        assert sig.minimum is not None and sig.maximum is not None
        if sig.scale == 1:
            values[sig.name] = rng.randint(int(sig.minimum), int(sig.maximum))
        else:
            values[sig.name] = rng.uniform(float(sig.minimum), float(sig.maximum))
    return values


@pytest.mark.parametrize("name", [m.name for m in DB.messages])
def test_c_pack_unpack_equals_python_codec(cgen: tuple[FFI, Any], name: str) -> None:
    ffi, lib = cgen
    msg = DB.get_message_by_name(name)
    cname = _c_name(name)
    pack, unpack = getattr(lib, f"aseha_{cname}_pack"), getattr(lib, f"aseha_{cname}_unpack")
    rng = random.Random(name)
    for i in range(200):
        frame = codec.encode(name, _random_values(name, rng), i % 16)
        raw = msg.decode(frame, scaling=False, decode_choices=False)
        assert isinstance(raw, dict)
        # unpack: the C struct holds the raw values cantools decodes
        s = ffi.new(f"struct aseha_{cname}_t *")
        assert unpack(s, frame, 8) == 0
        for sig in msg.signals:
            assert getattr(s, _c_name(sig.name)) == raw[sig.name], f"{name}.{sig.name}"
        # pack: the bytes equal the Python codec's frame (CRC and counter included)
        buf = ffi.new("uint8_t[8]")
        assert pack(buf, s, 8) == 8
        assert bytes(ffi.buffer(buf, 8)) == frame
    assert unpack(ffi.new(f"struct aseha_{cname}_t *"), b"\0" * 7, 7) < 0  # short frame: -EINVAL


def test_e2e_header_matches_the_dbc(tmp_path: Path) -> None:
    text = (GEN / "aseha_e2e.h").read_text()
    for name, cfg in E2E.items():
        p = f"ASEHA_{_c_name(name).upper()}"
        ids = re.search(rf"#define {p}_E2E_DATA_ID_LIST \{{ (.*?) \}}", text)
        assert ids is not None, name
        assert tuple(int(v.rstrip("u"), 16) for v in ids.group(1).split(", ")) == cfg.data_id_list
        assert f"#define {p}_E2E_MAX_DELTA_COUNTER ({cfg.max_delta_counter}u)" in text
        assert f"#define {p}_E2E_DATA_LENGTH ({cfg.data_length}u)" in text
    # the initialisers fit e2e_p02_config_t and protect like the Python codec
    src = tmp_path / "t.c"
    src.write_text(
        '#include <stdio.h>\n#include "e2e_p02.h"\n#include "aseha_e2e.h"\n'
        "static const e2e_p02_config_t cfg = ASEHA_PLANT_SENSORS_E2E_P02_CONFIG;\n"
        "int main(void) {\n"
        "    uint8_t d[8] = {0u, 0u, 1u, 2u, 3u, 4u, 5u, 6u};\n"
        "    e2e_p02_protect_counter(&cfg, 9u, d);\n"
        '    printf("%02x%02x\\n", d[0], d[1]);\n'
        "    return 0;\n}\n"
    )
    exe = tmp_path / "t"
    subprocess.run(
        [
            _cc(),
            *CFLAGS,
            f"-I{ROOT / 'firmware' / 'src'}",
            f"-I{GEN}",
            str(src),
            str(ROOT / "firmware" / "src" / "e2e_p02.c"),
            "-o",
            str(exe),
        ],
        check=True,
    )
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.strip()
    assert out == codec.protect("PlantSensors", bytes([0, 0, 1, 2, 3, 4, 5, 6]), 9)[:2].hex()
