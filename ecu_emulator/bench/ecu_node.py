"""The virtual ECU's CAN node: the ECU's CAN layer (mailbox of the latest valid ``PlantSensors``,
receive checks, staleness; an ``ecu.interface.CanLayer``), the periodic task (an
``ecu.interface.EcuAlgorithm``: SIL or MIL) released by the sensor frame's arrival or by its own
timer, and the ``ValveCommand`` / ``EcuStatus1/2`` it sends.

The reference x_d is evaluated at the measurement's sample time, which the ECU takes as the frame's
start of frame (a CAN controller time-stamps it; the sensor node sends at its sampling instant).
"""

from __future__ import annotations

from collections.abc import Callable

import can

from ecu_emulator.canbus import codec
from ecu_emulator.canbus.medium import Medium
from ecu_emulator.canbus.vtime import Scheduler
from ecu_emulator.ecu.factory import make_can_layer
from ecu_emulator.ecu.interface import CanLayer, EcuAlgorithm, EcuOutput, Reference, RxCounters, Sample
from ecu_emulator.options import RELEASES, choice

NAME = "ECU"
_VALVE_ID = codec.message(codec.VALVE_COMMAND).frame_id
_S1_ID = codec.message(codec.ECU_STATUS1).frame_id
_S2_ID = codec.message(codec.ECU_STATUS2).frame_id


class EcuNode:
    def __init__(
        self,
        sched: Scheduler,
        medium: Medium,
        algo: EcuAlgorithm,
        reference: Callable[[float], Reference],
        release: str = "arrival",
        period_us: int = 1000,
        phase_us: int = 0,
        compute_us: int = 0,
        status_every: int = 10,
        stale_us: int = 3000,
        on_output: Callable[[int, EcuOutput, int], None] | None = None,
        can_layer: CanLayer | None = None,
    ) -> None:
        self.release = choice("release", release, RELEASES)
        self.sched, self.medium, self.algo, self.reference = sched, medium, algo, reference
        self.period_us, self.compute_us = period_us, compute_us
        self.status_every, self.stale_us = status_every, stale_us
        self.on_output = on_output
        self.can: CanLayer = can_layer if can_layer is not None else make_can_layer("mil", stale_us)
        self._sof: tuple[int, int] = (-1, -1)  # (arrival, start of frame) of the newest accepted sample
        self.rx_frames = 0  # frames delivered to the ECU (its own are not)
        self.tx_frames = 0
        self.started = False
        self.releases = 0
        self.last: EcuOutput | None = None
        medium.attach(NAME, self.on_frame)
        if self.release == "timer":
            sched.at(phase_us, self._timer)

    @property
    def counters(self) -> RxCounters:
        return self.can.counters

    @property
    def mailbox(self) -> Sample | None:
        return self.can.latest()

    # -- receive --------------------------------------------------------------------------------
    def on_frame(self, t_us: int, msg: can.Message, sof_us: int) -> None:
        fid = msg.arbitration_id
        if fid in (_VALVE_ID, _S1_ID, _S2_ID):
            return  # own transmissions seen by other ports are not for the ECU
        self.rx_frames += 1
        sample = self.can.rx(t_us, fid, bytes(msg.data))
        if sample is None:
            return
        self._sof = (t_us, sof_us)
        if self.release == "arrival":
            self._task(t_us)

    # -- periodic task ------------------------------------------------------------------------------
    def _timer(self, t_us: int) -> None:
        self._task(t_us)
        self.sched.at(t_us + self.period_us, self._timer)

    def _task(self, t_us: int) -> None:
        mb = self.can.release(t_us)
        if mb is None:
            return
        sample_us = self._sof[1] if self._sof[0] == mb.arrival_us else mb.arrival_us
        t_s = sample_us * 1e-6
        ref = self.reference(t_s)
        if not self.started:
            self.algo.reset((mb.meas.x_L, ref.v, ref.a, 0.0))
            self.started = True
        out = self.algo.step(t_s, ref, mb.meas)
        self.last = out
        self.releases += 1
        if self.on_output is not None:
            self.on_output(t_us, out, sample_us)
        n = self.releases
        self.sched.at(t_us + self.compute_us, lambda t: self._send(out, n))

    def _send(self, out: EcuOutput, n: int) -> None:
        mode = int(codec.EcuMode.RUN)
        self.medium.transmit(NAME, _VALVE_ID, self.can.pack_valve(out.u, mode))
        self.tx_frames += 1
        if n % self.status_every == 1 or self.status_every == 1:
            # k is inf without a barrier: the CAN layer sends the largest k the DBC carries
            s1, s2 = self.can.pack_status(mode, out.xi1, out.z[3], out.w, out.k)
            self.medium.transmit(NAME, _S1_ID, s1)
            self.medium.transmit(NAME, _S2_ID, s2)
            self.tx_frames += 2
