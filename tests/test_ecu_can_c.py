"""firmware/src/ecu_can.c (the ECU's CAN handling) through cffi against the Python codec.

The C (ecu_can.c + e2e_p02.c + the generated aseha.c) is compiled here into a shared library in
a pytest tmp dir and loaded in cffi ABI mode. The independent reference is
``ecu_emulator.canbus.codec`` (cantools encode/decode, cantools' Profile-2 CRC, ``Receiver`` /
``E2EReceiver``):

- frames encoded by the codec are accepted by the C and give identical raw values;
- frames packed by the C decode in Python, pass its E2E check and carry the saturated values;
- a randomized bus (seeded, ~2500 frames, plus hypothesis sequences) with drops, repeats, frozen
  counters, jumps, bit flips, wrong DLCs, unknown and foreign ids, out-of-stroke positions,
  clipped pressures, silences and the u32 microsecond clock wrapping gives the same decisions,
  counters, mailbox and E2E state in C and in the Python receiver plus a small model of what the
  codec has no concept of (the RANGE plausibility check and staleness, as ecu_can.h states them).

The plain-C unit test firmware/tests/test_ecu_can.c runs here under ASan + UBSan. A missing C
compiler skips on a developer machine and fails when CI=true.
"""

from __future__ import annotations

import os
import random
import re
import shutil
import subprocess
from collections import Counter
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
from cffi import FFI
from conftest import C_WARN, missing
from hypothesis import given, settings
from hypothesis import strategies as st

from ecu_emulator.canbus import codec
from ecu_emulator.canbus.codec import DB, E2E, E2EReceiver, EcuMode, Receiver, RxStatus
from ecu_emulator.ecu.sil.ffi import CAN_CDEF as SIL_CDEF

ROOT = Path(__file__).resolve().parents[1]
FW = ROOT / "firmware"
SRC, GEN = FW / "src", FW / "generated"
C_SOURCES = [SRC / "ecu_can.c", SRC / "e2e_p02.c", GEN / "aseha.c"]
C_TEST = FW / "tests" / "test_ecu_can.c"
HEADER = SRC / "ecu_can.h"
WARN = C_WARN
INCLUDES = [f"-I{SRC}", f"-I{GEN}"]
SAN = ["-fsanitize=undefined,address", "-fno-sanitize-recover=all", "-fno-omit-frame-pointer", "-g", "-O1"]

U32 = 1 << 32
PS_ID = codec.message(codec.PLANT_SENSORS).frame_id
FOREIGN_IDS = tuple(m.frame_id for m in DB.messages if m.frame_id != PS_ID)
Q_X = codec.resolution(codec.PLANT_SENSORS, "x_L")  # 2e-7 m
Q_P = codec.resolution(codec.PLANT_SENSORS, "P_p")  # 6.4 kPa

# ecu_can.h defaults (checked against the C in test_defaults_and_layout).
STALE_TIMEOUT_US = 3000
X_ABS_MAX_RAW = 500_000
P_MIN_RAW, P_MAX_RAW = 0, codec.raw_maximum(codec.PLANT_SENSORS, "P_p") - 1  # the top raw value = clipped

# ecu_can_rx_status_t
ACCEPTED, UNKNOWN_ID, WRONG_DLC, CRC_ERROR, REPEATED, WRONG_SEQUENCE, RANGE = range(7)
STATUS_NAMES = ("ACCEPTED", "UNKNOWN_ID", "WRONG_DLC", "CRC_ERROR", "REPEATED", "WRONG_SEQUENCE", "RANGE")
C_OF_PY = {
    RxStatus.WRONG_DLC: WRONG_DLC,
    RxStatus.CRC_ERROR: CRC_ERROR,
    RxStatus.REPEATED: REPEATED,
    RxStatus.WRONG_SEQUENCE: WRONG_SEQUENCE,
    RxStatus.UNKNOWN_ID: UNKNOWN_ID,
}

CDEF = SIL_CDEF + "long layout_probe(int index);\n"

