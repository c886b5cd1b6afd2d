"""Nonlinear two-chamber ASEHA plant (paper eqs. 1-5, Table 1), disturbances and sensors."""

from plant_sim.params import PlantParams

__all__ = ["PlantParams"]
