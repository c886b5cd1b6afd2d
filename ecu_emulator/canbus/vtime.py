"""Deterministic virtual time (integer microseconds) and one CAN bus medium in it.

``Scheduler`` is a heap of timed callbacks; ties are broken by priority, then insertion order, so a
run is a pure function of its inputs. ``CanMedium`` models one classic-CAN bus: frames wait in a
transmit queue, the lowest identifier wins arbitration when the bus is idle, a frame occupies the
bus for its exact bit length at the bitrate (real stuff bits, ``codec.frame_bits``; ``timing``
``worst``: worst-case stuffing; ``ideal``: no time at all, the bus load still counted at the
bitrate), and at the end of transmission it really passes through python-can: sent on the sender's ``can.BusABC`` and
read back on every other node's ``can.BusABC`` (``virtual`` interface by default). Each received
frame then waits in a per-stream delivery queue for its extra latency (0 by default) before the
receiving node sees it.
"""

from __future__ import annotations

import functools
import heapq
import itertools
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import can

from ecu_emulator.canbus import csched
from ecu_emulator.canbus.codec import frame_bits, frame_bits_worst_case
from ecu_emulator.canbus.faults import FaultPipeline, copy_frame
from ecu_emulator.canbus.medium import FrameHandler
from ecu_emulator.options import TIMINGS, Timing, choice

Action = Callable[[int], None]

# Event priorities at equal time: end of transmission, deliveries, tasks, then arbitration (so that
# every frame queued at an instant competes for the bus at that instant).
PRIO_BUS = 0
PRIO_DELIVER = 1
PRIO_TASK = 2
PRIO_ARB = 3


class EventScheduler(Protocol):
    """What the medium and the nodes use of a scheduler: ``Scheduler`` (the Python reference) and
    its C twin (``csched``, ``new_scheduler``) both are one."""

    now_us: int

    @property
    def limit_us(self) -> int: ...

    def at(self, t_us: int, action: Action, prio: int = PRIO_TASK) -> None: ...

    def reserve(self) -> int: ...

    def at_reserved(self, t_us: int, action: Action, prio: int, key: int) -> None: ...

    def after_instant(self, action: Action) -> None: ...

    def run_until(self, t_end_us: int) -> None: ...

    def next_is(self, t_us: int, prio: int) -> bool: ...

    def nothing_due(self, t_us: int, prio: int) -> bool: ...


class Scheduler:
    """The reference scheduler (module doc); ``new_scheduler`` gives the C one where it builds."""

    def __init__(self) -> None:
        self._heap: list[tuple[int, int, int, Action]] = []
        self._seq = itertools.count()
        self.now_us = 0
        self._after: tuple[int, Action] | None = None  # after_instant: (instant, action)
        self.limit_us = -1  # run_until's end while it runs (events up to it may run), else -1

    def at(self, t_us: int, action: Action, prio: int = PRIO_TASK) -> None:
        if t_us < self.now_us:
            raise ValueError(f"event in the past: {t_us} < {self.now_us} us")
        heapq.heappush(self._heap, (t_us, prio, next(self._seq), action))

    def reserve(self) -> int:
        """An insertion-order key taken now, for an event queued later with ``at_reserved``: that
        event ties with others as if it had been queued at this moment. A node re-arming one
        timer uses it so that the event it queues late takes the place the event it stands for
        would have had."""
        return next(self._seq)

    def at_reserved(self, t_us: int, action: Action, prio: int, key: int) -> None:
        """``at``, ordered among equal times and priorities by ``key`` (from ``reserve``); each key
        is used at most once."""
        if t_us < self.now_us:
            raise ValueError(f"event in the past: {t_us} < {self.now_us} us")
        heapq.heappush(self._heap, (t_us, prio, key, action))

    def after_instant(self, action: Action) -> None:
        """Run ``action`` at the current instant once nothing else is due at it: where an event of
        the lowest priority queued now would run (the medium's arbitration, ``PRIO_ARB``), without
        the heap. One at a time: the caller keeps at most one outstanding."""
        if self._after is not None:
            raise RuntimeError("an after-instant action is already pending")
        self._after = (self.now_us, action)

    def run_until(self, t_end_us: int) -> None:
        self.limit_us = t_end_us
        try:
            self._run(t_end_us)
        finally:
            self.limit_us = -1
        self.now_us = t_end_us

    def _run(self, t_end_us: int) -> None:
        h = self._heap
        pop = heapq.heappop
        while True:
            after = self._after
            if after is not None and (not h or h[0][0] > after[0]):
                # nothing left at its instant: an event at (instant, PRIO_ARB) would run now
                self._after = None
                self.now_us = after[0]
                after[1](after[0])
                continue
            if not h or h[0][0] > t_end_us:
                break
            t, _, _, action = pop(h)
            self.now_us = t
            action(t)

    def next_is(self, t_us: int, prio: int) -> bool:
        """An event queued now at (``t_us``, ``prio``) would be the next to run, within the
        current ``run_until``: nothing pending after the instant, nothing queued before it (nor
        at it with a priority as low or lower), and ``t_us`` not beyond the run's end. Its
        caller may then run it at once, setting ``now_us`` to ``t_us``: the order of every
        event is the same."""
        h = self._heap
        return (
            t_us <= self.limit_us
            and self._after is None
            and (not h or h[0][0] > t_us or (h[0][0] == t_us and h[0][1] > prio))
        )

    def nothing_due(self, t_us: int, prio: int) -> bool:
        """No event is queued for ``t_us`` with priority ``prio`` or lower (an event scheduled now at
        (``t_us``, ``prio``) would be the next to run)."""
        h = self._heap
        return not h or h[0][0] > t_us or h[0][1] > prio


