"""E2E Profile 2: the C implementation (firmware/src/e2e_p02.c) against cantools' Python
implementation (the independent reference), and the Python E2EReceiver against the C check."""

from __future__ import annotations

import random
import subprocess
from pathlib import Path
from typing import Any

import cantools
import crccheck  # type: ignore[import-untyped]
import pytest
from cantools.autosar.end_to_end import apply_profile2_crc, check_profile2_crc, compute_profile2_crc
from cantools.database.can import Database
from cantools.database.can.formats.arxml import AutosarEnd2EndProperties, AutosarMessageSpecifics
from cffi import FFI
from conftest import C_WARN, c_compiler
from hypothesis import given, settings
from hypothesis import strategies as st

from ecu_emulator.canbus import codec
from ecu_emulator.canbus.codec import E2E, E2EReceiver, E2ESender, E2EStatus, RxStatus
from ecu_emulator.ecu.sil.ffi import E2E_CDEF

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "firmware" / "src"
CFLAGS = [*C_WARN, "-O2"]

CDEF = E2E_CDEF  # e2e_p02.h read by the SIL loader: its types and prototypes


class CE2E:
    """The compiled C E2E library, loaded with cffi in ABI mode."""

    def __init__(self, path: Path) -> None:
        self.ffi = FFI()
        self.ffi.cdef(CDEF)
        self.lib: Any = self.ffi.dlopen(str(path))

    def config(self, data_ids: list[int] | tuple[int, ...], length: int = 8, max_delta: int = 3) -> Any:
        cfg = self.ffi.new("e2e_p02_config_t *")
        cfg.data_id_list = list(data_ids)
        cfg.data_length = length
        cfg.max_delta_counter = max_delta
        return cfg

    def config_of(self, name: str) -> Any:
        c = E2E[name]
        return self.config(c.data_id_list, c.data_length, c.max_delta_counter)

    def crc(self, data: bytes, start: int = 0, first: bool = True) -> int:
        return int(self.lib.e2e_crc8h2f(data, len(data), start, 1 if first else 0))

    def protect_counter(self, cfg: Any, counter: int, payload: bytes) -> bytes:
        buf = self.ffi.new("uint8_t[]", payload)
        self.lib.e2e_p02_protect_counter(cfg, counter, buf)
        return bytes(self.ffi.buffer(buf, len(payload)))


@pytest.fixture(scope="module")
def c_e2e(tmp_path_factory: pytest.TempPathFactory) -> CE2E:
    cc = c_compiler()
    out = tmp_path_factory.mktemp("e2e") / "libe2e_p02.so"
    subprocess.run([cc, *CFLAGS, "-shared", "-fPIC", str(SRC / "e2e_p02.c"), "-o", str(out)], check=True)
    return CE2E(out)


# --------------------------------------------------------------------------- CRC-8H2F


# AUTOSAR SWS CRC Library, CRC8H2F check values (also what crccheck's CRC-8/AUTOSAR gives).
VECTORS = [
    ("00000000", 0x12),
    ("F20183", 0xC2),
    ("0FAA0055", 0xC6),
    ("00FF5511", 0x77),
    ("332255AABBCCDDEEFF", 0x11),
    ("926B55", 0x33),
    ("FFFFFFFF", 0x6C),
    (b"123456789".hex(), 0xDF),
]


@pytest.mark.parametrize(("hexdata", "crc"), VECTORS)
def test_crc8h2f_vectors(c_e2e: CE2E, hexdata: str, crc: int) -> None:
    data = bytes.fromhex(hexdata)
    assert c_e2e.crc(data) == crc
    assert crccheck.crc.Crc8Autosar.calc(data) == crc


def test_crc8h2f_every_byte_and_chaining(c_e2e: CE2E) -> None:
    for b in range(256):  # every table entry
        assert c_e2e.crc(bytes([b])) == crccheck.crc.Crc8Autosar.calc(bytes([b]))
    rng = random.Random(1)
    for _ in range(200):
        a = rng.randbytes(rng.randrange(0, 12))
        b = rng.randbytes(rng.randrange(0, 12))
        assert c_e2e.crc(b, c_e2e.crc(a), first=False) == c_e2e.crc(a + b)


