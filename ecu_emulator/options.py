"""The options with a closed set of values, as ``Literal`` types, and the one check of a string
against them (CLI, scenario and option files, the bench's own arguments all go through
:func:`choice`); :func:`env_choice` checks the bench's environment switches the same way."""

from __future__ import annotations

import os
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


class EnvOptionError(ValueError):
    """An environment switch set to a value it does not take (the message names it, one line)."""


def env_choice(name: str, allowed: tuple[str, ...], error: type[Exception] = EnvOptionError) -> str:
    """The environment variable ``name`` (case and blanks ignored; unset or empty: the first of
    ``allowed``) as one of ``allowed``, else ``error`` naming the variable and its values."""
    value = os.environ.get(name, "").strip().lower() or allowed[0]
    if value not in allowed:
        raise error(f"{name} must be one of {', '.join(allowed)}, not {value!r}")
    return value