class ReTimer(Protocol):
    """One re-armed timer (``Timer``, or its C twin on the C scheduler)."""

    @property
    def armed(self) -> bool: ...

    def arm(self, due_us: int) -> None: ...


class Timer:
    """One timer a node re-arms often (a bridge deadline, a hold time), with the events of one
    queued event per ``arm`` of which only the newest acts, for one event at a time: ``arm`` takes
    a key now (``reserve``: the place an event queued now would have among events at its time and
    priority) and queues an event only when none is; an event that comes before the newest due
    time is queued again at it, with the newest key; the events it skips are the ones that would
    have found a newer arm and done nothing. ``action(t_us)`` runs at the newest due time. Due
    times must not move earlier than the queued event (the callers' due times never do)."""

    def __init__(self, sched: EventScheduler, action: Action, prio: int) -> None:
        self.sched, self.action, self.prio = sched, action, prio
        self.due_us = 0
        self._key = 0
        self.armed = False

    def arm(self, due_us: int) -> None:
        self.due_us = due_us
        self._key = self.sched.reserve()
        if not self.armed:
            self.sched.at_reserved(due_us, self, self.prio, self._key)
            self.armed = True

    def __call__(self, t_us: int) -> None:
        if self.due_us > t_us:
            self.sched.at_reserved(self.due_us, self, self.prio, self._key)
            return
        self.armed = False
        self.action(t_us)


def new_timer(sched: EventScheduler, action: Action, prio: int) -> ReTimer:
    """A ``Timer`` on ``sched``: the C one on the C scheduler."""
    c_type = csched.timer_type(sched)
    if c_type is None:
        return Timer(sched, action, prio)
    timer: ReTimer = c_type(sched, action, prio)
    return timer


def new_scheduler() -> EventScheduler:
    """The scheduler of a virtual-time run: the C one (``csched``) unless ``ASEHA_SCHED`` is
    ``py`` or (with ``auto``, the default) it cannot be built here; ``c`` insists on it
    (``csched.SchedulerBuildError``, one line, where it cannot be built)."""
    mode = csched.scheduler_mode()
    if mode == "py":
        return Scheduler()
    try:
        sched: EventScheduler = csched.scheduler_type()()
    except csched.SchedulerBuildError:
        if mode == "c":
            raise
        return Scheduler()
    return sched


