"""A small text progress bar on stderr (no dependency), silent when stderr is not a terminal
unless forced."""

from __future__ import annotations

import sys
import time
from typing import TextIO


class Progress:
    def __init__(self, total: int, stream: TextIO | None = None, enabled: bool | None = None) -> None:
        self.total = max(total, 1)
        self.done = 0
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = self.stream.isatty() if enabled is None else enabled
        self.t0 = time.perf_counter()
        self.label = ""

    def start(self, label: str) -> None:
        self.label = label
        self.draw(0.0)

    def draw(self, frac: float) -> None:
        if not self.enabled:
            return
        pos = (self.done + min(max(frac, 0.0), 1.0)) / self.total
        n = int(30 * pos)
        el = time.perf_counter() - self.t0
        self.stream.write(f"\r[{'#' * n}{'.' * (30 - n)}] {100 * pos:5.1f}% {el:5.1f}s {self.label:<40.40}")
        self.stream.flush()

    def finish_one(self) -> None:
        self.done += 1
        self.draw(0.0)

    def close(self) -> None:
        if self.enabled:
            self.stream.write("\n")
            self.stream.flush()
