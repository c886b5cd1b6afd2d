"""Command filters, compensators and the control laws (eqs. 12-27, CNISMC)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ecu_emulator.config import DEFAULT, ControllerParams
from ecu_emulator.ecu.filters import CommandFilter, Compensator
from ecu_emulator.ecu.mil.controllers import (
    CNISMC,
    DBLFCFBC,
    ControlInput,
    Reference,
    make_controller,
)
from ecu_emulator.ecu.mil.observers import Estimate, gains
from plant_sim.params import PlantParams
from plant_sim.sensors import Measurement
from plant_sim.third_order import ThirdOrderModel

CP = DEFAULT.controller
T = 1e-3
TERMS = ThirdOrderModel(PlantParams()).terms(0.0, 2.82e6, 0.85e6)


def _ode_reference(rhs, x0: list[float], n: int, u_of_t) -> np.ndarray:  # type: ignore[no-untyped-def]
    """Independent reference: integrate each period with solve_ivp at tight tolerance."""
    out = [list(x0)]
    x = list(x0)
    for k in range(n):
        sol = solve_ivp(lambda t, y, k=k: rhs(y, u_of_t(t, k)), (k * T, (k + 1) * T), x, rtol=1e-12, atol=1e-14)
        x = list(sol.y[:, -1])
        out.append(x)
    return np.array(out)


@pytest.mark.parametrize("disc", ["zoh", "pfoh"])
def test_command_filter_is_exact_for_its_input_hold(disc: str) -> None:
    """ZOH is exact for a staircase input; the predictive FOH is exact for a ramp input."""
    wn, zeta, n = 1000.0, 0.7, 30
    f = CommandFilter(zeta, wn, T, disc)  # type: ignore[arg-type]
    slope = 2.0  # per second
    if disc == "zoh":
        samples = [0.0 if k < 3 else 1.0 for k in range(n)]

        def u_of_t(t: float, k: int) -> float:
            return samples[k]
    else:
        samples = [slope * k * T for k in range(n)]

        def u_of_t(t: float, k: int) -> float:
            return slope * t

    f.start(samples[0])
    if disc == "pfoh":
        f.update_prev(samples[0] - slope * T)  # the ramp extends into the past
    got = [(f.x1, f.x2)]
    for a in samples:
        f.update(a)
        got.append((f.x1, f.x2))

    def rhs(y: list[float], u: float) -> list[float]:
        return [y[1], -2 * zeta * wn * y[1] - wn * wn * (y[0] - u)]

    ref = _ode_reference(rhs, [samples[0], 0.0], n, u_of_t)
    assert np.allclose(np.array(got), ref, rtol=1e-8, atol=1e-10)


def test_compensator_exact_discretization() -> None:
    rho, n = 10.0, 50
    for disc in ("zoh", "pfoh"):
        c = Compensator(rho, T, disc)  # type: ignore[arg-type]
        if disc == "zoh":
            samples = [1.0] * n

            def u_of_t(t: float, k: int) -> float:
                return 1.0
        else:
            samples = [0.5 * k for k in range(n)]
            c.update_prev(-0.5)

            def u_of_t(t: float, k: int) -> float:
                return 0.5 * t / T

        got = [c.v]
        for a in samples:
            c.update(a)
            got.append(c.v)
        ref = _ode_reference(lambda y, u: [-rho * y[0] + u], [0.0], n, u_of_t)[:, 0]
        assert np.allclose(got, ref, rtol=1e-9, atol=1e-12)


def _est(z: tuple[float, float, float, float], e1: float = 0.0, w: float = 15.0) -> Estimate:
    return Estimate(z, e1, w, w, gains((4.0, 6.0, 4.0, 1.0), w), 2.8e6)


def _ci(xi1: float, t: float = 1.0, z4: float = 0.0) -> ControlInput:
    ref = Reference(0.01, 0.1, 0.0, -0.5)
    return ControlInput(t, ref, Measurement(0.01 + xi1, 2.82e6, 0.85e6), TERMS, _est((0.01 + xi1, 0.1, 0.0, z4)))


def test_adaptive_boundary_eq12() -> None:
    c = DBLFCFBC(CP, T)
    k, kd = c.boundary(0.3, -40.0, 2.0)
    decay = CP.k0 * math.exp(-CP.lambda_c * 0.3)
    assert k == pytest.approx(decay + CP.mu_c * 40.0 + CP.k_inf)
    assert kd == pytest.approx(-CP.lambda_c * decay - CP.mu_c * 2.0)
    assert c.boundary(100.0, 0.0, 0.0)[0] == pytest.approx(CP.k_inf)  # k(t) >= k_inf
    f = make_controller("FBLF", CP, T)
    assert isinstance(f, DBLFCFBC) and f.boundary(0.0, 1e3, 1e3) == (CP.k_fixed, 0.0)


def test_first_step_satisfies_eq27_with_the_filter_start() -> None:
    """At the first tick the filters start on their inputs (Lemma 1), so xi3 = z3 - alpha2 and
    u = (-K3 xi3 - alpha_h z2 - beta_h z3 - d_phy - z4 + 0 + v2' - xi2 - l3 w^3 e1)/gamma_u."""
    c = DBLFCFBC(CP, T)
    xi1 = 2e-4
    ci = _ci(xi1)
    out = c.step(ci)
    k, kd = c.boundary(ci.t, 0.0, 0.0)
    theta = math.pi * xi1**2 / (2 * k**2)
    Xi = math.pi / (2 * k**2 * math.cos(theta) ** 2)
    alpha1 = ci.ref.v - CP.K1 * xi1 / Xi + xi1 * kd / k
    z2, z3 = ci.est.z[1], ci.est.z[2]
    xi2 = z2 - alpha1
    alpha2 = -Xi * xi1 - CP.K2 * xi2
    xi3 = z3 - alpha2
    num = -CP.K3 * xi3 - TERMS.alpha_h * z2 - TERMS.beta_h * z3 - TERMS.d_phy - xi2
    assert out.u == pytest.approx(num / TERMS.gamma(num), rel=1e-12)
    assert out.k == pytest.approx(k) and out.xi1 == pytest.approx(xi1)


def test_ablf_drops_only_dphy() -> None:
    a = make_controller("ABLF", CP, T).step(_ci(1e-4))
    d = make_controller("DBLF-CFBC", CP, T).step(_ci(1e-4))
    assert a.u_raw * TERMS.gamma(a.u_raw) - d.u_raw * TERMS.gamma(d.u_raw) == pytest.approx(TERMS.d_phy, rel=1e-9)


def test_barrier_guard_clamps_and_stays_finite() -> None:
    c = DBLFCFBC(dataclasses.replace(CP, u_max=1.0), T)
    out = c.step(_ci(0.5))  # far beyond k
    assert out.barrier_clamped and math.isfinite(out.u)
    ok = DBLFCFBC(CP, T).step(_ci(1e-4))
    assert not ok.barrier_clamped


def test_current_saturation_flagged() -> None:
    out = DBLFCFBC(dataclasses.replace(CP, u_max=1e-4), T).step(_ci(5e-3))
    assert out.saturated and abs(out.u) == pytest.approx(1e-4)


def test_cnismc_surface_poles_are_hurwitz() -> None:
    cp = ControllerParams()
    lin = cp.smc_k2 * cp.smc_beta ** (cp.smc_alpha - 1.0)
    poles = np.roots([1.0, cp.c1 + cp.c2, cp.c1 * cp.c2, lin])
    assert np.all(poles.real < 0)
    c = CNISMC(cp, T)
    assert math.isfinite(c.step(_ci(1e-4)).u)


def test_unknown_controller() -> None:
    with pytest.raises(ValueError, match="unknown controller"):
        make_controller("PID", CP, T)
