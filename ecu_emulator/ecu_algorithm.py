"""One periodic ECU task behind one interface, whatever runs it: the float reference (MIL) or the
firmware through cffi (SIL, ``ecu_emulator.sil``).

At tick k the task takes the time, the reference and the measurement, and returns the valve command
u_k with the signals the ECU reports. Internally (both backends): eq. 6 model terms from the
measurement, observer estimate z_k, controller, then the observer propagates with u_k.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from ecu_emulator.config import ParamSet
from ecu_emulator.reference.controllers import ControlInput, Reference, make_controller
from ecu_emulator.reference.observers import make_observer
from plant_sim.params import PlantParams
from plant_sim.sensors import Measurement
from plant_sim.third_order import ThirdOrderModel

BACKENDS = ("mil", "sil")


@dataclass(frozen=True, slots=True)
class EcuOutput:
    u: float  # A, applied command
    k: float  # m, barrier boundary (inf without one)
    xi1: float  # m
    clamped: bool  # barrier guard active
    saturated: bool  # current limit active
    z: tuple[float, float, float, float]  # estimate used this tick (before propagation)
    w: float  # rad/s, bandwidth used
    w_d: float  # rad/s, desired bandwidth
    P_L: float  # Pa


class EcuAlgorithm(Protocol):
    observer: str
    controller: str

    def reset(self, z0: tuple[float, float, float, float]) -> None: ...

    def step(self, t: float, ref: Reference, meas: Measurement) -> EcuOutput: ...


class MilEcu:
    """The float64 reference of the ECU task."""

    def __init__(self, ps: ParamSet, observer: str, controller: str, nominal: PlantParams | None = None) -> None:
        self.model = ThirdOrderModel((nominal or PlantParams()).with_(leakage="remark2"))
        self.obs = make_observer(observer, ps.observer, self.model.p, ps.ecu.T)
        self.ctl = make_controller(controller, ps.controller, ps.ecu.T)
        self.observer = self.obs.name
        self.controller = self.ctl.name

    def reset(self, z0: tuple[float, float, float, float]) -> None:
        self.obs.reset(z0)
        self.ctl.reset()

    def step(self, t: float, ref: Reference, meas: Measurement) -> EcuOutput:
        terms = self.model.terms(meas.x_L, meas.P_p, meas.P_r)
        est = self.obs.estimate(meas, terms)
        out = self.ctl.step(ControlInput(t, ref, meas, terms, est))
        self.obs.propagate(out.u)
        return EcuOutput(out.u, out.k, out.xi1, out.barrier_clamped, out.saturated, est.z, est.w, est.w_d, est.P_L)


def make_ecu(backend: str, ps: ParamSet, observer: str, controller: str) -> EcuAlgorithm:
    b = backend.lower()
    if b == "mil":
        return MilEcu(ps, observer, controller)
    if b == "sil":
        from ecu_emulator.sil import SilEcu  # builds the firmware on first use

        ecu: EcuAlgorithm = SilEcu(ps, observer, controller)
        return ecu
    raise ValueError(f"unknown backend {backend!r} (one of {', '.join(BACKENDS)})")
