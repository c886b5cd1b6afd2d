"""The only place that picks an ECU backend: ``make_ecu`` and ``make_can_layer`` return the MIL
(float reference, Python CAN layer) or the SIL (firmware through cffi) implementation of the
``ecu.interface`` protocols, and ``resolve_backend`` settles which one a run uses."""

from __future__ import annotations

from ecu_emulator.config import ParamSet
from ecu_emulator.ecu.interface import CanLayer, EcuAlgorithm
from ecu_emulator.ecu.sil.task import SilUnsupportedError, check_supported
from ecu_emulator.options import BACKENDS, Backend, choice

__all__ = ["SilUnsupportedError", "make_can_layer", "make_ecu", "resolve_backend"]


def make_ecu(backend: str, ps: ParamSet, observer: str, controller: str) -> EcuAlgorithm:
    b: Backend = choice("backend", backend, BACKENDS)
    if b == "sil":
        from ecu_emulator.ecu.sil.task import SilEcu  # builds the firmware on first use

        return SilEcu(ps, observer, controller)
    from ecu_emulator.ecu.mil.task import MilEcu

    return MilEcu(ps, observer, controller)


def make_can_layer(backend: str, stale_us: int = 3000) -> CanLayer:
    """The firmware's C layer for SIL, the Python twin for MIL."""
    b: Backend = choice("backend", backend, BACKENDS)
    if b == "sil":
        from ecu_emulator.ecu.sil.can_layer import CCanLayer

        return CCanLayer(stale_us)
    from ecu_emulator.ecu.mil.can_layer import PyCanLayer

    return PyCanLayer(stale_us)


def resolve_backend(requested: str | None, observer: str, controller: str) -> tuple[Backend, str | None]:
    """The backend of a run and a note for the user, if any: SIL (the firmware) unless the pair has
    no firmware implementation and no backend was asked for; asking for SIL with one raises
    ``SilUnsupportedError`` saying so."""
    b: Backend | None = None if requested is None else choice("backend", requested, BACKENDS)
    if b == "mil":
        return "mil", None
    try:
        check_supported(observer, controller)
    except SilUnsupportedError as exc:
        if b == "sil":
            raise
        return "mil", f"{exc}; running it on the float reference (MIL)"
    return "sil", None
