"""dbc/aseha.dbc: strict load, the E2E layout of every message, resolutions and ranges, the
codec's round trip and range errors, and the bus load."""

from __future__ import annotations

import math
import random

import cantools
import pytest
from cantools.database.can import Database, Message, Signal
from hypothesis import given, settings
from hypothesis import strategies as st

from ecu_emulator.canbus import codec
from ecu_emulator.canbus.codec import (
    DB,
    E2E,
    CodecError,
    EcuMode,
    RxStatus,
    SignalRangeError,
    bus_load_pct,
    decode,
    encode,
    frame_bits,
    frame_bits_worst_case,
)

MESSAGES = [m.name for m in DB.messages]


def _payload(msg: Message) -> list[Signal]:
    return [s for s in msg.signals if s.name not in codec.E2E_SIGNALS]


def _raw_limits(sig: Signal) -> tuple[int, int]:
    if sig.is_signed:
        return -(1 << (sig.length - 1)), (1 << (sig.length - 1)) - 1
    return 0, (1 << sig.length) - 1


def test_strict_load_bus_and_nodes() -> None:
    db = cantools.database.load_file(str(codec.DBC_PATH), strict=True)
    assert isinstance(db, Database)
    assert {n.name for n in db.nodes} == {"PLANT", "ECU"}
    assert db.buses[0].baudrate == 500_000 == codec.BITRATE
    assert db.dbc is not None and db.dbc.attributes["DBName"].value == "aseha"
    assert set(MESSAGES) == {"PlantSensors", "ValveCommand", "EcuStatus1", "EcuStatus2"}


@pytest.mark.parametrize("name", MESSAGES)
def test_message_is_classic_e2e_protected(name: str) -> None:
    msg = DB.get_message_by_name(name)
    assert msg.length == 8 and not msg.is_extended_frame and not msg.is_fd
    assert msg.frame_id <= 0x7FF
    for name_, start, length in (("CRC", 0, 8), ("Counter", 8, 4)):
        s = msg.get_signal_by_name(name_)
        assert (s.start, s.length, s.byte_order, s.is_signed) == (start, length, "little_endian", False)
    for sig in msg.signals:
        assert sig.byte_order == "little_endian", sig.name
        assert not sig.is_float, sig.name
        assert sig.comment, f"{name}.{sig.name} has no CM_"
        assert sig.minimum is not None and sig.maximum is not None
    assert msg.comment
    assert msg.cycle_time in (1, 10)
    cfg = E2E[name]
    assert len(cfg.data_id_list) == 16 and cfg.data_length == 8 and 1 <= cfg.max_delta_counter <= 15


def test_data_id_lists_are_pairwise_disjoint() -> None:
    seen: set[int] = set()
    for cfg in E2E.values():
        assert len(set(cfg.data_id_list)) == 16
        assert not seen & set(cfg.data_id_list)
        seen |= set(cfg.data_id_list)


@pytest.mark.parametrize("name", MESSAGES)
def test_signal_ranges_are_the_raw_ranges(name: str) -> None:
    """min/max in the DBC are exactly what the raw field can carry, so `saturate=True` clamps to
    representable values and the range error means "not representable"."""
    for sig in DB.get_message_by_name(name).signals:
        lo, hi = _raw_limits(sig)
        assert sig.minimum == pytest.approx(lo * sig.scale + sig.offset, rel=1e-12, abs=1e-15), sig.name
        assert sig.maximum == pytest.approx(hi * sig.scale + sig.offset, rel=1e-12, abs=1e-15), sig.name


def _sig(msg: str, sig: str) -> Signal:
    return DB.get_message_by_name(msg).get_signal_by_name(sig)


