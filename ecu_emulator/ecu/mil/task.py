"""``MilEcu``: the float64 reference of the ECU task behind ``EcuAlgorithm``."""

from __future__ import annotations

from ecu_emulator.config import ParamSet
from ecu_emulator.ecu.interface import EcuOutput, Reference
from ecu_emulator.ecu.mil.controllers import ControlInput, make_controller
from ecu_emulator.ecu.mil.observers import make_observer
from plant_sim.params import PlantParams
from plant_sim.sensors import Measurement
from plant_sim.third_order import ThirdOrderModel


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
