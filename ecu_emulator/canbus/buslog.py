"""Bus logs through python-can's writers (asc, blf, log), deterministic for a deterministic run.

python-can's ``ASCWriter`` stamps its header with the wall-clock date; ``DeterministicASCWriter``
stamps it with the log's own time base instead (virtual time 0 = 2000-01-01 00:00:00 UTC), so the
same run gives the same bytes. BLF and canutils ``.log`` depend only on the message timestamps.
"""

from __future__ import annotations

from datetime import UTC, datetime, timedelta
from pathlib import Path

import can

EPOCH = datetime(2000, 1, 1, tzinfo=UTC)
FORMATS = ("asc", "blf", "log")


class DeterministicASCWriter(can.ASCWriter):
    """Header dates from the log's time base, and lines relative to virtual time 0 (not to the first
    frame), so a reader recovers every frame's virtual time exactly."""

    def __init__(self, file: str, channel: int = 1) -> None:
        super().__init__(file, channel=channel)
        self.log_event("virtual time base", 0.0)  # fixes the trigger block start at t = 0

    def _format_header_datetime(self, dt: datetime) -> str:
        base = EPOCH + timedelta(seconds=getattr(self, "last_timestamp", 0.0))
        msec = base.microsecond // 1000 % 1000
        return base.strftime(self.FORMAT_DATE.format(msec))


def open_writer(path: Path, fmt: str) -> can.Listener:
    if fmt not in FORMATS:
        raise ValueError(f"log format {fmt!r} is not one of {', '.join(FORMATS)}")
    if fmt == "asc":
        return DeterministicASCWriter(str(path))
    if fmt == "blf":
        return can.BLFWriter(str(path))
    return can.CanutilsLogWriter(str(path), channel="can0")


def log_path(out: Path, fmt: str) -> Path:
    return out / f"bus.{fmt}"


class LogReadError(ValueError):
    """A file that is not a readable CAN log; the message names the file and the cause."""


def read_log(path: Path) -> list[can.Message]:
    """Every frame of a bus log (python-can's readers: .asc, .blf, .log, .csv, ...), error frames
    left out. A missing file raises FileNotFoundError; an unknown format, a corrupt or truncated
    file, or one without a single CAN frame raises LogReadError with one line saying why."""
    if path.is_dir():
        raise LogReadError(f"{path}: a directory, not a bus log file")
    if not path.is_file():
        raise FileNotFoundError(f"no such log file: {path}")
    try:
        msgs = [m for m in can.LogReader(str(path)) if not m.is_error_frame]
    except Exception as exc:  # python-can's readers fail on a malformed file in many ways (value, struct, zlib, ...)
        raise LogReadError(f"{path}: not a readable CAN log ({type(exc).__name__}: {exc})") from None
    if not msgs:
        raise LogReadError(f"{path}: no CAN frames in the log")
    return msgs