def test_resolutions_meet_the_requirements() -> None:
    x = _sig("PlantSensors", "x_L")
    assert x.minimum is not None and x.maximum is not None
    assert x.minimum < -0.1 and x.maximum > 0.1 and x.scale <= 2e-7 + 1e-18
    for p in ("P_p", "P_r"):
        s = _sig("PlantSensors", p)
        # 12 bits at 6.4 kPa (what a 12-bit converter gives; dbc/README.md: the bits the echo took)
        assert s.minimum == 0 and s.maximum is not None and s.maximum >= 20e6 and s.scale <= 6400
    # the command echo: a counter naming every command within 16 slots, and an age covering a
    # whole period (ideal timing: exactly T) at a resolution well below one frame's 230 us
    assert _sig("PlantSensors", "CmdCounter").length == 4
    age = _sig("PlantSensors", "CmdAge")
    assert age.scale <= 128 and age.maximum is not None and age.maximum - age.scale >= 1000
    u = _sig("ValveCommand", "u")
    assert u.minimum is not None and u.maximum is not None
    assert u.minimum <= -0.05 and u.maximum >= 0.05 and u.scale <= 1e-6
    z4, xi1 = _sig("EcuStatus1", "z4"), _sig("EcuStatus1", "xi1")
    assert z4.minimum is not None and z4.maximum is not None
    assert xi1.minimum is not None and xi1.maximum is not None
    assert z4.minimum <= -2000 and z4.maximum >= 2000
    assert xi1.minimum <= -0.1 and xi1.maximum >= 0.1
    w, k = _sig("EcuStatus2", "w_opt"), _sig("EcuStatus2", "k")
    assert w.minimum == 0 and w.maximum is not None and w.maximum >= 250
    assert k.minimum == 0 and k.maximum is not None and k.maximum >= 0.2
    for name in ("ValveCommand", "EcuStatus1"):
        choices = _sig(name, "mode").choices
        assert choices is not None
        assert {int(v): str(n) for v, n in choices.items()} == {m.value: m.name for m in EcuMode}
    for c in ("rx_crc_errors", "rx_counter_errors", "rx_dlc_errors", "rx_stale", "rx_range"):
        assert _sig("EcuStatus2", c).length >= 3


# --------------------------------------------------------------------------- round trip


def _values(msg: Message) -> st.SearchStrategy[dict[str, float | int]]:
    fields: dict[str, st.SearchStrategy[float | int]] = {}
    for sig in _payload(msg):
        assert sig.minimum is not None and sig.maximum is not None
        if sig.scale == 1:
            fields[sig.name] = st.integers(int(sig.minimum), int(sig.maximum))
        else:
            fields[sig.name] = st.floats(float(sig.minimum), float(sig.maximum), allow_nan=False)
    return st.fixed_dictionaries(fields)


def _check_round_trip(name: str, values: dict[str, float | int], counter: int) -> None:
    msg = DB.get_message_by_name(name)
    frame = encode(name, values, counter)
    assert len(frame) == 8 and frame[1] & 0x0F == counter
    out = decode(msg.frame_id, frame)
    assert out.status == RxStatus.CRC_OK and out.counter == counter
    assert set(out.signals) == set(values)
    for sig in _payload(msg):
        q = float(sig.scale)
        err = abs(float(out.signals[sig.name]) - float(values[sig.name]))
        assert err <= q / 2 * (1 + 1e-9) + 1e-15, f"{name}.{sig.name}: error {err} > q/2 = {q / 2}"


@pytest.mark.parametrize("name", MESSAGES)
def test_round_trip_within_half_lsb(name: str) -> None:
    msg = DB.get_message_by_name(name)

    @settings(max_examples=300, deadline=None)
    @given(values=_values(msg), counter=st.integers(0, 15))
    def run(values: dict[str, float | int], counter: int) -> None:
        _check_round_trip(name, values, counter)

    run()


@pytest.mark.parametrize("name", MESSAGES)
def test_range_extremes_round_trip_exactly(name: str) -> None:
    msg = DB.get_message_by_name(name)
    for pick in (0, 1):
        values = {s.name: float(s.minimum if pick == 0 else s.maximum) for s in _payload(msg)}  # type: ignore[arg-type]
        frame = encode(name, values, 15)
        raw = msg.decode(frame, scaling=False, decode_choices=False)
        assert isinstance(raw, dict)
        for sig in _payload(msg):
            assert raw[sig.name] == _raw_limits(sig)[pick], sig.name


