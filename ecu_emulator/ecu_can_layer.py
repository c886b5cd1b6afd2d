"""The ECU's CAN handling behind one interface: receive checks into a mailbox, staleness, and the
packing of the frames it sends. ``PyCanLayer`` is the Python reference (the project's codec, with
cantools' E2E); the SIL backend uses the firmware's own ``ecu_can.c`` (``ecu_emulator.sil``), so
that what is tested is what would be flashed.

Receive checks, each counted: unknown id, DLC, E2E (CRC, frozen or skipped alive counter), range
(|x_L| <= 0.1 m, 0 <= P <= 26.2136 MPa: a clipped sensor reading is refused), staleness (a task
release that finds no valid frame younger than ``stale_us``). A rejected frame is never used; the
mailbox keeps the last good one.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from typing import Protocol

from ecu_emulator.canbus import codec
from plant_sim.sensors import Measurement

SENSORS_ID = codec.message(codec.PLANT_SENSORS).frame_id
X_MAX = 0.1  # m
P_MAX = 65534 * codec.resolution(codec.PLANT_SENSORS, "P_p")  # Pa; 65535 raw = sensor clipped
FAULT_KEYS = ("rx_crc_errors", "rx_counter_errors", "rx_dlc_errors", "rx_stale", "rx_range")


@dataclass(frozen=True, slots=True)
class Sample:
    meas: Measurement
    counter: int  # alive counter of the PlantSensors frame
    arrival_us: int


class CanLayer(Protocol):
    @property
    def counts(self) -> Counter[str]:
        """Receive-side counters: rx_* faults, rejected, lost."""
        ...

    def rx(self, t_us: int, frame_id: int, data: bytes) -> Sample | None:
        """Check one received frame; the new sample if it was accepted, else None (counted)."""
        ...

    def latest(self) -> Sample | None:
        """The mailbox: the newest accepted sample, without counting anything."""
        ...

    def release(self, t_us: int) -> Sample | None:
        """A task release: the latest valid sample (None before the first); counts staleness."""
        ...

    def pack_valve(self, u_A: float, mode: int) -> bytes: ...

    def pack_status(self, mode: int, xi1: float, z4: float, w: float, k: float) -> tuple[bytes, bytes]: ...


class PyCanLayer:
    def __init__(self, stale_us: int = 3000) -> None:
        self.stale_us = stale_us
        self.rxs = codec.Receiver()
        self.tx = {n: codec.E2ESender(n) for n in (codec.VALVE_COMMAND, codec.ECU_STATUS1, codec.ECU_STATUS2)}
        self.counts: Counter[str] = Counter()
        self.sample: Sample | None = None
        self._release_counter = 0
        self._stale_latched = False

    def rx(self, t_us: int, frame_id: int, data: bytes) -> Sample | None:
        f = self.rxs.decode(frame_id, data) if frame_id == SENSORS_ID else None
        if f is None:
            self.counts["rx_unknown_id"] += 1
            self.counts["rejected"] += 1
            return None
        if not f.accepted:
            self.counts["rejected"] += 1
            self.counts[
                {
                    codec.RxStatus.CRC_ERROR: "rx_crc_errors",
                    codec.RxStatus.REPEATED: "rx_counter_errors",
                    codec.RxStatus.WRONG_SEQUENCE: "rx_counter_errors",
                    codec.RxStatus.WRONG_DLC: "rx_dlc_errors",
                }[f.status]
            ] += 1
            return None
        self.counts["lost"] += f.lost
        s = f.signals
        x, pp, pr = float(s["x_L"]), float(s["P_p"]), float(s["P_r"])
        if abs(x) > X_MAX or not (0.0 <= pp <= P_MAX and 0.0 <= pr <= P_MAX):
            self.counts["rejected"] += 1
            self.counts["rx_range"] += 1
            return None
        self.sample = Sample(Measurement(x, pp, pr), int(f.counter or 0), t_us)
        self._stale_latched = False
        return self.sample

    def latest(self) -> Sample | None:
        return self.sample

    def release(self, t_us: int) -> Sample | None:
        s = self.sample
        if s is None:
            return None
        if self._stale_latched or t_us - s.arrival_us > self.stale_us:
            self.counts["rx_stale"] += 1
            self._stale_latched = True
        self._release_counter = s.counter
        return s

    def pack_valve(self, u_A: float, mode: int) -> bytes:
        return self.tx[codec.VALVE_COMMAND].encode(
            {"u": u_A, "mode": mode, "SensorCounter": self._release_counter}, saturate=True
        )

    def pack_status(self, mode: int, xi1: float, z4: float, w: float, k: float) -> tuple[bytes, bytes]:
        c = self.counts
        faults = {key: min(c[key], 15) for key in FAULT_KEYS}
        s1 = self.tx[codec.ECU_STATUS1].encode({"mode": mode, "xi1": xi1, "z4": z4}, saturate=True)
        s2 = self.tx[codec.ECU_STATUS2].encode({"w_opt": w, "k": min(k, 0.2097), **faults}, saturate=True)
        return s1, s2


def make_can_layer(backend: str, stale_us: int = 3000) -> CanLayer:
    """The firmware's C layer for SIL, the Python reference for MIL."""
    if backend.lower() == "sil":
        from ecu_emulator.sil_can import CCanLayer

        layer: CanLayer = CCanLayer(stale_us)
        return layer
    return PyCanLayer(stale_us)