# (struct, field or None for sizeof): the probe compiled with the real header returns them, so a
# cdef that drifts from ecu_can.h fails here instead of corrupting memory.
LAYOUT: tuple[tuple[str, str | None], ...] = (
    ("ecu_can_config_t", None),
    ("ecu_can_config_t", "x_l_abs_max_raw"),
    ("ecu_can_config_t", "p_min_raw"),
    ("ecu_can_config_t", "p_max_raw"),
    ("ecu_can_counters_t", None),
    *(("ecu_can_counters_t", f) for f in ("wrong_dlc", "crc_error", "repeated", "wrong_sequence", "range", "stale")),
    ("ecu_can_counters_t", "lost"),
    ("ecu_can_mailbox_t", None),
    *(("ecu_can_mailbox_t", f) for f in ("p_p_raw", "p_r_raw", "rx_time_us", "seq", "counter", "lost", "valid")),
    ("ecu_can_sensors_t", None),
    *(
        ("ecu_can_sensors_t", f)
        for f in ("p_p_raw", "p_r_raw", "rx_time_us", "age_us", "seq", "counter", "lost", "valid", "stale")
    ),
    ("ecu_can_t", None),
    *(
        ("ecu_can_t", f)
        for f in (
            "rx_e2e",
            "tx_valve",
            "tx_status1",
            "tx_status2",
            "mailbox",
            "cnt",
            "stale_latched",
            "release_counter",
        )
    ),
)


# --------------------------------------------------------------------------------------------
# Tool policy and library
# --------------------------------------------------------------------------------------------
def _gcc() -> str:
    cc = shutil.which("gcc")
    if cc is None:
        missing("`gcc` not on PATH: the firmware's ecu_can.c cannot be compiled")
    return cc


def _compile(args: list[str], what: str) -> None:
    proc = subprocess.run(args, capture_output=True, text=True, check=False)
    assert proc.returncode == 0, f"{what} failed:\n{' '.join(args)}\n{proc.stdout}{proc.stderr}"


def _probe_source() -> str:
    rows = []
    for struct, member in LAYOUT:
        rows.append(f"(long)sizeof({struct})" if member is None else f"(long)offsetof({struct}, {member})")
    body = ",\n    ".join(rows)
    return (
        '#include <stddef.h>\n#include "ecu_can.h"\n'
        "long layout_probe(int index);\n"
        f"static const long LAYOUT[] = {{\n    {body}\n}};\n"
        "long layout_probe(int index)\n{\n"
        "    return ((index >= 0) && ((size_t)index < sizeof LAYOUT / sizeof LAYOUT[0])) ? LAYOUT[index] : -1L;\n}\n"
    )


@dataclass
class CLib:
    ffi: FFI
    lib: Any


@pytest.fixture(scope="module")
def c(tmp_path_factory: pytest.TempPathFactory) -> CLib:
    cc = _gcc()
    out = tmp_path_factory.mktemp("ecu_can")
    probe = out / "layout_probe.c"
    probe.write_text(_probe_source())
    so = out / "libecu_can.so"
    srcs = [str(p) for p in [*C_SOURCES, probe]]
    _compile([cc, *WARN, "-O2", "-shared", "-fPIC", *INCLUDES, *srcs, "-o", str(so)], "building libecu_can.so")
    ffi = FFI()
    ffi.cdef(CDEF)
    return CLib(ffi, ffi.dlopen(str(so)))


# --------------------------------------------------------------------------------------------
# Helpers
# --------------------------------------------------------------------------------------------
def new_ecu(c: CLib, **cfg: int) -> Any:
    ecu = c.ffi.new("ecu_can_t *")
    if cfg:
        conf = c.ffi.new("ecu_can_config_t *")
        c.lib.ecu_can_default_config(conf)
        for key, val in cfg.items():
            setattr(conf, key, val)
        assert c.lib.ecu_can_init(ecu, conf) == 0
    else:
        assert c.lib.ecu_can_init(ecu, c.ffi.NULL) == 0
    return ecu


def rx(c: CLib, ecu: Any, frame_id: int, data: bytes, now_us: int) -> int:
    """ecu_can_rx with DLC = len(data); the C reads the 8-byte buffer only when DLC is 8."""
    buf = c.ffi.new("uint8_t[8]", (data + bytes(8))[:8])
    return int(c.lib.ecu_can_rx(ecu, frame_id, len(data) & 0xFF, buf, now_us % U32))


def sensors(c: CLib, ecu: Any, now_us: int) -> Any:
    out = c.ffi.new("ecu_can_sensors_t *")
    c.lib.ecu_can_sensors(ecu, now_us % U32, out)
    return out


