"""The virtual ECU's CAN node: the ECU's CAN layer (mailbox of the latest valid ``PlantSensors``,
receive checks, staleness; an ``ecu.interface.CanLayer``), the periodic task (an
``ecu.interface.EcuAlgorithm``: SIL or MIL) and the ``ValveCommand`` / ``EcuStatus1/2`` it sends.
This is the glue an integrator writes around the firmware on a target: it decides when the task
runs and tells it which sample slot it runs for.

Time base: the plant samples on a grid s_k = grid_phase + k T (``grid_phase_us``: the sensor
node's sampling phase on the time base the nodes share; 0 in the bench). A received sample's slot
is the one its alive counter names (counter = (k + 1) mod 16, the first frame carries 1) among
the slots sampled at or before its arrival, so a sample may arrive up to 16 periods late and
still be placed; the reference is evaluated at the slot's sampling instant.

Release (``release``):
- ``arrival`` (default): the task runs when a sample of a newer slot arrives; if none has arrived
  ``bridge_us`` after the last release (1.5 T by default), it runs for the next slot without one
  (bridged by the prediction) and keeps doing so every period;
- ``timer``: every period at ``phase_us``, with the newest sample if it is of a newer slot, else
  bridged.
A sample of a slot the task has already run for (late, or reordered behind a newer one) is
dropped and counted (``late``). The echo of the command in effect at the sample's instant
(``CmdCounter``, ``CmdAge``) is resolved to the slot that command was computed for.

The C path (``bench/ecu_node_c.py``): with the SIL task and CAN layer, released on arrival and no
compute time, a frame that would be released and answered at once (the first release done, 8
bytes, nothing else due at that instant) goes through one C call that checks it, places it,
runs the task and packs the ValveCommand, the same firmware calls this code makes;
everything else (counters, trace, deadline, status frames) stays here. ``ASEHA_ECU_NODE=py``
turns it off; tests/test_ecu_node_c.py shows both give the same runs.

``on_output`` is a trace hook: it must not queue events (the C path decides before it runs
whether the ValveCommand goes out at once).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import can

from ecu_emulator.bench.ecu_node_c import c_path
from ecu_emulator.bench.slot_reference import SlotReference
from ecu_emulator.canbus import codec
from ecu_emulator.canbus.medium import Medium
from ecu_emulator.canbus.vtime import PRIO_TASK, EventScheduler, new_timer
from ecu_emulator.ecu.factory import make_can_layer
from ecu_emulator.ecu.interface import (
    CanLayer,
    Echo,
    EcuAlgorithm,
    EcuMode,
    EcuOutput,
    Reference,
    RxCounters,
    Sample,
    TaskInput,
)
from ecu_emulator.options import RELEASES, choice

NAME = "ECU"
_VALVE_ID = codec.message(codec.VALVE_COMMAND).frame_id
_S1_ID = codec.message(codec.ECU_STATUS1).frame_id
_S2_ID = codec.message(codec.ECU_STATUS2).frame_id
_OWN_IDS = frozenset((_VALVE_ID, _S1_ID, _S2_ID))
_SENT_MASK = (1 << 64) - 1  # the slots a command was computed for: the last 64


def slot_of(counter: int, latest_slot: int) -> int:
    """The slot <= latest_slot whose alive counter ((slot + 1) mod 16) is ``counter``."""
    return latest_slot - ((latest_slot - (counter - 1)) % 16)


@dataclass(slots=True)
class TaskCounters:
    releases: int = 0  # task runs
    bridged: int = 0  # runs for a slot without its sample
    late: int = 0  # samples dropped: their slot had already been run (late or out of order)
    mode_changes: list[tuple[int, int, int]] = field(default_factory=list)  # (t_us, slot, new mode)


class EcuNode:
    def __init__(
        self,
        sched: EventScheduler,
        medium: Medium,
        algo: EcuAlgorithm,
        reference: Callable[[float], Reference] | SlotReference,
        release: str = "arrival",
        period_us: int = 1000,
        phase_us: int = 0,
        compute_us: int = 0,
        status_every: int = 10,
        stale_us: int = 3000,
        on_output: Callable[[int, EcuOutput, int], None] | None = None,
        can_layer: CanLayer | None = None,
        grid_phase_us: int = 0,
        bridge_us: int | None = None,
    ) -> None:
        self.release = choice("release", release, RELEASES)
        self.sched, self.medium, self.algo = sched, medium, algo
        # the reference at each slot's sampling instant (a table shared with the bench's trace
        # when it passes one on this grid; else one of the node's own over its function)
        if isinstance(reference, SlotReference) and (reference.grid_phase_us, reference.period_us) == (
            grid_phase_us,
            period_us,
        ):
            self.refs = reference
        else:
            fn = reference.function if isinstance(reference, SlotReference) else reference
            self.refs = SlotReference(fn, grid_phase_us, period_us)
        self.period_us, self.compute_us = period_us, compute_us
        self.status_every, self.stale_us = status_every, stale_us
        self.grid_phase_us = grid_phase_us
        self.bridge_us = bridge_us if bridge_us is not None else period_us + period_us // 2
        if self.bridge_us < period_us:  # (a deadline then never moves earlier: see _deadline)
            raise ValueError(f"bridge_us must be at least one period ({period_us} us), got {self.bridge_us}")
        self.on_output = on_output
        self.can: CanLayer = can_layer if can_layer is not None else make_can_layer("mil", stale_us)
        self.rx_frames = 0  # frames delivered to the ECU (its own are not)
        self.tx_frames = 0
        self.started = False
        self.tasks = TaskCounters()
        self.mode = int(EcuMode.INIT)
        self.last: EcuOutput | None = None
        self.k_last = -1  # the slot of the last release
        self._pending: tuple[int, Sample] | None = None  # newest accepted sample not yet used
        self._sent = 0  # bit j: a command was computed for slot k_last - j (the last 64 slots)
        # the bridge deadline (arrival release): one timer, re-armed at each release (vtime.Timer:
        # one queued event at a time, in the place an event queued at the newest release has)
        self._deadline_timer = new_timer(sched, self._deadline, PRIO_TASK)
        # the receive-to-command path in C (bench/ecu_node_c.py), where it runs as this code does
        self._c = c_path(self.can, algo, self.refs, self.release, compute_us)
        medium.attach(NAME, self.on_frame)
        if self.release == "timer":
            sched.at(phase_us, self._timer)

    @property
    def counters(self) -> RxCounters:
        return self.can.counters

    @property
    def mailbox(self) -> Sample | None:
        return self.can.latest()

    @property
    def releases(self) -> int:
        return self.tasks.releases

    # -- receive --------------------------------------------------------------------------------
    def on_frame(self, t_us: int, msg: can.Message, sof_us: int) -> None:
        fid = msg.arbitration_id
        if fid in _OWN_IDS:
            return  # own transmissions seen by other ports are not for the ECU
        self.rx_frames += 1
        c = self._c
        if c is not None and self.started and len(msg.data) == 8 and self.sched.nothing_due(t_us, PRIO_TASK):
            # the C path: a release here would send at once (what _task decides after the task:
            # nothing it does queues an event), so check, release and pack in one call
            k = c.rx(*c.args, fid, bytes(msg.data), t_us, self.k_last, self._sent, c.o, c.frame)
            if k >= 0:
                c.can.arrival_us = t_us  # (the mailbox's sample arrived now)
                self._released(t_us, k, c.result(), True, c.frame_bytes[:])
                return
            if k == c.REJECTED:
                return
            c.can.arrival_us = t_us
            if k == c.LATE:
                self.tasks.late += 1
                return
            # NO_REF: a slot beyond the C's window of the reference: released here, window moved on
            sample = self.can.latest()
            assert sample is not None
            k = self._slot(t_us, sample.counter)
            c.move_window(k)
        else:
            sample = self.can.rx(t_us, fid, bytes(msg.data))
            if sample is None:
                return
            k = self._slot(t_us, sample.counter)
        if k <= self.k_last:
            self.tasks.late += 1
            return
        self._pending = (k, sample)
        if self.release == "arrival":
            self._task(t_us)

    def _slot(self, t_us: int, counter: int) -> int:
        """The slot of a sample with alive counter ``counter`` arrived at ``t_us``."""
        return slot_of(counter, (t_us - self.grid_phase_us) // self.period_us)

    # -- releases ---------------------------------------------------------------------------------
    def _timer(self, t_us: int) -> None:
        if self.started or self._pending is not None:
            self._task(t_us)
        self.sched.at(t_us + self.period_us, self._timer)

    def _arm_deadline(self, due_us: int) -> None:
        """Bridge the next slot at ``due_us`` unless a newer sample comes first (arrival release)."""
        self._deadline_timer.arm(due_us)

    def _deadline(self, t_us: int) -> None:
        """The bridge deadline: the newest release's deadline has come with no newer sample (the
        timer runs this only then). With ``bridge_us`` at least one period a newer release's
        deadline is never earlier than the one queued."""
        self._task(t_us)  # no newer sample in time: bridge the next slot

    def _task(self, t_us: int) -> None:
        self.can.release(t_us)  # counts staleness
        pending, self._pending = self._pending, None
        if pending is not None:
            k, sample = pending
            meas = sample.meas
            # the echo: the command in effect at the sample's instant, resolved to the newest
            # slot < k with its SensorCounter, if a command was computed for that slot
            if sample.cmd_age_us is None and sample.cmd_counter == 0:
                echo = None  # no command in effect yet (or the valve's fail-safe)
            else:
                src = (k - 1) - ((k - 1 - (sample.cmd_counter - 1)) % 16)  # slot_of(sample.cmd_counter, k - 1)
                j = self.k_last - src
                echo = Echo(src, sample.cmd_age_us) if 0 <= j < 64 and self._sent >> j & 1 else None
        elif self.started:
            k, meas, echo = self.k_last + 1, None, None
            self.tasks.bridged += 1
        else:
            return  # INIT: no sample yet
        ref = self.refs.at(k)
        if not self.started:
            assert meas is not None
            self.algo.reset((meas.x_L, ref.v, ref.a, 0.0))
            self.started = True
        out = self.algo.task(TaskInput(k, ref, t_us, meas, echo))
        self._released(t_us, k, out, pending is not None, None)

    def _released(self, t_us: int, k: int, out: EcuOutput, sampled: bool, valve: bytes | None) -> None:
        """After the task ran for slot ``k`` at ``t_us`` (``sampled``: from its sample, else
        bridged): the bookkeeping, the trace, the frames (``valve``: the ValveCommand the C path
        packed, None: packed here) and the next bridge deadline."""
        shift = k - self.k_last
        self._sent = ((self._sent << shift) | 1) & _SENT_MASK if shift < 64 else 1
        self.k_last = k
        self.last = out
        self.tasks.releases += 1
        if out.mode != self.mode:
            self.tasks.mode_changes.append((t_us, k, out.mode))
            self.mode = out.mode
        if self.on_output is not None:
            self.on_output(t_us, out, self.grid_phase_us + k * self.period_us)
        n = self.tasks.releases
        if valve is not None:
            self._send_frames(out, n, valve)
        elif self.compute_us == 0 and self.sched.nothing_due(t_us, PRIO_TASK):
            # the send event would be the next to run (what is left of this event queues nothing
            # at this instant before a task): it runs here, so the order of everything is the same
            self._send(out, n, k)
        else:
            self.sched.at(t_us + self.compute_us, lambda t: self._send(out, n, k))
        if self.release == "arrival":
            # the next slot is due one period after this one's sample arrived; bridge it if its
            # sample is bridge_us late (after a bridged release: one period, keeping the grid)
            self._arm_deadline(t_us + (self.bridge_us if sampled else self.period_us))

    def _send(self, out: EcuOutput, n: int, k: int) -> None:
        self._send_frames(out, n, self.can.pack_valve(out.u, int(out.mode), (k + 1) & 0x0F))

    def _send_frames(self, out: EcuOutput, n: int, valve: bytes) -> None:
        """Transmit the ValveCommand ``valve`` of release ``n``, and the status frames every
        ``status_every`` releases."""
        self.medium.transmit(NAME, _VALVE_ID, valve)
        self.tx_frames += 1
        if n % self.status_every == 1 or self.status_every == 1:
            # k is inf without a barrier (the CAN layer sends the largest k the DBC carries) and NaN
            # in FAULT (no barrier is enforced then: 0 is sent)
            kb = out.k if not math.isnan(out.k) else 0.0
            s1, s2 = self.can.pack_status(int(out.mode), out.xi1, out.z[3], out.w, kb)
            self.medium.transmit(NAME, _S1_ID, s1)
            self.medium.transmit(NAME, _S2_ID, s2)
            self.tx_frames += 2
