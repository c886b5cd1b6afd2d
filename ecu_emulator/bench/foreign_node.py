"""Other nodes on the bench's bus: foreign traffic and a babbling idiot (``canbus.faults``
``ForeignTraffic``, ``Babble``) as one bus node. Its frames go through the medium's arbitration
like the bench's own (``Medium.transmit``), so they cost bus time and delay the plant's and the
ECU's frames; every other node receives them.

The node is a CAN controller with ``mailboxes`` transmit buffers: a generated frame is handed to
the medium when a mailbox is free, else it waits in a software queue of ``queue_max`` frames (0 by
default; a full queue drops the new frame, counted). A mailbox frees when the frame has been on
the bus: the node listens on a second port (``<name>/monitor``), which hears every frame on the
bus, its own included, and matches its frames by id and payload. So a babbling idiot asked for
more than the bus can carry keeps the bus saturated, and at most ``mailboxes + queue_max`` of its
frames outlive its window.

Foreign traffic never uses an id of the DBC (a frame drawn with one is not sent, and counted
``excluded``): on a real bus two senders of one id collide. A babbling idiot sends the id it is
given, a bench id included (for tests of the receivers' checks).

The frames are drawn from the seeded ``FaultPipeline`` in chunks of ``chunk_us``; the sequence
does not depend on the chunk size.
"""

from __future__ import annotations

import functools
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

import can

from ecu_emulator.canbus import codec
from ecu_emulator.canbus.faults import Babble, FaultModel, FaultPipeline, ForeignTraffic
from ecu_emulator.canbus.medium import Medium
from ecu_emulator.canbus.vtime import EventScheduler

NAME = "FOREIGN"
BENCH_IDS = frozenset(m.frame_id for m in codec.DB.messages)


@dataclass(slots=True)
class ForeignCounters:
    generated: int = 0  # frames the models produced
    excluded: int = 0  # foreign frames drawn with a bench id, not sent
    sent: int = 0  # frames that were on the bus
    dropped: int = 0  # frames lost to a full software queue
    heard: int = 0  # frames of the other nodes this node received (ignored)

    def as_dict(self) -> dict[str, int]:
        return {k: getattr(self, k) for k in self.__slots__}


class ForeignNode:
    def __init__(
        self,
        sched: EventScheduler,
        medium: Medium,
        models: Sequence[FaultModel],
        seed: int = 0,
        name: str = NAME,
        mailboxes: int = 3,
        queue_max: int = 0,
        chunk_us: int = 10_000,
    ) -> None:
        if mailboxes < 1 or queue_max < 0 or chunk_us < 1:
            raise ValueError("ForeignNode: mailboxes >= 1, queue_max >= 0, chunk_us >= 1")
        self.sched, self.medium, self.name = sched, medium, name
        if not models or not all(isinstance(m, ForeignTraffic | Babble) for m in models):
            raise ValueError("ForeignNode takes foreign-traffic and babble models, at least one")
        self.pipe = FaultPipeline(models, seed)
        # bench ids a babbling idiot was told to send (foreign traffic never sends a bench id)
        self._babble_ids = {m.arbitration_id for m in models if isinstance(m, Babble)} & BENCH_IDS
        self.mailboxes, self.queue_max, self.chunk_us = mailboxes, queue_max, chunk_us
        self.counters = ForeignCounters()
        self._in_flight: list[tuple[int, bytes]] = []
        self._queue: deque[tuple[int, bytes]] = deque()
        self._until_us = 0
        medium.attach(name, self._heard)
        medium.attach(f"{name}/monitor", self._monitor)
        sched.at(0, self._generate)

    def _generate(self, t_us: int) -> None:
        t1 = t_us + self.chunk_us
        for t, msg in self.pipe.foreign(t_us, t1):
            self.sched.at(t, functools.partial(self._emit, fid=msg.arbitration_id, data=bytes(msg.data)))
        self.sched.at(t1, self._generate)

    def _emit(self, t_us: int, fid: int, data: bytes) -> None:
        c = self.counters
        c.generated += 1
        if fid in BENCH_IDS and fid not in self._babble_ids:
            c.excluded += 1
            return
        if len(self._in_flight) < self.mailboxes:
            self._send(fid, data)
        elif len(self._queue) < self.queue_max:
            self._queue.append((fid, data))
        else:
            c.dropped += 1

    def _send(self, fid: int, data: bytes) -> None:
        self._in_flight.append((fid, data))
        self.medium.transmit(self.name, fid, data)

    def _monitor(self, t_us: int, msg: can.Message, sof_us: int) -> None:
        key = (msg.arbitration_id, bytes(msg.data))
        try:
            self._in_flight.remove(key)
        except ValueError:
            return  # another node's frame
        self.counters.sent += 1
        if self._queue:
            self._send(*self._queue.popleft())

    def _heard(self, t_us: int, msg: can.Message, sof_us: int) -> None:
        self.counters.heard += 1