# --------------------------------------------------------------------------- protect


def _with_counter(payload: bytes, counter: int) -> bytes:
    return bytes([payload[0], (payload[1] & 0xF0) | counter]) + payload[2:]


@settings(max_examples=400, deadline=None)
@given(
    payload=st.binary(min_size=8, max_size=8),
    counter=st.integers(0, 15),
    data_ids=st.lists(st.integers(0, 255), min_size=16, max_size=16),
)
def test_c_protect_bit_identical_to_cantools(c_e2e: CE2E, payload: bytes, counter: int, data_ids: list[int]) -> None:
    ref_in = _with_counter(payload, counter)
    expected = apply_profile2_crc(ref_in, data_ids[counter])
    assert expected is not None
    got = c_e2e.protect_counter(c_e2e.config(data_ids), counter, payload)
    assert got == bytes(expected)
    assert check_profile2_crc(got, data_ids[counter]) is True


@pytest.mark.parametrize("length", [2, 3, 5, 8])
def test_c_protect_other_lengths(c_e2e: CE2E, length: int) -> None:
    rng = random.Random(length)
    ids = [rng.randrange(256) for _ in range(16)]
    for _ in range(100):
        payload, counter = rng.randbytes(length), rng.randrange(16)
        expected = compute_profile2_crc(_with_counter(payload, counter), ids[counter])
        assert c_e2e.protect_counter(c_e2e.config(ids, length), counter, payload)[0] == expected


def _autosar_db() -> Database:
    """A fresh copy of the DBC whose messages carry cantools' own AUTOSAR E2E description, so that
    cantools selects the Data ID from the counter itself (the Message form of its API)."""
    db = cantools.database.load_file(str(codec.DBC_PATH), strict=True)
    assert isinstance(db, Database)
    for msg in db.messages:
        e2e = AutosarEnd2EndProperties()
        e2e.category = "PROFILE_02"
        e2e.data_ids = list(E2E[msg.name].data_id_list)
        e2e.payload_length = msg.length
        specifics = AutosarMessageSpecifics()
        specifics.e2e = e2e
        msg.autosar = specifics
    return db


def test_codec_and_c_protect_match_cantools_message_api(c_e2e: CE2E) -> None:
    db = _autosar_db()
    rng = random.Random(7)
    for msg in db.messages:
        cfg = c_e2e.config_of(msg.name)
        for _ in range(300):
            counter = rng.randrange(16)
            payload = _with_counter(rng.randbytes(8), counter)
            expected = apply_profile2_crc(payload, msg)
            assert expected is not None
            assert codec.protect(msg.name, payload, counter) == bytes(expected)
            assert c_e2e.protect_counter(cfg, counter, payload) == bytes(expected)
            assert check_profile2_crc(bytes(expected), msg) is True


def test_data_id_lists_make_messages_distinguishable() -> None:
    """A CRC-valid frame of one message never passes as another message for the same bytes."""
    rng = random.Random(3)
    names = list(E2E)
    for _ in range(500):
        a, b = rng.sample(names, 2)
        frame = codec.protect(a, rng.randbytes(8), rng.randrange(16))
        assert frame[0] == codec.compute_crc(a, frame)
        assert frame[0] != codec.compute_crc(b, frame)


def test_c_stateful_protect_starts_at_1_and_wraps(c_e2e: CE2E) -> None:
    cfg = c_e2e.config_of("PlantSensors")
    tx = c_e2e.ffi.new("e2e_p02_tx_t *")
    c_e2e.lib.e2e_p02_tx_init(tx)
    sender = E2ESender("PlantSensors")
    seen = []
    for _ in range(40):
        buf = c_e2e.ffi.new("uint8_t[8]", bytes(8))
        c_e2e.lib.e2e_p02_protect(cfg, tx, buf)
        frame = bytes(c_e2e.ffi.buffer(buf, 8))
        counter = sender.next_counter()
        assert frame == codec.protect("PlantSensors", bytes(8), counter)
        seen.append(frame[1] & 0x0F)
    assert seen[:17] == [*range(1, 16), 0, 1]


