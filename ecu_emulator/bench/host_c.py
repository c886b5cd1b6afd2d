"""The bench's host-only C helpers (``firmware/host/bench_can.c``), bound by the SIL's one loader
(``ecu.sil.ffi.load_firmware``): the exact frame length for ``CanMedium`` and the firmware handle
for ``plant_codec.CPlantCodec``.

They only make the bench faster: each computes exactly what its Python reference computes
(``codec.frame_bits``, ``plant_codec.PyPlantCodec``; tests/test_plant_codec.py). Without a C
compiler (a MIL run on a machine that cannot build the firmware) ``load`` returns None and the
bench runs on the references, with the same frames, bytes and times.
"""

from __future__ import annotations

from ecu_emulator.canbus import codec
from ecu_emulator.canbus.vtime import FrameBits
from ecu_emulator.ecu.sil.build import FirmwareBuildError
from ecu_emulator.ecu.sil.ffi import Firmware, cffi_mode, load_firmware


def load() -> Firmware | None:
    """The host library with the helpers, or None if it cannot be built here. A bad
    ``ASEHA_CFFI`` is not a missing compiler: it raises (``FirmwareBuildError``, one line)."""
    mode = cffi_mode()
    try:
        return load_firmware(mode=mode)
    except FirmwareBuildError:
        return None


def c_frame_bits_address(fw: Firmware) -> int:
    """The address of ``bench_frame_bits`` in the loaded library, for the C medium core
    (``canbus/csched.c``), which calls it directly; ``fw`` keeps the library loaded."""
    return int(fw.ffi.cast("uintptr_t", fw.ffi.addressof(fw.lib, "bench_frame_bits")))


def c_frame_bits(fw: Firmware) -> FrameBits:
    """``codec.frame_bits`` in C (which also raises for an id or a length it refuses)."""
    bits = fw.lib.bench_frame_bits

    def frame_bits(frame_id: int, data: bytes) -> int:
        try:
            n: int = bits(frame_id, data, len(data))
        except OverflowError:  # a negative id
            n = 0
        return n if n else codec.frame_bits(frame_id, data)  # 0: refused; the reference says why

    return frame_bits