def test_typed_helpers_round_trip() -> None:
    # pressures that are multiples of the 6.4 kPa step, an age that is a multiple of 128 us
    data = codec.encode_plant_sensors(-0.0123456, 2.816e6, 1.504e6, 9, cmd_counter=5, cmd_age_us=640)
    f = codec.decode_plant_sensors(data)
    assert f[:4] == pytest.approx((-0.0123456, 2.816e6, 1.504e6, 9), abs=1e-7)
    assert (f.cmd_counter, f.cmd_age_us) == (5, 640)
    g = codec.decode_plant_sensors(codec.encode_plant_sensors(0.0, 1e6, 1e6, 1))
    assert (g.cmd_counter, g.cmd_age_us) == (0, None)  # no command in effect yet
    frame = codec.encode_valve_command(-3.2109876e-3, 4, mode="DEGRADED", sensor_counter=7)
    v = codec.decode_valve_command(frame)
    assert v.mode is EcuMode.DEGRADED and v.sensor_counter == 7 and v.counter == 4
    assert v.u == pytest.approx(-3.2109876e-3, abs=5e-10)
    s1 = codec.decode_ecu_status1(codec.encode_ecu_status1(EcuMode.FAULT, 1.234e-6, -10.0, 0))
    assert s1 == pytest.approx((EcuMode.FAULT, 1.234e-6, -10.0, 0), abs=1e-8)
    s2 = codec.decode_ecu_status2(codec.encode_ecu_status2(27.3, 0.058, 1, rx_crc_errors=3, rx_range=15))
    assert (s2.rx_crc_errors, s2.rx_counter_errors, s2.rx_range) == (3, 0, 15)
    assert s2.w_opt == pytest.approx(27.3, abs=0.0625 / 2) and s2.k == pytest.approx(0.058, abs=1e-7)


def test_unused_bits_are_zero() -> None:
    frame = codec.encode_valve_command(0.0, 0, mode=EcuMode.INIT)
    assert frame[6] & 0xFC == 0 and frame[7] == 0
    frame = codec.encode_ecu_status1(EcuMode.INIT, 0.0, 0.0, 0)
    assert frame[1] & 0xC0 == 0 and frame[7] & 0xF0 == 0


# --------------------------------------------------------------------------- errors


@pytest.mark.parametrize("name", MESSAGES)
def test_out_of_range_raises_naming_the_signal_or_saturates(name: str) -> None:
    msg = DB.get_message_by_name(name)
    base = {s.name: float(s.minimum or 0.0) for s in _payload(msg)}
    for sig in _payload(msg):
        assert sig.minimum is not None and sig.maximum is not None
        for bad, clamp in ((sig.maximum + sig.scale, sig.maximum), (sig.minimum - sig.scale, sig.minimum)):
            with pytest.raises(SignalRangeError, match=rf"{name}\.{sig.name} = ") as info:
                encode(name, {**base, sig.name: bad}, 0)
            assert info.value.signal == sig.name and info.value.message == name
            out = decode(msg.frame_id, encode(name, {**base, sig.name: bad}, 0, saturate=True))
            assert out.signals[sig.name] == pytest.approx(clamp, rel=1e-12, abs=1e-15)
        with pytest.raises(SignalRangeError, match=sig.name):
            encode(name, {**base, sig.name: math.nan}, 0, saturate=True)


