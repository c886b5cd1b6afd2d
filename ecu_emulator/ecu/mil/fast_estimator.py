"""The delay compensator's state estimator: position, velocity and acceleration of eq. 6 with the
ESO's disturbance estimate z4 as a known input (float reference of the firmware's ``fast_est``).

    x' = v + l1 eps,   v' = a + l2 eps,   a' = alpha_h v + beta_h a + b + z4 + l3 eps,
    eps = y - x (held over a step, like the ESO's innovation), b = gamma_u u + d_phy.

The gains put the three error poles at -p from the current model terms (closed form for the
companion structure: det(sI - A + L C) = (s + p)^3):

    l1 = 3 p + beta_h,   l2 = 3 p^2 + alpha_h + beta_h l1,   l3 = p^3 + beta_h l2 + alpha_h l1.

Why a second estimator: the paper's binomial-gain ESO keeps the lightly damped hydraulic mode in
its error dynamics (alpha_h sits inside A_h), so its velocity and acceleration estimates carry a
130-180 rad/s error. Fed through a prediction of several milliseconds, that error reaches the
position loop and the loop oscillates; with the true state at the sample the same prediction
holds (docs/delay-compensation.md gives the measurements). The ESO keeps its role: the
disturbance estimate z4, its bandwidth law, and the controller's innovation terms.
"""

from __future__ import annotations

Vec3 = tuple[float, float, float]


def gains(alpha: float, beta: float, p: float) -> Vec3:
    l1 = 3.0 * p + beta
    l2 = 3.0 * p * p + alpha + beta * l1
    l3 = p * p * p + beta * l2 + alpha * l1
    return l1, l2, l3


def _rhs(v: float, a: float, eps: float, b: float, al: float, be: float, g: Vec3) -> Vec3:
    return v + g[0] * eps, a + g[1] * eps, al * v + be * a + b + g[2] * eps


def rk4_step(x: Vec3, eps: float, b: float, al: float, be: float, g: Vec3, h: float) -> Vec3:
    """One classical RK4 step of length h (s) with eps, b and the terms held."""
    _, v, a = x
    k1 = _rhs(v, a, eps, b, al, be, g)
    h2 = 0.5 * h
    k2 = _rhs(v + h2 * k1[1], a + h2 * k1[2], eps, b, al, be, g)
    k3 = _rhs(v + h2 * k2[1], a + h2 * k2[2], eps, b, al, be, g)
    k4 = _rhs(v + h * k3[1], a + h * k3[2], eps, b, al, be, g)
    h6 = h / 6.0
    return (
        x[0] + h6 * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0]),
        x[1] + h6 * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1]),
        x[2] + h6 * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2]),
    )
