"""The virtual ECU's CAN node: a mailbox of the latest valid ``PlantSensors``, the periodic task
(the firmware through ``EcuAlgorithm``: SIL or MIL) released by the sensor frame's arrival or by
its own timer, and the ``ValveCommand`` / ``EcuStatus1/2`` it sends.

Receive checks, each counted: unknown id, DLC, E2E (CRC, frozen or skipped counter), range
(|x_L| <= 0.1 m, 0 <= P <= 25 MPa, the firmware's input envelope), staleness (no valid frame for
``stale_us`` at a release). A rejected frame is never used; the mailbox keeps the last good one.
The reference x_d is evaluated at the measurement's sample time, which the ECU takes as the frame's
start of frame (a CAN controller time-stamps it; the sensor node sends at its sampling instant).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass

import can

from ecu_emulator.canbus import codec
from ecu_emulator.canbus.vtime import CanMedium, Scheduler
from ecu_emulator.ecu_algorithm import EcuAlgorithm, EcuOutput
from ecu_emulator.reference.controllers import Reference
from plant_sim.sensors import Measurement

NAME = "ECU"
_SENSORS_ID = codec.message(codec.PLANT_SENSORS).frame_id
_VALVE_ID = codec.message(codec.VALVE_COMMAND).frame_id
_S1_ID = codec.message(codec.ECU_STATUS1).frame_id
_S2_ID = codec.message(codec.ECU_STATUS2).frame_id
_KNOWN_IDS = {m.frame_id for m in codec.DB.messages}
X_MAX = 0.1  # m
P_MAX = 25e6  # Pa


@dataclass
class Mailbox:
    meas: Measurement
    counter: int
    arrival_us: int
    sample_us: int


class EcuNode:
    def __init__(
        self,
        sched: Scheduler,
        medium: CanMedium,
        algo: EcuAlgorithm,
        reference: Callable[[float], Reference],
        release: str = "arrival",
        period_us: int = 1000,
        phase_us: int = 0,
        compute_us: int = 0,
        status_every: int = 10,
        stale_us: int = 3000,
        on_output: Callable[[int, EcuOutput, int], None] | None = None,
    ) -> None:
        if release not in ("arrival", "timer"):
            raise ValueError(f"release must be 'arrival' or 'timer', got {release!r}")
        self.sched, self.medium, self.algo, self.reference = sched, medium, algo, reference
        self.release, self.period_us, self.compute_us = release, period_us, compute_us
        self.status_every, self.stale_us = status_every, stale_us
        self.on_output = on_output
        self.rx = codec.Receiver()
        self.tx = {n: codec.E2ESender(n) for n in (codec.VALVE_COMMAND, codec.ECU_STATUS1, codec.ECU_STATUS2)}
        self.mailbox: Mailbox | None = None
        self.counts: Counter[str] = Counter()
        self.started = False
        self.releases = 0
        self.last: EcuOutput | None = None
        medium.attach(NAME, self.on_frame)
        if release == "timer":
            sched.at(phase_us, self._timer)

    # -- receive --------------------------------------------------------------------------------
    def on_frame(self, t_us: int, msg: can.Message, sof_us: int) -> None:
        fid = msg.arbitration_id
        if fid in (_VALVE_ID, _S1_ID, _S2_ID):
            return  # own transmissions seen by other ports are not for the ECU
        self.counts["ecu_rx"] += 1
        f = self.rx.decode(fid, bytes(msg.data))
        if not f.accepted:
            self.counts["rejected"] += 1
            key = {
                codec.RxStatus.CRC_ERROR: "rx_crc_errors",
                codec.RxStatus.REPEATED: "rx_counter_errors",
                codec.RxStatus.WRONG_SEQUENCE: "rx_counter_errors",
                codec.RxStatus.WRONG_DLC: "rx_dlc_errors",
                codec.RxStatus.UNKNOWN_ID: "rx_unknown_id",
            }[f.status]
            self.counts[key] += 1
            return
        self.counts["lost"] += f.lost
        s = f.signals
        x, pp, pr = float(s["x_L"]), float(s["P_p"]), float(s["P_r"])
        if abs(x) > X_MAX or not (0.0 <= pp <= P_MAX and 0.0 <= pr <= P_MAX):
            self.counts["rejected"] += 1
            self.counts["rx_range"] += 1
            return
        self.mailbox = Mailbox(Measurement(x, pp, pr), int(f.counter or 0), t_us, sof_us)
        if self.release == "arrival":
            self._task(t_us)

    # -- periodic task ------------------------------------------------------------------------------
    def _timer(self, t_us: int) -> None:
        self._task(t_us)
        self.sched.at(t_us + self.period_us, self._timer)

    def _task(self, t_us: int) -> None:
        mb = self.mailbox
        if mb is None:
            return
        if t_us - mb.arrival_us > self.stale_us:
            self.counts["rx_stale"] += 1
        t_s = mb.sample_us * 1e-6
        ref = self.reference(t_s)
        if not self.started:
            self.algo.reset((mb.meas.x_L, ref.v, ref.a, 0.0))
            self.started = True
        out = self.algo.step(t_s, ref, mb.meas)
        self.last = out
        self.releases += 1
        if self.on_output is not None:
            self.on_output(t_us, out, mb.sample_us)
        send = self.releases
        self.sched.at(t_us + self.compute_us, lambda t: self._send(t, out, mb.counter, send))

    def _fault_nibbles(self) -> dict[str, int]:
        c = self.counts
        return {
            k: min(c[k], 15) for k in ("rx_crc_errors", "rx_counter_errors", "rx_dlc_errors", "rx_stale", "rx_range")
        }

    def _send(self, t_us: int, out: EcuOutput, sensor_counter: int, n: int) -> None:
        mode = codec.EcuMode.RUN
        vc = self.tx[codec.VALVE_COMMAND].encode(
            {"u": out.u, "mode": int(mode), "SensorCounter": sensor_counter}, saturate=True
        )
        self.medium.transmit(NAME, _VALVE_ID, vc)
        self.counts["ecu_tx"] += 1
        if n % self.status_every == 1 or self.status_every == 1:
            k = out.k if out.k != float("inf") else 0.2097
            s1 = self.tx[codec.ECU_STATUS1].encode({"mode": int(mode), "xi1": out.xi1, "z4": out.z[3]}, saturate=True)
            s2 = self.tx[codec.ECU_STATUS2].encode({"w_opt": out.w, "k": k, **self._fault_nibbles()}, saturate=True)
            self.medium.transmit(NAME, _S1_ID, s1)
            self.medium.transmit(NAME, _S2_ID, s2)
            self.counts["ecu_tx"] += 2
