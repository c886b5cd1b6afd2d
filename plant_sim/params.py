"""Table 1 of the paper as a frozen, typed parameter object.

Reconstructions of the PDF conversion (see docs/reconstruction.md, section 1):
- ``V_r = V_r0 - A_r x`` (the printed ``+`` lost its sign: extending the piston shrinks the rod side);
- ``k_t = C_d * omega * sqrt(2 / rho)`` (the root was lost), about 3.78e-4.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from typing import Literal

LeakageForm = Literal["remark2", "physical"]


@dataclass(frozen=True, slots=True)
class PlantParams:
    """Physical parameters of one suspension unit (SI units), Table 1 of the paper."""

    A_p: float = 5.67e-3  # cap-side piston area, m^2
    A_r: float = 1.25e-3  # rod-side piston area, m^2
    V_p0: float = 1.022e-3  # cap-side initial volume, m^3
    V_r0: float = 2.26e-4  # rod-side initial volume, m^3
    P_s: float = 1.78e7  # supply pressure, Pa
    P_0: float = 0.0  # return pressure, Pa
    m_L: float = 1500.0  # sprung mass, kg
    g: float = 9.8  # gravity, m/s^2
    beta_e: float = 7e8  # effective bulk modulus, Pa
    B: float = 1500.0  # viscous damping, N s/m
    c_ip: float = 5e-12  # internal leakage, m^3/(s Pa)
    c_ep: float = 1e-12  # external leakage, m^3/(s Pa)
    C_d: float = 0.7  # discharge coefficient
    omega: float = 0.0112  # spool area gradient, m
    k_sv: float = 0.2  # spool displacement per current, m/A
    rho: float = 860.0  # fluid density, kg/m^3
    # Options that are off in the paper.
    leakage: LeakageForm = "remark2"  # internal leakage model used by the plant
    u_max: float = math.inf  # valve current saturation, A (inf: none)
    tau_sv: float = 0.0  # first-order spool lag, s (0: spool follows the current instantly)
    x_stroke: float = 0.1  # mechanical half stroke, m (volumes must stay positive)

    @property
    def k_t(self) -> float:
        """Flow-rate coefficient ``C_d * omega * sqrt(2/rho)``, m^2 / sqrt(kg/m^3) ... (eq. 4)."""
        return self.C_d * self.omega * math.sqrt(2.0 / self.rho)

    @property
    def k_q(self) -> float:
        """Valve flow gain ``k_t * k_sv`` per ampere (flow = k_q * u * sqrt(dp))."""
        return self.k_t * self.k_sv

    def V_p(self, x: float) -> float:
        """Cap-side chamber volume ``V_p0 + A_p x`` (m^3)."""
        return self.V_p0 + self.A_p * x

    def V_r(self, x: float) -> float:
        """Rod-side chamber volume ``V_r0 - A_r x`` (m^3)."""
        return self.V_r0 - self.A_r * x

    def with_(self, **changes: object) -> PlantParams:
        """A copy with some fields changed; unknown names raise ``TypeError`` naming them."""
        known = {f.name for f in fields(self)}
        unknown = sorted(set(changes) - known)
        if unknown:
            raise TypeError(f"unknown plant parameter(s): {', '.join(unknown)}")
        return replace(self, **changes)  # type: ignore[arg-type]


TABLE1 = PlantParams()
