"""The firmware's CAN layer (firmware/src/ecu_can.c) as the SIL ECU's ``CanLayer``: receive checks,
mailbox, staleness and frame packing run in the C that would be flashed, through cffi.

Raw units at this boundary are the DBC's: x_L 0.2 um, pressures 400 Pa, u 1 nA, xi1 20 nm, z4
0.004 m/s^3, w_opt 1/16 rad/s, k 0.2 um. ``CDEF`` mirrors ecu_can.h and e2e_p02.h; its layout is
checked against the real header by tests/test_ecu_can_c.py (a probe compiled with the header).
"""

from __future__ import annotations

from collections import Counter
from typing import Any

from cffi import FFI

from ecu_emulator.canbus import codec
from ecu_emulator.ecu_can_layer import SENSORS_ID, Sample
from ecu_emulator.firmware_build import build_host_library
from plant_sim.sensors import Measurement

# e2e_p02.h's types (also used by tests/test_e2e.py)
E2E_CDEF = """
typedef struct {
    uint8_t data_id_list[16];
    uint8_t data_length;
    uint8_t max_delta_counter;
} e2e_p02_config_t;
typedef enum {
    E2E_P02_OK = 0, E2E_P02_INITIAL = 1, E2E_P02_OK_SOME_LOST = 2, E2E_P02_REPEATED = 3,
    E2E_P02_WRONG_SEQUENCE = 4, E2E_P02_ERROR = 5
} e2e_p02_status_t;
typedef struct { uint8_t counter; } e2e_p02_tx_t;
typedef struct {
    uint8_t last_valid_counter; uint8_t wait_for_first_data; uint8_t lost_data; uint8_t status;
} e2e_p02_rx_t;
"""
CDEF = E2E_CDEF + """
typedef struct {
    uint32_t stale_timeout_us; int32_t x_l_abs_max_raw; uint16_t p_min_raw; uint16_t p_max_raw;
} ecu_can_config_t;
typedef enum {
    ECU_CAN_ACCEPTED = 0, ECU_CAN_UNKNOWN_ID = 1, ECU_CAN_WRONG_DLC = 2, ECU_CAN_CRC_ERROR = 3,
    ECU_CAN_REPEATED = 4, ECU_CAN_WRONG_SEQUENCE = 5, ECU_CAN_RANGE = 6
} ecu_can_rx_status_t;
typedef struct {
    uint16_t unknown_id; uint16_t wrong_dlc; uint16_t crc_error; uint16_t repeated;
    uint16_t wrong_sequence; uint16_t range; uint16_t stale; uint16_t lost;
} ecu_can_counters_t;
typedef struct {
    int32_t x_l_raw; uint16_t p_p_raw; uint16_t p_r_raw; uint32_t rx_time_us; uint32_t seq;
    uint8_t counter; uint8_t lost; uint8_t valid;
} ecu_can_mailbox_t;
typedef struct {
    int32_t x_l_raw; uint16_t p_p_raw; uint16_t p_r_raw; uint32_t rx_time_us; uint32_t age_us;
    uint32_t seq; uint8_t counter; uint8_t lost; uint8_t valid; uint8_t stale;
} ecu_can_sensors_t;
typedef struct {
    ecu_can_config_t cfg;
    e2e_p02_rx_t rx_e2e;
    e2e_p02_tx_t tx_valve;
    e2e_p02_tx_t tx_status1;
    e2e_p02_tx_t tx_status2;
    ecu_can_mailbox_t mailbox;
    ecu_can_counters_t cnt;
    uint8_t stale_latched;
    uint8_t release_counter;
} ecu_can_t;
void ecu_can_default_config(ecu_can_config_t *cfg);
int ecu_can_init(ecu_can_t *ecu, const ecu_can_config_t *cfg);
void ecu_can_reset(ecu_can_t *ecu);
ecu_can_rx_status_t ecu_can_rx(ecu_can_t *ecu, uint32_t id, uint8_t dlc, const uint8_t data[8], uint32_t now_us);
void ecu_can_sensors(const ecu_can_t *ecu, uint32_t now_us, ecu_can_sensors_t *out);
void ecu_can_note_release(ecu_can_t *ecu, uint32_t now_us);
uint8_t ecu_can_pack_valve_command(ecu_can_t *ecu, int32_t u_nA, uint8_t mode, uint8_t out[8]);
uint8_t ecu_can_pack_status1(ecu_can_t *ecu, uint8_t mode, int32_t xi1_raw, int32_t z4_raw, uint8_t out[8]);
uint8_t ecu_can_pack_status2(ecu_can_t *ecu, int32_t w_opt_raw, int32_t k_raw, uint8_t out[8]);
"""
ACCEPTED = 0
Q_X = codec.resolution(codec.PLANT_SENSORS, "x_L")
Q_P = codec.resolution(codec.PLANT_SENSORS, "P_p")
U32 = 1 << 32
_lib_cache: dict[str, tuple[Any, Any]] = {}


