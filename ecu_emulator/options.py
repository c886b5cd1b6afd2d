"""The options with a closed set of values, as ``Literal`` types, and the one check of a string
against them (CLI, scenario and option files, the bench's own arguments all go through
:func:`choice`)."""

from __future__ import annotations

from typing import Literal, TypeVar, get_args

Backend = Literal["mil", "sil"]  # the float reference, or the firmware through cffi
Timing = Literal["exact", "worst", "ideal"]  # frame transmission time on the medium
Release = Literal["arrival", "timer"]  # what releases the ECU task
LogFormat = Literal["asc", "blf", "log"]

BACKENDS: tuple[Backend, ...] = get_args(Backend)
TIMINGS: tuple[Timing, ...] = get_args(Timing)
RELEASES: tuple[Release, ...] = get_args(Release)
LOG_FORMATS: tuple[LogFormat, ...] = get_args(LogFormat)

T = TypeVar("T", bound=str)


def choice(what: str, value: str, allowed: tuple[T, ...]) -> T:
    """``value`` (case-insensitive) as one of ``allowed``, else ValueError naming ``what``."""
    v = value.lower()
    for a in allowed:
        if a == v:
            return a
    raise ValueError(f"{what} must be one of {', '.join(allowed)}, got {value!r}")
