"""Bit corruption of real frames against the ECU's CAN layer (the firmware's ecu_can.c, SIL):
16 consecutive PlantSensors frames of a recorded bus run (one per alive-counter value), each with
every 1-, 2- and 3-bit flip of its 64 bits (43 744 patterns), fed to the C layer in the state it
had just before that frame (the previous frame accepted).

What E2E profile 2 guarantees here, and what it does not: its CRC-8H2F has Hamming distance 4
over these lengths, so every 1-, 2- and 3-bit error of the CRC's input is detected. But the input
is bytes 1..7 plus the Data ID that the alive counter selects (DBC E2EDataIDList 0x10..0x1F), so a
flip of a counter bit also changes one bit of the Data ID the receiver appends: a 3-bit flip that
hits the counter is a 4-bit error of the CRC's input and can pass it. The counter check then
refuses it unless the corrupted counter is 1 or 2 ahead of the last valid one (E2EMaxDeltaCounter
3: OK_SOME_LOST), so some such frames are accepted. ``test_every_3_bit_flip_is_rejected`` is a
strict xfail recording that; the test before it pins down that these are the only ones.
"""

from __future__ import annotations

import dataclasses
import itertools
from functools import cache
from pathlib import Path

import pytest
import sil_support as sup

from ecu_emulator.bench.over_bus import BusOptions, run_over_bus
from ecu_emulator.canbus import buslog, codec
from ecu_emulator.config import DEFAULT
from ecu_emulator.scenario import load_scenario

SENSORS = codec.message(codec.PLANT_SENSORS).frame_id
COUNTER_BITS = range(8, 12)  # low nibble of byte 1 (bit b = byte b // 8, bit b % 8)
MAX_DELTA = codec.E2E[codec.PLANT_SENSORS].max_delta_counter
ACCEPTED = 0


def _frames(tmp: Path) -> list[bytes]:
    sc = dataclasses.replace(load_scenario("step"), duration=0.05)
    r = run_over_bus(sc, DEFAULT, backend="sil", opts=BusOptions(log_dir=tmp))
    frames = [bytes(m.data) for m in buslog.read_log(Path(r.extra["log"])) if m.arbitration_id == SENSORS]
    return frames[10:27]  # 17 consecutive: the first is the state before the 16 tested


@cache
def flips(k: int) -> tuple[int, ...]:
    return tuple(sum(1 << b for b in bits) for bits in itertools.combinations(range(64), k))


@pytest.fixture(scope="module")
def accepted(tmp_path_factory: pytest.TempPathFactory) -> dict[int, list[tuple[int, int, bytes]]]:
    """Per flip count k: the (frame's counter, flip mask, corrupted frame) the C layer accepted."""
    fw = sup.firmware()  # skip / fail (CI) without a C toolchain
    from ecu_emulator.ecu.sil.can_layer import CCanLayer

    frames = _frames(tmp_path_factory.mktemp("bus"))
    assert len(frames) == 17 and {f[1] & 0x0F for f in frames[1:]} == set(range(16))
    layer = CCanLayer(fw=fw)
    ffi, lib, ecu = layer.ffi, layer.lib, layer.ecu
    size = ffi.sizeof("ecu_can_t")
    saved = ffi.new("ecu_can_t *")
    buf = ffi.new("uint8_t[8]")
    out: dict[int, list[tuple[int, int, bytes]]] = {1: [], 2: [], 3: []}
    for i, frame in enumerate(frames):
        t_us = 1000 * i
        if i > 0:
            ffi.memmove(saved, ecu, size)
            base = int.from_bytes(frame, "little")
            for k in (1, 2, 3):
                for mask in flips(k):
                    ffi.memmove(ecu, saved, size)
                    bad = (base ^ mask).to_bytes(8, "little")
                    ffi.memmove(buf, bad, 8)
                    if lib.ecu_can_rx(ecu, SENSORS, 8, buf, t_us) == ACCEPTED:
                        out[k].append((frame[1] & 0x0F, mask, bad))
            ffi.memmove(ecu, saved, size)
        ffi.memmove(buf, frame, 8)
        assert lib.ecu_can_rx(ecu, SENSORS, 8, buf, t_us) == ACCEPTED, "the genuine frame must pass"
    return out


Accepted = dict[int, list[tuple[int, int, bytes]]]


def test_every_1_and_2_bit_flip_is_rejected(accepted: Accepted) -> None:
    assert accepted[1] == [] and accepted[2] == []


def test_the_3_bit_flips_that_pass_hit_the_alive_counter(accepted: Accepted) -> None:
    """Each accepted 3-bit flip changes exactly one counter bit, passes the CRC (the codec's, with
    the Data ID of the corrupted counter: not a defect of the C) and moves the counter 1 or 2 ahead
    of the last valid one (OK_SOME_LOST). Every other 3-bit flip is rejected."""
    for c, mask, bad in accepted[3]:
        hit = [b for b in COUNTER_BITS if mask >> b & 1]
        assert len(hit) == 1, f"counter {c}: flip {mask:#x} passed without touching the counter"
        c_new = c ^ (1 << (hit[0] - 8))
        assert bad[1] & 0x0F == c_new and 2 <= (c_new - (c - 1)) % 16 <= MAX_DELTA
        assert codec.compute_crc(codec.PLANT_SENSORS, bad) == bad[0]
    n = len(accepted[3])
    print(f"3-bit flips accepted by the C layer: {n} of {16 * len(flips(3))} ({n / (16 * len(flips(3))):.2e})")


@pytest.mark.xfail(strict=True, reason="E2E P02: a 3-bit flip through the alive counter can pass CRC and counter")
def test_every_3_bit_flip_is_rejected(accepted: Accepted) -> None:
    assert accepted[3] == []
