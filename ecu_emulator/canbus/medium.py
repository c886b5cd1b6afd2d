"""What a CAN node sees of the bus: the ``Medium`` protocol the plant and ECU nodes are typed
against. ``vtime.CanMedium`` implements it (the bus in virtual time); the replay's capture medium
implements it too."""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import can

FrameHandler = Callable[[int, can.Message, int], None]
"""``on_frame(t_us, msg, sof_us)``: delivery time, the frame, its start-of-frame time."""


class Medium(Protocol):
    def attach(self, node: str, on_frame: FrameHandler) -> None:
        """Connect ``node``; ``on_frame`` is called for every frame delivered to it."""
        ...

    def transmit(self, sender: str, arbitration_id: int, data: bytes) -> None:
        """Queue a frame in ``sender``'s controller at the current virtual time."""
        ...