# --------------------------------------------------------------------------- check


class CReceiver:
    def __init__(self, c: CE2E, name: str, max_delta: int | None = None) -> None:
        self.c = c
        cfg = E2E[name]
        self.cfg = c.config(
            cfg.data_id_list, cfg.data_length, cfg.max_delta_counter if max_delta is None else max_delta
        )
        self.rx = c.ffi.new("e2e_p02_rx_t *")
        c.lib.e2e_p02_rx_init(self.rx)

    def check(self, frame: bytes) -> E2EStatus:
        return E2EStatus(int(self.c.lib.e2e_p02_check(self.cfg, self.rx, frame)))


def _frame(counter: int, fill: int = 0x5A) -> bytes:
    return codec.protect("PlantSensors", bytes([0, 0xA0]) + bytes([fill] * 6), counter)


def _scenario() -> list[tuple[bytes, E2EStatus, int]]:
    """(frame, expected status, expected lost_data) with max_delta_counter = 3."""
    good = _frame(3)
    bad_crc = bytes([good[0] ^ 0x01]) + good[1:]
    bad_payload = good[:5] + bytes([good[5] ^ 0x80]) + good[6:]
    steps: list[tuple[bytes, E2EStatus, int]] = [
        (bad_crc, E2EStatus.ERROR, 0),  # an invalid first frame does not start the sequence
        (_frame(13), E2EStatus.INITIAL, 0),
        (_frame(14), E2EStatus.OK, 0),
        (_frame(15), E2EStatus.OK, 0),
        (_frame(0), E2EStatus.OK, 0),  # wrap 15 -> 0
        (_frame(1), E2EStatus.OK, 0),
        (_frame(1), E2EStatus.REPEATED, 0),  # frozen counter
        (_frame(1, fill=0x11), E2EStatus.REPEATED, 0),
        (_frame(2), E2EStatus.OK, 0),
        (good, E2EStatus.OK, 0),
        (bad_crc, E2EStatus.ERROR, 0),
        (bad_payload, E2EStatus.ERROR, 0),
        (_frame(5), E2EStatus.OK_SOME_LOST, 1),  # one frame skipped
        (_frame(8), E2EStatus.OK_SOME_LOST, 2),  # delta 3 = max_delta_counter
        (_frame(12), E2EStatus.WRONG_SEQUENCE, 0),  # delta 4 > 3: rejected, re-synchronised
        (_frame(13), E2EStatus.OK, 0),
        (_frame(12), E2EStatus.WRONG_SEQUENCE, 0),  # going backwards = delta 15
        (_frame(13), E2EStatus.OK, 0),
        (_frame(14, fill=0x00), E2EStatus.OK, 0),
    ]
    # the whole counter cycle twice more
    steps += [(_frame((15 + i) % 16), E2EStatus.OK, 0) for i in range(32)]
    return steps


def test_c_check_scenario(c_e2e: CE2E) -> None:
    rx = CReceiver(c_e2e, "PlantSensors")
    for i, (frame, status, lost) in enumerate(_scenario()):
        assert rx.check(frame) == status, f"step {i}"
        assert rx.rx.status == status
        if status.accepted:
            assert rx.rx.lost_data == lost, f"step {i}"
        assert bool(c_e2e.lib.e2e_p02_status_accepted(int(status))) == status.accepted


def test_python_receiver_scenario() -> None:
    rx = E2EReceiver("PlantSensors")
    assert rx.max_delta_counter == 3
    for i, (frame, status, lost) in enumerate(_scenario()):
        assert rx.check_frame(frame) == status, f"step {i}"
        if status.accepted:
            assert rx.lost_data == lost


