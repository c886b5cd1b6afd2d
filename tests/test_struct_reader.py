"""``ffi.struct_reader``: the SIL CAN layer reads the mailbox's fields in one
``struct.unpack_from`` of its memory; it gives what cffi's attribute reads give, field for field,
for random contents (signs, the extremes of each type), in any order of the names asked for."""

from __future__ import annotations

import random

from conftest import host_firmware

from ecu_emulator.ecu.sil.ffi import struct_reader

NAMES = ("x_l_raw", "p_p_raw", "p_r_raw", "rx_time_us", "seq", "counter", "lost", "valid", "cmd_counter", "cmd_age_raw")


def test_struct_reader_gives_cffis_fields() -> None:
    fw = host_firmware()
    ffi = fw.ffi
    mb = ffi.new("ecu_can_mailbox_t *")
    rng = random.Random(4)
    fields = dict(ffi.typeof(mb).item.fields)
    for k in range(200):
        names = tuple(rng.sample(NAMES, rng.randint(1, len(NAMES))))
        if k == 0:
            names = NAMES  # in layout order
        read = struct_reader(ffi, mb, names)
        for n in NAMES:
            t = fields[n].type.cname
            bits = 8 * ffi.sizeof(t)
            lo, hi = (-(2 ** (bits - 1)), 2 ** (bits - 1) - 1) if t.startswith("int") else (0, 2**bits - 1)
            setattr(mb, n, rng.choice((lo, hi, 0, rng.randint(lo, hi))))
        assert read() == tuple(getattr(mb, n) for n in names), names