def pack(c: CLib, fn: Any, ecu: Any, *args: int) -> bytes:
    out = c.ffi.new("uint8_t[8]")
    assert fn(ecu, *args, out) == 8
    return bytes(c.ffi.buffer(out, 8))


def raw_of(value: float, q: float) -> int:
    """The raw integer of a physical value the codec decoded (exact: it is raw * q)."""
    raw = round(value / q)
    assert abs(value / q - raw) < 1e-6, (value, q)
    return raw


def plant_raw(frame: codec.DecodedFrame) -> tuple[int, int, int]:
    s = frame.signals
    return raw_of(float(s["x_L"]), Q_X), raw_of(float(s["P_p"]), Q_P), raw_of(float(s["P_r"]), Q_P)


def plausible(x: int, p_p: int, p_r: int) -> bool:
    """ecu_can.h's plausibility rule with the default configuration."""
    return abs(x) <= X_ABS_MAX_RAW and P_MIN_RAW <= p_p <= P_MAX_RAW and P_MIN_RAW <= p_r <= P_MAX_RAW


def encode_ps_raw(x: int, p_p: int, p_r: int, counter: int) -> bytes:
    """A PlantSensors frame from raw values, encoded by the Python codec (saturating like the plant)."""
    return codec.encode_plant_sensors(x * Q_X, p_p * Q_P, p_r * Q_P, counter, saturate=True)


def counters(ecu: Any) -> dict[str, int]:
    n = ecu.cnt
    return {
        k: int(getattr(n, k))
        for k in ("unknown_id", "wrong_dlc", "crc_error", "repeated", "wrong_sequence", "range", "stale", "lost")
    }


# --------------------------------------------------------------------------------------------
# Layout, constants
# --------------------------------------------------------------------------------------------
def test_defaults_and_layout(c: CLib) -> None:
    for i, (struct, member) in enumerate(LAYOUT):
        want = c.ffi.sizeof(struct) if member is None else c.ffi.offsetof(struct, member)
        assert c.lib.layout_probe(i) == want, (struct, member)
    cfg = c.ffi.new("ecu_can_config_t *")
    c.lib.ecu_can_default_config(cfg)
    assert (cfg.stale_timeout_us, cfg.x_l_abs_max_raw, cfg.p_min_raw, cfg.p_max_raw) == (
        STALE_TIMEOUT_US,
        X_ABS_MAX_RAW,
        P_MIN_RAW,
        P_MAX_RAW,
    )
    # 0.1 m stroke limit in raw units; the top raw pressure is the top of the DBC range (the clip value)
    assert round(0.1 / Q_X) == X_ABS_MAX_RAW
    p_max_sig = codec.message(codec.PLANT_SENSORS).get_signal_by_name("P_p").maximum
    assert p_max_sig is not None and round(p_max_sig / Q_P) == P_MAX_RAW + 1


def _header_constants() -> dict[str, int]:
    text = HEADER.read_text()
    found = re.findall(r"^#define (ECU_CAN_\w+)\s+\(\(\w+\)(-?\d+)u?\)", text, flags=re.MULTILINE)
    return {name: int(val) for name, val in found}


def _raw_range(msg: str, sig: str) -> tuple[int, int]:
    s = codec.message(msg).get_signal_by_name(sig)
    assert s.minimum is not None and s.maximum is not None
    return round(s.minimum / s.scale), round(s.maximum / s.scale)


def test_header_raw_ranges_equal_the_dbc() -> None:
    k = _header_constants()
    x_lo, x_hi = _raw_range(codec.PLANT_SENSORS, "x_L")
    assert k["ECU_CAN_X_L_ABS_RAW_LIMIT"] == -x_lo == x_hi + 1
    assert (k["ECU_CAN_XI1_RAW_MIN"], k["ECU_CAN_XI1_RAW_MAX"]) == _raw_range(codec.ECU_STATUS1, "xi1")
    assert (k["ECU_CAN_Z4_RAW_MIN"], k["ECU_CAN_Z4_RAW_MAX"]) == _raw_range(codec.ECU_STATUS1, "z4")
    assert (0, k["ECU_CAN_W_OPT_RAW_MAX"]) == _raw_range(codec.ECU_STATUS2, "w_opt")
    assert (0, k["ECU_CAN_K_RAW_MAX"]) == _raw_range(codec.ECU_STATUS2, "k")
    assert (
        (0, k["ECU_CAN_MODE_RAW_MAX"])
        == _raw_range(codec.ECU_STATUS1, "mode")
        == _raw_range(codec.VALVE_COMMAND, "mode")
    )
    for sig in ("rx_crc_errors", "rx_counter_errors", "rx_dlc_errors", "rx_stale", "rx_range"):
        assert (0, k["ECU_CAN_FAULT_COUNT_MAX"]) == _raw_range(codec.ECU_STATUS2, sig)
    assert k["ECU_CAN_STALE_TIMEOUT_US_DEFAULT"] == STALE_TIMEOUT_US
    assert k["ECU_CAN_X_L_ABS_MAX_RAW_DEFAULT"] == X_ABS_MAX_RAW
    assert (k["ECU_CAN_P_MIN_RAW_DEFAULT"], k["ECU_CAN_P_MAX_RAW_DEFAULT"]) == (P_MIN_RAW, P_MAX_RAW)
    assert E2E[codec.PLANT_SENSORS].max_delta_counter == 3  # what the docs of ecu_can.h quote


