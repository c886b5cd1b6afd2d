"""One real python-can bus as the ``Medium`` of the nodes of one process.

``transmit`` sends at once (the controller and the bus do the arbitration and the timing);
received frames wait in an inbox with their receive time (the kernel's time stamp when the
interface gives one on the same clock, SocketCAN; else the instant they were read) until the
scheduler hands them, in time order with its events, to every attached node. Nodes of the same
process do not see each other's frames (the interfaces do not echo them), as on separate ECUs.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import can

from ecu_emulator.canbus.medium import FrameHandler
from ecu_emulator.realtime.clock import WallScheduler, realtime_us


@dataclass(slots=True)
class WallCounters:
    tx: int = 0  # frames handed to the interface
    tx_errors: int = 0  # sends the interface refused (buffer full, bus down)
    rx: int = 0  # frames received


def rx_time_us(msg: can.Message) -> int:
    """A received frame's time, CLOCK_REALTIME us: its kernel stamp when it has one on this clock
    (SocketCAN), else now (the instant it was read)."""
    now = realtime_us()
    stamp = round(msg.timestamp * 1e6)
    return stamp if 0 <= now - stamp < 1_000_000 else now


class WallMedium:
    def __init__(self, bus: can.BusABC, sched: WallScheduler) -> None:
        self.bus, self.sched = bus, sched
        self.handlers: list[FrameHandler] = []
        self.counters = WallCounters()
        self.current: can.Message | None = None  # the frame being handled, None between frames
        self.current_rx_us = 0  # its receive time, CLOCK_REALTIME us since the Unix epoch
        self.inbox: deque[tuple[int, int, can.Message]] = deque()  # (bench us, rx us, frame), received

    def attach(self, node: str, on_frame: FrameHandler) -> None:
        self.handlers.append(on_frame)

    def transmit(self, sender: str, arbitration_id: int, data: bytes) -> None:
        msg = can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=False)
        try:
            self.bus.send(msg, timeout=0.001)
        except can.CanError:
            self.counters.tx_errors += 1
            return
        self.counters.tx += 1

    def receive(self, timeout_s: float) -> bool:
        """Read at most one frame (waiting up to ``timeout_s``) into the inbox, with its receive
        time; False when none came."""
        msg = self.bus.recv(timeout=timeout_s)
        if msg is None:
            return False
        rx_us = rx_time_us(msg)
        self.counters.rx += 1
        self.inbox.append((self.sched.bench_us(rx_us), rx_us, msg))
        return True

    def drain(self) -> None:
        """Everything the interface already holds, into the inbox."""
        while self.receive(0.0):
            pass

    def next_frame_us(self) -> int | None:
        """Bench time of the oldest frame in the inbox, None if it is empty."""
        return self.inbox[0][0] if self.inbox else None

    def deliver_next(self) -> None:
        """Hand the oldest frame of the inbox to every attached node, at its receive time."""
        t, rx_us, msg = self.inbox.popleft()
        self.sched.now_us = t
        self.current, self.current_rx_us = msg, rx_us
        try:
            for h in self.handlers:
                h(t, msg, t)
        finally:
            self.current = None