def test_other_encode_errors() -> None:
    with pytest.raises(CodecError, match="missing"):
        encode("PlantSensors", {"x_L": 0.0, "P_p": 0.0}, 0)
    with pytest.raises(CodecError, match=r"unknown.*'x'"):
        encode("PlantSensors", {"x_L": 0.0, "P_p": 0.0, "P_r": 0.0, "x": 1.0}, 0)
    with pytest.raises(CodecError, match="counter"):
        codec.encode_plant_sensors(0.0, 0.0, 0.0, 16)
    with pytest.raises(CodecError, match="unknown CAN message Nope"):
        encode("Nope", {}, 0)
    with pytest.raises(CodecError, match="not one of"):
        codec.encode_valve_command(0.0, 0, mode="RUNNING")
    with pytest.raises(SignalRangeError, match=r"PlantSensors\.x_L"):
        codec.encode_plant_sensors(0.11, 1e6, 1e6, 0)  # the ECU must see +-0.1 m, not +-0.11 m


# --------------------------------------------------------------------------- bus load


def test_bus_load_matches_the_hand_formula() -> None:
    assert frame_bits_worst_case(8) == 47 + 64 + (34 + 64 - 1) // 4 == 135
    load = bus_load_pct(500_000)
    expected = {"PlantSensors": 27.0, "ValveCommand": 27.0, "EcuStatus1": 2.7, "EcuStatus2": 2.7}
    for name, pct in expected.items():
        msg = DB.get_message_by_name(name)
        assert msg.cycle_time is not None
        assert load[name] == pytest.approx(100 * 135 * (1000 / msg.cycle_time) / 500_000)
        assert load[name] == pytest.approx(pct)
    assert load["total"] == pytest.approx(59.4)
    assert load["total"] <= 60.0
    assert bus_load_pct(1_000_000)["total"] == pytest.approx(29.7)


@settings(max_examples=300, deadline=None)
@given(frame_id=st.integers(0, 0x7FF), data=st.binary(min_size=0, max_size=8))
def test_exact_frame_bits_within_bounds(frame_id: int, data: bytes) -> None:
    n = len(data)
    assert 47 + 8 * n <= frame_bits(frame_id, data) <= frame_bits_worst_case(n)


def test_frame_time_of_bench_frames() -> None:
    rng = random.Random(0)
    for _ in range(200):
        f = codec.encode_plant_sensors(
            rng.uniform(-0.1, 0.1), rng.uniform(0, 17.8e6), rng.uniform(0, 17.8e6), rng.randrange(16)
        )
        t = codec.frame_time_us(0x110, f)
        assert 222.0 <= t <= 270.0  # docs/reconstruction.md, section 4: 0.22-0.27 ms per 8-byte frame
    assert frame_bits(0x000, bytes(8)) > frame_bits(0x555, bytes([0x55] * 8))  # zeros stuff, 0x55 does not


def _stuffed_reference(bits: list[int]) -> list[int]:
    """Insert the stuff bits for real (a second, independent implementation)."""
    out: list[int] = []
    for b in bits:
        out.append(b)
        if len(out) >= 5 and len(set(out[-5:])) == 1:
            out.append(1 - b)
    return out


@settings(max_examples=200, deadline=None)
@given(frame_id=st.integers(0, 0x7FF), data=st.binary(min_size=0, max_size=8))
def test_frame_bits_against_crccheck_and_real_stuffing(frame_id: int, data: bytes) -> None:
    import crccheck  # type: ignore[import-untyped]

    head = [0] + [(frame_id >> (10 - i)) & 1 for i in range(11)] + [0, 0, 0]
    head += [(len(data) >> (3 - i)) & 1 for i in range(4)] + [(x >> (7 - i)) & 1 for x in data for i in range(8)]
    # CRC-15/CAN with init 0: leading zero bits do not change it, so pad to whole bytes
    padded = [0] * (-len(head) % 8) + head
    as_bytes = bytes(int("".join(map(str, padded[i : i + 8])), 2) for i in range(0, len(padded), 8))
    crc = crccheck.crc.Crc15Can.calc(as_bytes)
    assert codec._crc15(int("".join(map(str, head)), 2), len(head)) == crc
    stuffed = _stuffed_reference(head + [(crc >> (14 - i)) & 1 for i in range(15)])
    assert all(len(set(stuffed[i : i + 6])) == 2 for i in range(len(stuffed) - 5))
    assert frame_bits(frame_id, data) == len(stuffed) + 13