# --------------------------------------------------------------------------------------------
# Python -> C
# --------------------------------------------------------------------------------------------
def test_python_encoded_frames_are_accepted_with_identical_raw_values(c: CLib) -> None:
    rng = random.Random(20240611)
    ecu = new_ecu(c)
    edge = [(500_000, 0, P_MAX_RAW), (-500_000, P_MAX_RAW, 0), (0, 0, 0), (1, 1, 1), (-1, 2_780, 440)]
    exact = edge + [
        (rng.randint(-X_ABS_MAX_RAW, X_ABS_MAX_RAW), rng.randint(0, P_MAX_RAW), rng.randint(0, P_MAX_RAW))
        for _ in range(500)
    ]
    frames: list[tuple[bytes, tuple[int, int, int] | None]] = [
        (encode_ps_raw(*v, (i + 1) % 16), v) for i, v in enumerate(exact)
    ]
    # and physical values that are not multiples of q: the codec rounds, the C sees its raw
    for i in range(len(frames), len(frames) + 300):
        x, p_p, p_r = rng.uniform(-0.0999, 0.0999), rng.uniform(0, 2.6e7), rng.uniform(0, 2.6e7)
        frames.append((codec.encode_plant_sensors(x, p_p, p_r, (i + 1) % 16), None))
    for i, (data, given_raw) in enumerate(frames):
        counter = (i + 1) % 16
        py = codec.decode(PS_ID, data)
        assert py.status is RxStatus.CRC_OK
        want = plant_raw(py)
        # the same raw values straight from cantools, without scaling
        raw = codec.message(codec.PLANT_SENSORS).decode(data, scaling=False, decode_choices=False)
        assert isinstance(raw, dict)
        assert want == (raw["x_L"], raw["P_p"], raw["P_r"])
        if given_raw is not None:
            assert want == given_raw
        now = 1000 * (i + 1)
        assert rx(c, ecu, PS_ID, data, now) == ACCEPTED, (i, want)
        s = sensors(c, ecu, now)
        assert (s.x_l_raw, s.p_p_raw, s.p_r_raw, s.counter, s.valid, s.stale, s.age_us) == (*want, counter, 1, 0, 0)
        assert s.seq == i + 1
    assert all(v == 0 for v in counters(ecu).values())


def test_python_frames_outside_the_plausible_range_are_refused(c: CLib) -> None:
    ecu = new_ecu(c)
    assert rx(c, ecu, PS_ID, encode_ps_raw(7, 8, 9, 1), 0) == ACCEPTED
    clip = P_MAX_RAW + 1
    bad = [(500_001, 8, 9), (-500_001, 8, 9), (524_287, 8, 9), (-524_288, 8, 9), (7, clip, 9), (7, 8, clip)]
    for i, (x, p_p, p_r) in enumerate(bad):
        data = encode_ps_raw(x, p_p, p_r, i + 2)
        assert plant_raw(codec.decode(PS_ID, data)) == (x, p_p, p_r)
        assert rx(c, ecu, PS_ID, data, 1000) == RANGE
    # the plant's saturating encode of a pressure beyond the sensor range is the clip value
    clipped = codec.encode_plant_sensors(0.0, 3.0e7, 1.0e6, 8, saturate=True)
    assert rx(c, ecu, PS_ID, clipped, 1000) == RANGE
    s = sensors(c, ecu, 1000)
    assert (s.x_l_raw, s.p_p_raw, s.p_r_raw, s.counter, s.rx_time_us) == (7, 8, 9, 1, 0)
    assert counters(ecu)["range"] == 7
    assert rx(c, ecu, PS_ID, encode_ps_raw(1, 2, 3, 9), 2000) == ACCEPTED  # in sequence after them
    assert ecu.mailbox.lost == 0