@dataclass
class BusStats:
    busy_us: float = 0.0
    frames: int = 0
    per_id: dict[int, int] = field(default_factory=dict)
    max_wait_us: int = 0  # longest time a frame waited in its controller for the bus (arbitration)
    foreign: dict[tuple[str, int], int] = field(default_factory=dict)  # (node, id) -> foreign frames read


class BusUnavailableError(RuntimeError):
    """The python-can interface/channel could not be opened; the message says how to fix it."""


def open_bus(interface: str, channel: str) -> can.BusABC:
    try:
        if interface == "virtual":
            return can.Bus(interface="virtual", channel=channel, receive_own_messages=False, preserve_timestamps=True)
        return can.Bus(interface=interface, channel=channel)
    except (OSError, can.CanError, ValueError, ImportError) as exc:
        hint = ""
        if interface == "socketcan":
            hint = (
                f" -- create it with: sudo modprobe vcan && sudo ip link add dev {channel} type vcan && "
                f"sudo ip link set up {channel} (a kernel without CAN cannot: see docs/machines.md)"
            )
        elif interface == "remote":
            hint = (
                " -- start a server: python -m can_remote -H 127.0.0.1 -p PORT -i virtual -c bench "
                "(pip install python-can-remote), then --channel 127.0.0.1:PORT"
            )
        raise BusUnavailableError(f"cannot open CAN bus {interface}:{channel}: {exc}{hint}") from exc


def _worst_case_bits(frame_id: int, data: bytes) -> int:
    return frame_bits_worst_case(len(data))


def frame_bits_on_wire(timing: Timing, frame_id: int, data: bytes) -> int:
    """Bits a frame occupies the bus for: exact stuffing, or worst-case stuffing for ``worst``
    (``ideal`` counts exact bits for the load, but takes no time: see ``frame_duration_us``)."""
    if timing == "worst":
        return frame_bits_worst_case(len(data))
    return frame_bits(frame_id, data)


def frame_duration_us(timing: Timing, frame_id: int, data: bytes, bitrate: int) -> int:
    """Integer microseconds (floor) a frame takes on the wire; 0 for ``ideal``."""
    if timing == "ideal":
        return 0
    return frame_bits_on_wire(timing, frame_id, data) * 1_000_000 // bitrate


def _deliver(handler: FrameHandler, msg: can.Message, sof_us: int, t_us: int) -> None:
    handler(t_us, msg, sof_us)


class WireMessage(can.Message):
    """The ``can.Message`` the medium hands to python-can's ``send``: the same message, with a
    direct ``__deepcopy__``. The virtual interface deep-copies each frame for every receiver, and
    python-can's generic copy deep-copies the data bytearray through ``copy``'s reduce protocol,
    about half of what ``send`` + ``recv`` cost. The copy is a plain ``can.Message`` with every
    field equal (the data a new bytearray; the channel, a string, shared as ``deepcopy`` would)."""

    __slots__ = ()

    def __deepcopy__(self, memo: dict[int, object] | None) -> can.Message:
        return copy_frame(self)


# python-can interfaces whose send() keeps nothing of the message it is given (the virtual bus
# deep-copies it for each receiver; socketcan and remote serialize it at once)
_SEND_COPIES = frozenset({"virtual", "socketcan", "remote"})

FrameBits = Callable[[int, bytes], int]
"""Exact bits on the wire of a standard data frame (``codec.frame_bits`` or an equal function)."""


