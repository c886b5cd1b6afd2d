"""What every ECU backend implements and what the bench sees of it: the periodic task
(``EcuAlgorithm``) and the ECU's CAN layer (``CanLayer``), with the values they exchange. No
backend is imported here; ``ecu.factory`` picks one.

The task: at each release it takes a ``TaskInput`` (the sample slot k, the sample of that slot or
none, the reference at the slot's sampling instant, the release time and the plant's echo of the
command in effect at that instant) and returns the valve command with the signals the ECU reports.
Both backends run the same algorithm (docs/delay-compensation.md): the observers advance to the
slot with the commands actually applied, the state is predicted across the measured delay to the
instant the new command takes effect, the controller acts on that prediction, and a mode machine
bridges missing samples (DEGRADED) and falls back to a safe command (FAULT).

The CAN layer: receive checks into a mailbox, staleness, and the packing of the frames the ECU
sends. Receive checks, each counted in ``RxCounters``: unknown id, DLC, E2E (CRC, frozen or skipped
alive counter), range (|x_L| <= 0.1 m, 0 <= P <= 26.2136 MPa: a clipped sensor reading is refused),
staleness (a task release that finds no valid frame younger than ``stale_us``). A rejected frame is
never used; the mailbox keeps the last good one.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Protocol

from ecu_emulator.canbus.codec import EcuMode
from plant_sim.sensors import Measurement
from plant_sim.value_type import value_type

__all__ = ["EcuMode"]

FAULT_SATURATION = 15  # the rx_* fault fields of EcuStatus2 are 4 bits wide


@value_type
class Reference:
    """x_d and its first three time derivatives (Assumption 3)."""

    x: float
    v: float
    a: float
    j: float


@value_type
class Echo:
    """What a sample says of the valve command in effect at its sampling instant."""

    src: int  # the slot that command was computed for (unwrapped)
    age_us: int | None  # how long it had been in effect, us (None: unknown)


@value_type
class TaskInput:
    """One release of the ECU task."""

    k: int  # sample slot (s_k = k T on the plant's sampling grid)
    ref: Reference  # the reference at s_k
    r_us: int  # release time on the ECU's own clock, us
    meas: Measurement | None = None  # the sample of slot k; None: the slot is bridged
    echo: Echo | None = None


@value_type
class EcuOutput:
    u: float  # A, commanded
    k: float  # m, barrier boundary (inf without one, NaN in FAULT)
    xi1: float  # m, measured (or predicted) position minus reference, at the prediction instant
    clamped: bool  # barrier guard active
    saturated: bool  # current limit active
    z: tuple[float, float, float, float]  # the ESO's estimate at the slot's sampling instant
    w: float  # rad/s, bandwidth used
    w_d: float  # rad/s, desired bandwidth
    P_L: float  # Pa
    mode: int = 1  # EcuMode
    horizon_us: int = 0  # predicted sampling-to-actuation delay the command was computed for


class EcuAlgorithm(Protocol):
    observer: str
    controller: str

    def reset(self, z0: tuple[float, float, float, float]) -> None: ...

    def task(self, inp: TaskInput) -> EcuOutput: ...


@value_type
class Sample:
    meas: Measurement
    counter: int  # alive counter of the PlantSensors frame
    arrival_us: int
    cmd_counter: int = 0  # PlantSensors.CmdCounter: SensorCounter of the command in effect
    cmd_age_us: int | None = None  # PlantSensors.CmdAge in us (None: unknown or no command yet)


@dataclass(slots=True)
class RxCounters:
    """The receive-side counters of the ECU's CAN layer, field for field the firmware's
    ``ecu_can_counters_t`` (firmware/src/ecu_can.h)."""

    unknown_id: int = 0
    wrong_dlc: int = 0
    crc_error: int = 0
    repeated: int = 0
    wrong_sequence: int = 0
    range: int = 0
    stale: int = 0
    lost: int = 0  # frames lost before accepted ones (E2E counter gaps)

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))

    @property
    def counter_errors(self) -> int:
        return self.repeated + self.wrong_sequence

    @property
    def rejected(self) -> int:
        """Frames refused by a receive check (staleness is not a frame)."""
        return self.unknown_id + self.wrong_dlc + self.crc_error + self.counter_errors + self.range

    def status2_faults(self) -> dict[str, int]:
        """The rx_* fault signals of EcuStatus2 (DBC names), each saturated at 15."""
        return {k: min(v, FAULT_SATURATION) for k, v in self._faults().items() if k != "rx_unknown_id"}

    def faults(self) -> dict[str, int]:
        """The non-zero rx_* faults by their DBC-style names (for the run summary)."""
        return {k: v for k, v in self._faults().items() if v}

    def _faults(self) -> dict[str, int]:
        return {
            "rx_crc_errors": self.crc_error,
            "rx_counter_errors": self.counter_errors,
            "rx_dlc_errors": self.wrong_dlc,
            "rx_range": self.range,
            "rx_stale": self.stale,
            "rx_unknown_id": self.unknown_id,
        }


class CanLayer(Protocol):
    @property
    def counters(self) -> RxCounters:
        """Receive-side counters (a snapshot)."""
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

    def pack_valve(self, u_A: float, mode: int, sensor_counter: int | None = None) -> bytes:
        """ValveCommand; SensorCounter = ``sensor_counter`` (the slot the command is for) or, if
        None, the counter of the sample latched by the last ``release``."""
        ...

    def pack_status(self, mode: int, xi1: float, z4: float, w: float, k: float) -> tuple[bytes, bytes]: ...