def test_codec_decode_reports_each_rejection() -> None:
    rx = codec.Receiver()
    fid = codec.message("PlantSensors").frame_id
    reasons: dict[RxStatus, str] = {}
    for frame, status, _ in _scenario():
        got = rx.decode(fid, frame)
        expected = RxStatus.CRC_ERROR if status == E2EStatus.ERROR else RxStatus[status.name]
        assert got.status == expected
        assert got.accepted == status.accepted
        assert bool(got.signals) == status.accepted
        reasons.setdefault(got.status, got.reason)
    assert "CRC" in reasons[RxStatus.CRC_ERROR] and "PlantSensors" in reasons[RxStatus.CRC_ERROR]
    assert "repeated" in reasons[RxStatus.REPEATED]
    assert "1 frame(s) lost" in reasons[RxStatus.OK_SOME_LOST]
    assert "jumps" in reasons[RxStatus.WRONG_SEQUENCE]
    short = rx.decode(fid, _frame(0)[:7])
    assert short.status == RxStatus.WRONG_DLC and "DLC 7" in short.reason
    unknown = rx.decode(0x7AB, _frame(0))
    assert unknown.status == RxStatus.UNKNOWN_ID and "0x7AB" in unknown.reason
    with pytest.raises(codec.FrameRejectedError, match="CRC"):
        codec.decode_plant_sensors(bytes([_frame(0)[0] ^ 0xFF]) + _frame(0)[1:])


@pytest.mark.parametrize("max_delta", [1, 2, 3, 7, 15])
def test_python_receiver_equals_c_on_random_traffic(c_e2e: CE2E, max_delta: int) -> None:
    """Differential test: a stream with losses, repeats, jumps and corruption gives the same
    status and the same state in C and in Python, frame by frame."""
    rng = random.Random(100 + max_delta)
    c_rx = CReceiver(c_e2e, "PlantSensors", max_delta)
    py_rx = E2EReceiver("PlantSensors", max_delta)
    counter = rng.randrange(16)
    counts = {s: 0 for s in E2EStatus}
    for _ in range(5000):
        r = rng.random()
        if r < 0.6:
            counter = (counter + 1) % 16
        elif r < 0.75:
            counter = (counter + rng.randrange(2, 16)) % 16
        # else: repeat the counter
        frame = bytearray(codec.protect("PlantSensors", rng.randbytes(8), counter))
        if rng.random() < 0.1:
            frame[rng.randrange(8)] ^= 1 << rng.randrange(8)
        if rng.random() < 0.02:
            py_rx.reset()
            c_e2e.lib.e2e_p02_rx_init(c_rx.rx)
        c_status = c_rx.check(bytes(frame))
        py_status = py_rx.check_frame(bytes(frame))
        assert c_status == py_status
        assert py_rx.last_valid_counter is not None or c_rx.rx.wait_for_first_data == 1
        if py_rx.last_valid_counter is not None:
            assert c_rx.rx.last_valid_counter == py_rx.last_valid_counter
            assert c_rx.rx.lost_data == py_rx.lost_data
        counts[c_status] += 1
    impossible = {1: E2EStatus.OK_SOME_LOST, 15: E2EStatus.WRONG_SEQUENCE}.get(max_delta)
    expected = {s for s in E2EStatus if s != impossible}
    assert {s for s, n in counts.items() if n > 0} == expected


@settings(max_examples=150, deadline=None)
@given(
    counters=st.lists(st.one_of(st.integers(0, 15), st.just(True), st.just(False)), min_size=1, max_size=60),
    name=st.sampled_from([codec.VALVE_COMMAND, codec.PLANT_SENSORS]),
)
def test_sequence_status_equals_check_counter(counters: list[int], name: str) -> None:
    """sequence_status's delta-1 path gives what check_counter gives, state included: the same
    status, frames lost and receiver fields after every frame, on counter sequences with repeats,
    jumps, wraps and bools (which check_counter refuses, so the fast path must not take them)."""
    fast, ref = E2EReceiver(name), E2EReceiver(name)
    for c in counters:
        try:
            e2e = ref.check_counter(c)
        except codec.CodecError:
            with pytest.raises(codec.CodecError):
                codec.sequence_status(name, c, fast)
            continue
        status, lost, _ = codec.sequence_status(name, c, fast)
        assert status is codec._RX_OF_E2E[e2e]
        assert lost == ref.lost_data
        assert (fast.last_valid_counter, fast.lost_data, fast.status) == (
            ref.last_valid_counter,
            ref.lost_data,
            ref.status,
        )
