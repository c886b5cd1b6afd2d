"""The bench's C helpers (firmware/host/bench_can.c through the SIL loader) compute exactly what
their Python references compute: the plant's PlantSensors frames byte for byte as cantools'
encode + cantools.autosar.end_to_end, its ValveCommand checks and values as cantools' decode and
the E2E receiver (status, counter, frames lost, reason, signals), on random values including
out-of-range ones (saturation), corrupted frames, wrong DLCs and foreign ids; and the exact frame
length as ``codec.frame_bits``."""

from __future__ import annotations

import math

import pytest
from cantools.autosar.end_to_end import check_profile2_crc
from conftest import host_firmware
from hypothesis import given, settings
from hypothesis import strategies as st

from ecu_emulator.bench import host_c
from ecu_emulator.bench.plant_codec import CPlantCodec, PyPlantCodec
from ecu_emulator.canbus import codec
from ecu_emulator.ecu.sil.ffi import Firmware

SENSORS = codec.message(codec.PLANT_SENSORS)
VALVE = codec.message(codec.VALVE_COMMAND)


@pytest.fixture(scope="module")
def fw() -> Firmware:
    return host_firmware()


def _span(name: str) -> tuple[float, float]:
    sig = SENSORS.get_signal_by_name(name)
    return float(sig.minimum), float(sig.maximum)


def _physical(name: str) -> st.SearchStrategy[float]:
    """Values inside the DBC range, at its edges, just outside, far outside and infinite."""
    lo, hi = _span(name)
    wide = st.floats(lo - (hi - lo), hi + (hi - lo), allow_nan=False)
    edges = st.sampled_from([lo, hi, math.nextafter(lo, -math.inf), math.nextafter(hi, math.inf), -math.inf, math.inf])
    return st.one_of(st.floats(lo, hi), wide, edges, st.floats(allow_nan=False))


SENSOR_VALUES = st.tuples(
    _physical("x_L"),
    _physical("P_p"),
    _physical("P_r"),
    st.integers(-3, 20),  # CmdCounter, saturated to 0..15
    st.one_of(st.none(), st.floats(-500.0, 5000.0)),  # CmdAge in us
)


@settings(max_examples=300, deadline=None)
@given(st.lists(SENSOR_VALUES, min_size=1, max_size=20))
def test_c_plant_sensors_frames_equal_cantools_and_its_e2e(fw: Firmware, frames: list[tuple]) -> None:
    ref, c = PyPlantCodec(), CPlantCodec(fw)
    for k, (x, pp, pr, cc, age) in enumerate(frames):
        want = ref.encode_sensors(x, pp, pr, cc, age)
        got = c.encode_sensors(x, pp, pr, cc, age)
        assert got == want, (x, pp, pr, cc, age)
        assert c.counter == ref.counter == (k + 1) % 16
        cfg = codec.E2E[codec.PLANT_SENSORS]
        assert check_profile2_crc(got, cfg.data_id(got[1] & 0x0F))  # cantools' own E2E check
        lo, hi = _span("x_L")
        assert SENSORS.decode(got)["x_L"] == pytest.approx(min(max(x, lo), hi), abs=1.01e-7)  # saturated, 0.2 um


def test_nan_is_refused_by_both(fw: Firmware) -> None:
    for codec_ in (PyPlantCodec(), CPlantCodec(fw)):
        with pytest.raises(codec.SignalRangeError, match="x_L"):
            codec_.encode_sensors(math.nan, 3e6, 1e6, 0, None)


@st.composite
def valve_frames(draw: st.DrawFn) -> tuple[int, bytes]:
    """A ValveCommand with a drawn counter (in sequence, skipping, repeating), possibly with a bit
    flipped, a wrong length, or another id."""
    u = draw(st.one_of(st.floats(-2.2, 2.2), st.sampled_from([-2.147483648, 2.147483647, -1e9, 1e9])))
    frame = bytearray(
        codec.encode_valve_command(
            u,
            draw(st.integers(0, 15)),
            mode=draw(st.integers(0, 3)),
            sensor_counter=draw(st.integers(0, 15)),
            saturate=True,
        )
    )
    kind = draw(st.sampled_from(["ok", "ok", "ok", "flip", "dlc", "id"]))
    fid = VALVE.frame_id
    if kind == "flip":
        bit = draw(st.integers(0, 63))
        frame[bit // 8] ^= 1 << (bit % 8)
    elif kind == "dlc":
        frame = frame[: draw(st.integers(0, 7))]
    elif kind == "id":
        fid = draw(st.sampled_from([SENSORS.frame_id, 0x300, 0x301, 0x050, 0x7FF]))
    return fid, bytes(frame)


@settings(max_examples=300, deadline=None)
@given(st.lists(valve_frames(), min_size=1, max_size=40))
def test_c_valve_command_checks_equal_cantools_decode_and_the_e2e_receiver(
    fw: Firmware, frames: list[tuple[int, bytes]]
) -> None:
    ref, c = PyPlantCodec(), CPlantCodec(fw)
    for fid, data in frames:
        want = ref.decode(fid, data)
        got = c.decode(fid, data)
        assert got == want, (hex(fid), data.hex())
        assert list(got.signals) == list(want.signals)  # same signals, same order
        if got.accepted:
            raw = VALVE.decode(data, decode_choices=False)  # cantools itself
            assert {k: raw[k] for k in got.signals} == dict(got.signals)


@settings(max_examples=300, deadline=None)
@given(st.lists(valve_frames(), min_size=1, max_size=40))
def test_c_decode_command_equals_the_reference_decode(fw: Firmware, frames: list[tuple[int, bytes]]) -> None:
    """The plant's per-command path (no record for an accepted command) against the reference's
    full decode: the same command, as the same double and ints, and the same refusal record."""
    ref, c = PyPlantCodec(), CPlantCodec(fw)
    for fid, data in frames:
        want = ref.decode(fid, data)
        got = c.decode_command(fid, data)
        if want.accepted:
            assert isinstance(got, tuple), (hex(fid), data.hex(), got)
            u, mode, sensor_counter, lost = got
            assert math.copysign(1.0, u) == math.copysign(1.0, want.signals["u"])  # -0.0 stays -0.0
            assert (u, mode, sensor_counter, lost) == (
                want.signals["u"],
                want.signals["mode"],
                want.signals["SensorCounter"],
                want.lost,
            )
            assert type(u) is float and type(mode) is int and type(sensor_counter) is int
        else:
            assert got == want, (hex(fid), data.hex())


@settings(max_examples=500, deadline=None)
@given(st.integers(0, 0x7FF), st.binary(min_size=0, max_size=8))
def test_c_frame_length_equals_the_reference(fw: Firmware, fid: int, data: bytes) -> None:
    assert host_c.c_frame_bits(fw)(fid, data) == codec.frame_bits(fid, data)


def test_c_frame_length_refuses_what_the_reference_refuses(fw: Firmware) -> None:
    bits = host_c.c_frame_bits(fw)
    for fid, data in ((0x800, b""), (-1, b"\x00"), (0x100, bytes(9))):
        with pytest.raises(codec.CodecError):
            bits(fid, data)