class CanMedium:
    """One classic CAN bus in virtual time (module doc). ``frame_bits`` computes a frame's exact
    length; any function equal to ``codec.frame_bits`` may stand in for it (the bench passes the
    C one of ``firmware/host``, tested equal).

    The end of a frame is one event: the frame is sent and read back through python-can there,
    and each receiver gets it at that instant plus its stream's latency, through its fault
    pipeline. A frame with exactly one receiver, no latency and no fault pipeline is handed to it
    within that event when nothing else is due at that instant before a delivery: the delivery
    event would have been the next one to run, so the order of events is the same."""

    def __init__(
        self,
        sched: EventScheduler,
        interface: str = "virtual",
        channel: str = "aseha",
        bitrate: int = 500_000,
        timing: str = "exact",
        recv_timeout_s: float = 0.0,
        frame_bits: FrameBits = frame_bits,
        frame_bits_address: int = 0,
    ) -> None:
        self.sched = sched
        self.interface = interface
        self.channel = channel
        self.bitrate = bitrate
        self.timing: Timing = choice("timing", timing, TIMINGS)
        self.recv_timeout_s = recv_timeout_s
        self.ports: dict[str, can.BusABC] = {}
        self.handlers: dict[str, FrameHandler] = {}
        self.latency_us: dict[tuple[str, int], int] = {}  # (receiver, id) -> extra delay
        self.faults: dict[str, FaultPipeline] = {}  # receiver -> what happens to the frames it gets
        self._listeners: list[can.Listener] = []
        # the frames queued in the controllers, in arbitration order (id, then queue order):
        # (arbitration_id, seq, data, sender, queued_us); a tuple, not a record: one per frame
        self._pending: list[tuple[int, int, bytes, str, int]] = []
        self._seq = itertools.count()
        self._busy = False  # a frame is on the wire or an arbitration is scheduled
        # the frame on the wire: (arbitration_id, data, sender, start of frame)
        self._wire: tuple[int, bytes, str, int] | None = None
        self._frame_bits = frame_bits
        self._arbitrate_cb: Action = self._arbitrate  # bound once: one event per arbitration, per frame end
        self._finish_cb: Action = self._finish
        self._others: dict[str, list[tuple[str, can.BusABC]]] = {}
        self._plain: set[str] = set()
        # per sender with exactly one other port: (node, its port, its handler, whether the frames
        # it gets take no latency and no fault pipeline); the two-node bench's fast path
        self._pair: dict[str, tuple[str, can.BusABC, FrameHandler, bool]] = {}
        # the frame handed to python-can's send, refilled each time (none: a new one each time)
        self._outgoing: can.Message | None = (
            WireMessage(is_extended_id=False, channel=channel) if interface in _SEND_COPIES else None
        )
        self._stats = BusStats()
        self._count: Callable[[int], None] = self._count_frame
        # on the C scheduler, the C core does transmit, arbitration and the end of frame (see
        # csched.c): the same steps, and _end_of_frame, _dispatch and _read for the rest
        self._core: Any = None
        core_type = csched.medium_core_type(sched)
        if core_type is not None:
            bits_py: FrameBits = self._frame_bits
            if self.timing == "worst":
                bits_py = _worst_case_bits
            timing_code = {"exact": 0, "worst": 1, "ideal": 2}[self.timing]
            self._core = core_type(
                sched,
                self,
                timing_code,
                bitrate,
                frame_bits_address,
                bits_py,
                self._outgoing,
                self._listeners,
                recv_timeout_s,
            )
            self.transmit = self._core.transmit  # type: ignore[method-assign]  # the nodes call the C directly
            self._count = self._core.count

    @property
    def listeners(self) -> list[can.Listener]:
        """python-can listeners that get every frame at its end (append to this list)."""
        return self._listeners

    @property
    def stats(self) -> BusStats:
        """The bus's figures so far (on the C core: read from it)."""
        c = self._core
        if c is None:
            return self._stats
        foreign = self._stats.foreign  # foreign frames are counted here (_read)
        return BusStats(c.busy_us, c.frames, c.per_id(), c.max_wait_us, foreign)

    def _count_frame(self, fid: int) -> None:
        st = self._stats
        st.frames += 1
        per_id = st.per_id
        per_id[fid] = per_id.get(fid, 0) + 1

    def attach(self, node: str, on_frame: FrameHandler) -> None:
        """``on_frame(t_us, msg, sof_us)``: delivery time, the frame, its start-of-frame time."""
        self.ports[node] = open_bus(self.interface, self.channel)
        self.handlers[node] = on_frame
        # each sender's receiving ports, in attach order (the order the ports are read in)
        self._others = {n: [(m, p) for m, p in self.ports.items() if m != n] for n in self.ports}
        self._update_plain()

    def _update_plain(self) -> None:
        """The nodes whose frames take no latency and no fault pipeline (delivered as they end)."""
        delayed = {n for n, _ in self.latency_us}
        self._plain = {n for n in self.ports if n not in self.faults and n not in delayed}
        self._pair = {
            sender: (node, port, self.handlers[node], node in self._plain)
            for sender, others in self._others.items()
            if len(others) == 1
            for node, port in others
        }
        if self._core is not None:
            for sender, port in self.ports.items():
                pair = self._pair.get(sender)
                self._core.set_sender(
                    sender, port.send, None if pair is None else (pair[0], pair[1], pair[1].recv, pair[2], pair[3])
                )

    def set_faults(self, receiver: str, pipeline: FaultPipeline) -> None:
        """Pass every frame ``receiver`` gets through ``pipeline`` (``canbus.faults``), in virtual
        time, after the stream's fixed latency: it may drop, delay or alter it."""
        self.faults[receiver] = pipeline
        self._update_plain()

    def set_latency(self, receiver: str, arbitration_id: int, latency_us: int) -> None:
        if latency_us < 0:
            raise ValueError("latency must be >= 0 us")
        self.latency_us[(receiver, arbitration_id)] = latency_us
        self._update_plain()

    def transmit(self, sender: str, arbitration_id: int, data: bytes) -> None:
        """Queue a frame in ``sender``'s controller at the current virtual time."""
        heapq.heappush(self._pending, (arbitration_id, next(self._seq), bytes(data), sender, self.sched.now_us))
        if not self._busy:
            self._busy = True
            self.sched.after_instant(self._arbitrate_cb)

    def _arbitrate(self, t_us: int) -> None:
        """The bus is idle: the pending frame with the lowest identifier wins and is transmitted."""
        if not self._pending:
            self._busy = False
            return
        fid, _, data, sender, queued_us = heapq.heappop(self._pending)
        st = self._stats
        wait = t_us - queued_us
        if wait > st.max_wait_us:
            st.max_wait_us = wait
        # the same figures as frame_bits_on_wire and frame_duration_us, the length computed once
        timing = self.timing
        bits = frame_bits_worst_case(len(data)) if timing == "worst" else self._frame_bits(fid, data)
        st.busy_us += bits * 1e6 / self.bitrate
        self._wire = (fid, data, sender, t_us)
        end = t_us if timing == "ideal" else t_us + bits * 1_000_000 // self.bitrate
        sched = self.sched
        if sched.next_is(end, PRIO_BUS):  # the end of frame would be the next event: it runs here
            sched.now_us = end
            self._finish(end)
        else:
            sched.at(end, self._finish_cb, PRIO_BUS)

    def _finish(self, t_us: int) -> None:
        """End of the frame on the wire: through python-can to every other port, then to the
        receivers; the next arbitration if frames are waiting, else the bus is idle."""
        assert self._wire is not None
        fid, data, sender, sof_us = self._wire
        self._wire = None
        self._end_of_frame(t_us, fid, data, sender, sof_us)
        # frames queued until now compete at this instant; otherwise the next one queued starts
        # an arbitration at its own instant (transmit), which is the same
        if self._pending:
            self.sched.after_instant(self._arbitrate_cb)
        else:
            self._busy = False

    def _end_of_frame(self, t_us: int, fid: int, data: bytes, sender: str, sof_us: int) -> None:
        """Frame ``fid``/``data`` of ``sender`` ends at ``t_us``: sent and read back through
        python-can, counted, shown to the listeners, handed to its receivers."""
        msg = self._outgoing
        if msg is None or self._listeners:  # a listener may keep the message: a new one each frame
            msg = WireMessage(
                timestamp=t_us * 1e-6, arbitration_id=fid, data=data, is_extended_id=False, channel=self.channel
            )
        else:  # python-can's send copies or serializes it: one object, refilled, is the same frame
            msg.timestamp, msg.arbitration_id, msg.data, msg.dlc = t_us * 1e-6, fid, bytearray(data), len(data)
        self.ports[sender].send(msg)
        self._count(fid)
        for lst in self._listeners:
            lst.on_message_received(msg)
        pair = self._pair.get(sender)
        if pair is not None:
            # the bench's two nodes: the one other port usually holds just this frame
            node, port, handler, plain = pair
            got = port.recv(timeout=self.recv_timeout_s)
            if got is not None and got.arbitration_id == fid and got.data == data:
                if plain and self.sched.nothing_due(t_us, PRIO_DELIVER):
                    handler(t_us, got, sof_us)  # as in _dispatch, with nothing to look up
                else:
                    self._dispatch([(node, got, sof_us)], t_us)
            else:
                self._dispatch(self._read(node, port, got, fid, data, t_us, sof_us, []), t_us)
        else:
            got_frames: list[tuple[str, can.Message, int]] = []
            for node, port in self._others[sender]:
                self._read(node, port, port.recv(timeout=self.recv_timeout_s), fid, data, t_us, sof_us, got_frames)
            self._dispatch(got_frames, t_us)

    def _read(
        self,
        node: str,
        port: can.BusABC,
        got: can.Message | None,
        fid: int,
        data: bytes,
        t_us: int,
        sof_us: int,
        into: list[tuple[str, can.Message, int]],
    ) -> list[tuple[str, can.Message, int]]:
        """What ``node``'s port holds at the end of frame ``fid``/``data``, from ``got`` (its first read) on.

        On a bus shared with other programs (remote, socketcan) the port may hold foreign frames
        queued before this one: each is received as what it is, at this instant, and the port is
        read until this frame comes, so a foreign frame never shifts, delays or replaces the
        bench's own (a duplicate of it sent by someone else is a foreign frame)."""
        st = self._stats
        while got is not None:  # None: the interface lost it, nothing to deliver
            if got.arbitration_id == fid and got.data == data:
                into.append((node, got, sof_us))
                break
            key = (node, got.arbitration_id)
            st.foreign[key] = st.foreign.get(key, 0) + 1
            into.append((node, got, t_us))
            got = port.recv(timeout=self.recv_timeout_s)
        return into

    def _dispatch(self, got_frames: list[tuple[str, can.Message, int]], t_us: int) -> None:
        """Hand the frames read at ``t_us`` on. A single frame with no latency and no fault
        pipeline, with nothing due before a delivery at this instant, is handed over here: its
        delivery event would be the next one to run. Otherwise each goes through ``_receive``."""
        if len(got_frames) == 1:
            node, got, sof = got_frames[0]
            if (
                node not in self.faults
                and not self.latency_us.get((node, got.arbitration_id))
                and self.sched.nothing_due(t_us, PRIO_DELIVER)
            ):
                self.handlers[node](t_us, got, sof)
            else:
                self._receive(node, got, t_us, sof)
        else:
            for node, got, sof in got_frames:
                self._receive(node, got, t_us, sof)

    def _receive(self, node: str, got: can.Message, t_us: int, sof_us: int) -> None:
        """A frame read by ``node``'s port at ``t_us``: through the stream's latency and the
        node's fault pipeline (if any) to its handler."""
        lat = self.latency_us.get((node, got.arbitration_id), 0)
        handler = self.handlers[node]
        pipe = self.faults.get(node)
        if pipe is None:
            self.sched.at(t_us + lat, functools.partial(_deliver, handler, got, sof_us), PRIO_DELIVER)
            return
        for t_d, m in pipe.process(got, t_us + lat):
            self.sched.at(t_d, functools.partial(_deliver, handler, m, sof_us), PRIO_DELIVER)
        nxt = pipe.next_deadline_us()
        if nxt is not None:
            self.sched.at(max(nxt, t_us), functools.partial(self._poll, node=node, sof_us=sof_us), PRIO_DELIVER)

    def _poll(self, t_us: int, node: str, sof_us: int) -> None:
        """Frames a fault pipeline held back (reordering) whose time has come."""
        for t_d, m in self.faults[node].poll(t_us):
            self.sched.at(max(t_d, t_us), functools.partial(_deliver, self.handlers[node], m, sof_us), PRIO_DELIVER)

    def shutdown(self) -> None:
        for port in self.ports.values():
            port.shutdown()
        self.ports.clear()
        if self._core is not None:
            self._core.close()  # its references to the ports, the handlers and this medium