def _load() -> tuple[Any, Any]:
    path = str(build_host_library())
    if path not in _lib_cache:
        ffi = FFI()
        ffi.cdef(CDEF)
        _lib_cache[path] = (ffi, ffi.dlopen(path))
    return _lib_cache[path]


class CCanLayer:
    def __init__(self, stale_us: int = 3000) -> None:
        self.ffi, self.lib = _load()
        cfg = self.ffi.new("ecu_can_config_t *")
        self.lib.ecu_can_default_config(cfg)
        cfg.stale_timeout_us = stale_us
        self.ecu = self.ffi.new("ecu_can_t *")
        if self.lib.ecu_can_init(self.ecu, cfg) != 0:
            raise RuntimeError("ecu_can_init refused the configuration")
        if self.ecu.cfg.stale_timeout_us != stale_us:  # a cdef that drifted from the header
            raise RuntimeError("ecu_can_t layout of the cdef does not match the library")
        self._buf = self.ffi.new("uint8_t[8]")
        self._out = self.ffi.new("uint8_t[8]")
        self._sens = self.ffi.new("ecu_can_sensors_t *")
        self._latest: Sample | None = None
        self.ecu_rejected_unknown = 0

    @property
    def counts(self) -> Counter[str]:
        c = self.ecu.cnt
        out: Counter[str] = Counter(
            rx_crc_errors=c.crc_error,
            rx_counter_errors=c.repeated + c.wrong_sequence,
            rx_dlc_errors=c.wrong_dlc,
            rx_range=c.range,
            rx_stale=c.stale,
            rx_unknown_id=c.unknown_id,
            lost=c.lost,
        )
        out["rejected"] = c.crc_error + c.repeated + c.wrong_sequence + c.wrong_dlc + c.range + c.unknown_id
        return +out

    def _sample(self, mb: Any, arrival_us: int) -> Sample:
        return Sample(Measurement(mb.x_l_raw * Q_X, mb.p_p_raw * Q_P, mb.p_r_raw * Q_P), int(mb.counter), arrival_us)

    def rx(self, t_us: int, frame_id: int, data: bytes) -> Sample | None:
        n = len(data)
        self.ffi.memmove(self._buf, (data + bytes(8))[:8], 8)
        st = self.lib.ecu_can_rx(self.ecu, frame_id, n & 0xFF, self._buf, t_us % U32)
        if st != ACCEPTED:
            return None
        self._latest = self._sample(self.ecu.mailbox, t_us)
        return self._latest

    def latest(self) -> Sample | None:
        return self._latest

    def release(self, t_us: int) -> Sample | None:
        self.lib.ecu_can_note_release(self.ecu, t_us % U32)
        if not self.ecu.mailbox.valid:
            return None
        return self._latest

    def pack_valve(self, u_A: float, mode: int) -> bytes:
        u_nA = max(-(2**31), min(2**31 - 1, round(u_A * 1e9)))
        self.lib.ecu_can_pack_valve_command(self.ecu, u_nA, mode, self._out)
        return bytes(self._out)

    def pack_status(self, mode: int, xi1: float, z4: float, w: float, k: float) -> tuple[bytes, bytes]:
        def raw(v: float, q: float) -> int:
            return max(-(2**31), min(2**31 - 1, round(v / q)))

        self.lib.ecu_can_pack_status1(self.ecu, mode, raw(xi1, 2e-8), raw(z4, 0.004), self._out)
        s1 = bytes(self._out)
        self.lib.ecu_can_pack_status2(self.ecu, raw(w, 0.0625), raw(k, 2e-7), self._out)
        return s1, bytes(self._out)


__all__ = ["CDEF", "E2E_CDEF", "SENSORS_ID", "CCanLayer"]