# --------------------------------------------------------------------------------------------
# C -> Python
# --------------------------------------------------------------------------------------------
def test_c_valve_command_decodes_in_python(c: CLib) -> None:
    rng = random.Random(7)
    ecu = new_ecu(c)
    receiver = E2EReceiver(codec.VALVE_COMMAND)
    i32 = (-(2**31), 2**31 - 1)
    sensor_counter = 0
    for i in range(60):
        if i % 3 == 1:  # a new sample now and then: the command names the sample of its release
            sensor_counter = (i // 3 + 5) % 16
            assert rx(c, ecu, PS_ID, encode_ps_raw(i, i, i, sensor_counter), 1000 * i) == ACCEPTED
        c.lib.ecu_can_note_release(ecu, 1000 * i)
        u = [*i32, 0, -1, 1][i] if i < 5 else rng.randint(*i32)
        mode = rng.randint(0, 255)
        data = pack(c, c.lib.ecu_can_pack_valve_command, ecu, u, mode)
        f = codec.decode_valve_command(data, receiver)  # raises unless CRC and counter are accepted
        assert receiver.status is not None and receiver.status.accepted and receiver.lost_data == 0
        assert f.counter == (i + 1) % 16
        assert raw_of(f.u, 1e-9) == u
        assert f.mode == EcuMode(min(mode, 3))
        assert f.sensor_counter == sensor_counter
        # bit-identical with the Python codec's encoding of the same values
        assert data == codec.encode_valve_command(f.u, f.counter, mode=f.mode, sensor_counter=f.sensor_counter)


def test_c_status_frames_decode_in_python_with_saturation(c: CLib) -> None:
    rng = random.Random(8)
    ecu = new_ecu(c)
    rx1, rx2 = E2EReceiver(codec.ECU_STATUS1), E2EReceiver(codec.ECU_STATUS2)
    xi_lo, xi_hi = _raw_range(codec.ECU_STATUS1, "xi1")
    z_lo, z_hi = _raw_range(codec.ECU_STATUS1, "z4")
    w_hi, k_hi = _raw_range(codec.ECU_STATUS2, "w_opt")[1], _raw_range(codec.ECU_STATUS2, "k")[1]
    i32 = (-(2**31), 2**31 - 1)
    for i in range(50):
        mode = rng.randint(0, 6)
        xi1 = rng.choice([rng.randint(*i32), rng.randint(xi_lo, xi_hi), xi_lo - 1, xi_hi + 1, *i32])
        z4 = rng.choice([rng.randint(*i32), rng.randint(z_lo, z_hi), z_lo - 1, z_hi + 1, *i32])
        f1 = codec.decode_ecu_status1(pack(c, c.lib.ecu_can_pack_status1, ecu, mode, xi1, z4), rx1)
        assert f1.counter == (i + 1) % 16 and rx1.lost_data == 0
        assert f1.mode == EcuMode(min(mode, 3))
        assert raw_of(f1.xi1, 2e-8) == min(max(xi1, xi_lo), xi_hi)
        assert raw_of(f1.z4, 0.004) == min(max(z4, z_lo), z_hi)

        w = rng.choice([rng.randint(*i32), rng.randint(0, w_hi), -1, w_hi + 1, *i32])
        k = rng.choice([rng.randint(*i32), rng.randint(0, k_hi), -1, k_hi + 1, *i32])
        f2 = codec.decode_ecu_status2(pack(c, c.lib.ecu_can_pack_status2, ecu, w, k), rx2)
        assert f2.counter == (i + 1) % 16 and rx2.lost_data == 0
        assert raw_of(f2.w_opt, 0.0625) == min(max(w, 0), w_hi)
        assert raw_of(f2.k, Q_X) == min(max(k, 0), k_hi)


# --------------------------------------------------------------------------------------------
# Randomized bus: C against the Python receiver (+ a model of RANGE and staleness)
# --------------------------------------------------------------------------------------------
KIND_WEIGHTS = {
    "next": 4,  # the next frame, in sequence
    "drop": 1,  # 1..6 frames lost before it
    "repeat": 1,  # the last frame again (duplicate)
    "frozen": 1,  # new values under the previous counter
    "jump": 1,  # any counter step 0..15
    "flip": 1,  # 1..3 bit errors
    "dlc": 1,  # wrong data length
    "unknown": 1,  # an id the DBC does not have
    "foreign": 1,  # a valid ValveCommand / EcuStatus frame (the ECU's own messages)
    "implausible": 1,  # x_L beyond 0.1 m or a clipped pressure
    "silence": 1,  # 2..8 ms without frames
    "release": 3,  # a task release: staleness, mailbox, ValveCommand, EcuStatus2
}
KINDS = tuple(kind for kind, weight in KIND_WEIGHTS.items() for _ in range(weight))


@dataclass
class Model:
    """What ecu_can.h promises beyond the codec: the mailbox, RANGE, staleness, counters."""

    receiver: Receiver = field(default_factory=Receiver)
    mailbox: tuple[int, int, int, int, int, int] | None = None  # x, p_p, p_r, counter, lost, t
    seq: int = 0
    latched: bool = False
    release_counter: int = 0
    cnt: Counter[str] = field(default_factory=Counter)

    def rx(self, frame_id: int, data: bytes, now: int) -> int:
        py = self.receiver.decode(frame_id, data)
        if frame_id != PS_ID:
            self.cnt["unknown_id"] += 1
            return UNKNOWN_ID
        if not py.accepted:
            want = C_OF_PY[py.status]
            key = {WRONG_DLC: "wrong_dlc", CRC_ERROR: "crc_error", REPEATED: "repeated"}.get(want, "wrong_sequence")
            self.cnt[key] += 1
            return want
        assert py.status in (RxStatus.OK, RxStatus.INITIAL, RxStatus.OK_SOME_LOST) and py.counter is not None
        self.cnt["lost"] += py.lost
        x, p_p, p_r = plant_raw(py)
        if not plausible(x, p_p, p_r):
            self.cnt["range"] += 1
            return RANGE
        self.mailbox = (x, p_p, p_r, py.counter, py.lost, now % U32)
        self.seq += 1
        self.latched = False
        return ACCEPTED

    def age(self, now: int) -> int:
        assert self.mailbox is not None
        d = (now - self.mailbox[5]) % U32
        return 0 if d >= 2**31 else d

    def stale(self, now: int) -> bool:
        return self.mailbox is None or self.latched or self.age(now) > STALE_TIMEOUT_US

    def release(self, now: int) -> None:
        if self.mailbox is not None and self.stale(now):
            self.cnt["stale"] += 1
            self.latched = True
        self.release_counter = self.mailbox[3] if self.mailbox is not None else 0


@dataclass
class Plant:
    """The frame source: a PlantSensors sender plus a bus that damages frames."""

    rng: random.Random
    counter: int = 0
    last: bytes = b""

    def values(self, implausible: bool = False) -> tuple[int, int, int]:
        r = self.rng
        if implausible:
            return r.choice(
                [
                    (r.choice([-1, 1]) * r.randint(X_ABS_MAX_RAW + 1, 524_287), r.randint(0, P_MAX_RAW), 5),
                    (r.randint(-1000, 1000), P_MAX_RAW + 1, r.randint(0, P_MAX_RAW + 1)),
                    (r.randint(-1000, 1000), r.randint(0, P_MAX_RAW + 1), P_MAX_RAW + 1),
                ]
            )
        return r.randint(-X_ABS_MAX_RAW, X_ABS_MAX_RAW), r.randint(0, P_MAX_RAW), r.randint(0, P_MAX_RAW)

    def send(self, step: int = 1, implausible: bool = False) -> bytes:
        self.counter = (self.counter + step) % 16
        self.last = encode_ps_raw(*self.values(implausible), self.counter)
        return self.last

    def frame(self, kind: str) -> tuple[int, bytes]:
        r = self.rng
        if kind == "drop":  # 1..6 frames lost: delta 2..3 accepted, 4..7 wrong sequence
            return PS_ID, self.send(step=r.randint(2, 7))
        if kind == "repeat" and self.last:
            return PS_ID, self.last
        if kind == "frozen":  # new values, same counter
            self.counter = (self.counter - 1) % 16
            return PS_ID, self.send()
        if kind == "jump":
            return PS_ID, self.send(step=r.randint(0, 15))
        if kind == "flip":
            buf = bytearray(self.send())
            for _ in range(r.choice([1, 1, 2, 3])):
                buf[r.randrange(8)] ^= 1 << r.randrange(8)
            return PS_ID, bytes(buf)
        if kind == "dlc":
            data = self.send()
            n = r.choice([0, 1, 4, 7, 9, 12, 15])
            return PS_ID, (data + bytes(r.randrange(256) for _ in range(8)))[:n]
        if kind == "unknown":
            fid = r.choice([r.randrange(0x800), 0x111, 0x10F, 0x000, 0x7FF])
            return (fid if fid != PS_ID and fid not in FOREIGN_IDS else 0x123), r.randbytes(8)
        if kind == "foreign":  # the ECU's own messages (valid frames): not for this receiver
            fid = r.choice(FOREIGN_IDS)
            name = codec.message(fid).name
            values = {
                "ValveCommand": {"u": 0.001, "mode": 1, "SensorCounter": 3},
                "EcuStatus1": {"mode": 1, "xi1": 1e-4, "z4": 2.0},
                "EcuStatus2": {
                    "w_opt": 15.0,
                    "k": 0.02,
                    "rx_crc_errors": 1,
                    "rx_counter_errors": 0,
                    "rx_dlc_errors": 0,
                    "rx_stale": 0,
                    "rx_range": 0,
                },
            }[name]
            return fid, codec.encode(name, values, r.randrange(16))
        return PS_ID, self.send(implausible=(kind == "implausible"))


def run_bus(c: CLib, ops: Iterable[tuple[str, int]], start_us: int) -> Counter[str]:
    """Drive the C and the model with the same events; compare after every one. Returns the
    statuses seen (for coverage checks)."""
    ecu = new_ecu(c)
    model = Model()
    valve_rx = E2EReceiver(codec.VALVE_COMMAND)
    status2_rx = E2EReceiver(codec.ECU_STATUS2)
    plant = Plant(random.Random(0))
    seen: Counter[str] = Counter()
    now = start_us
    for n_op, (kind, seed) in enumerate(ops):
        plant.rng.seed(seed)
        now += plant.rng.randint(0, 1200)
        if kind == "silence":
            now += plant.rng.randint(2000, 8000)
            continue
        if kind == "release":
            c.lib.ecu_can_note_release(ecu, now % U32)
            model.release(now)
            s = sensors(c, ecu, now)
            assert bool(s.stale) == model.stale(now), n_op
            assert s.valid == (model.mailbox is not None)
            if model.mailbox is not None:
                assert (s.x_l_raw, s.p_p_raw, s.p_r_raw, s.counter, s.lost, s.rx_time_us) == model.mailbox
                assert s.age_us == model.age(now)
            vc = codec.decode_valve_command(pack(c, c.lib.ecu_can_pack_valve_command, ecu, seed - 2**31, 1), valve_rx)
            assert vc.sensor_counter == model.release_counter
            seen["release_stale" if s.stale else "release_fresh"] += 1
            if seed % 4 == 0:
                f2 = codec.decode_ecu_status2(pack(c, c.lib.ecu_can_pack_status2, ecu, 0, 0), status2_rx)
                m = model.cnt
                assert (f2.rx_crc_errors, f2.rx_counter_errors, f2.rx_dlc_errors, f2.rx_stale, f2.rx_range) == (
                    min(15, m["crc_error"]),
                    min(15, m["repeated"] + m["wrong_sequence"]),
                    min(15, m["wrong_dlc"]),
                    min(15, m["stale"]),
                    min(15, m["range"]),
                )
            continue
        fid, data = plant.frame(kind)
        want = model.rx(fid, data, now)
        got = rx(c, ecu, fid, data, now)
        assert STATUS_NAMES[got] == STATUS_NAMES[want], (n_op, kind, fid, data.hex())
        seen[STATUS_NAMES[got]] += 1
        assert counters(ecu) == {k: model.cnt[k] for k in counters(ecu)}, n_op
        ps_rx = model.receiver[codec.PLANT_SENSORS]
        assert bool(ecu.rx_e2e.wait_for_first_data) == (ps_rx.last_valid_counter is None)
        if ps_rx.last_valid_counter is not None:
            assert ecu.rx_e2e.last_valid_counter == ps_rx.last_valid_counter
        mb = ecu.mailbox
        assert mb.seq == model.seq
        if model.mailbox is not None:
            assert (mb.x_l_raw, mb.p_p_raw, mb.p_r_raw, mb.counter, mb.lost, mb.rx_time_us) == model.mailbox
    return seen


def random_ops(rng: random.Random, n: int) -> Iterator[tuple[str, int]]:
    for _ in range(n):
        yield rng.choice(KINDS), rng.randrange(2**32)


def test_randomized_bus_matches_python_receiver(c: CLib) -> None:
    rng = random.Random(0xECA)
    ops = list(random_ops(rng, 4000))
    n_frames = sum(k not in ("release", "silence") for k, _ in ops)
    assert n_frames > 2000
    seen = run_bus(c, ops, start_us=U32 - 1_000_000)  # the us clock wraps after ~1 s
    for name in [*STATUS_NAMES, "release_stale", "release_fresh"]:
        assert seen[name] >= 10, (name, seen)


@settings(max_examples=150, deadline=None)
@given(
    ops=st.lists(st.tuples(st.sampled_from(sorted(KIND_WEIGHTS)), st.integers(0, 2**32 - 1)), max_size=80),
    start=st.integers(0, U32 - 1),
)
def test_random_sequences_match_python_receiver(c: CLib, ops: list[tuple[str, int]], start: int) -> None:
    run_bus(c, ops, start)


def test_reset_restarts_everything(c: CLib) -> None:
    ecu = new_ecu(c, stale_timeout_us=1500)
    assert rx(c, ecu, PS_ID, encode_ps_raw(1, 2, 3, 4), 0) == ACCEPTED
    assert rx(c, ecu, PS_ID, encode_ps_raw(1, 2, 3, 4), 0) == REPEATED
    c.lib.ecu_can_note_release(ecu, 2000)
    assert counters(ecu)["stale"] == 1
    pack(c, c.lib.ecu_can_pack_valve_command, ecu, 0, 1)
    c.lib.ecu_can_reset(ecu)
    assert ecu.cfg.stale_timeout_us == 1500
    assert all(v == 0 for v in counters(ecu).values())
    s = sensors(c, ecu, 0)
    assert (s.valid, s.stale, s.seq, s.age_us) == (0, 1, 0, U32 - 1)
    f = codec.decode_valve_command(pack(c, c.lib.ecu_can_pack_valve_command, ecu, 0, 1), E2EReceiver("ValveCommand"))
    assert (f.counter, f.sensor_counter) == (1, 0)
    assert rx(c, ecu, PS_ID, encode_ps_raw(1, 2, 3, 4), 0) == ACCEPTED  # INITIAL again


def test_invalid_configuration_is_refused(c: CLib) -> None:
    ecu = c.ffi.new("ecu_can_t *")
    cfg = c.ffi.new("ecu_can_config_t *")
    for field_values in ({"x_l_abs_max_raw": -1}, {"x_l_abs_max_raw": 524_289}, {"p_min_raw": 5, "p_max_raw": 4}):
        c.lib.ecu_can_default_config(cfg)
        for k, v in field_values.items():
            setattr(cfg, k, v)
        assert c.lib.ecu_can_init(ecu, cfg) == -1
    assert c.lib.ecu_can_init(c.ffi.NULL, c.ffi.NULL) == -1


# --------------------------------------------------------------------------------------------
# The plain-C unit test under sanitizers
# --------------------------------------------------------------------------------------------
def test_c_unit_test_under_sanitizers(tmp_path: Path) -> None:
    cc = _gcc()
    exe = tmp_path / "test_ecu_can"
    _compile([cc, *WARN, *SAN, *INCLUDES, str(C_TEST), *map(str, C_SOURCES), "-o", str(exe)], "building test_ecu_can")
    env = {**os.environ, "ASAN_OPTIONS": "detect_leaks=1:abort_on_error=0", "UBSAN_OPTIONS": "print_stacktrace=1"}
    proc = subprocess.run([str(exe)], capture_output=True, text=True, check=False, env=env, timeout=120)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out
    last = proc.stdout.strip().splitlines()[-1]
    m = re.fullmatch(r"ecu_can: (\d+) passed, (\d+) failed", last)
    assert m is not None, out
    assert int(m.group(1)) > 500 and int(m.group(2)) == 0, last
    assert "runtime error" not in out and "AddressSanitizer" not in out, out
