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


def rk4_step(x: Vec3, eps: float, b: float, al: float, be: float, g: Vec3, h: float) -> Vec3:
    """One classical RK4 step of length h (s) with eps, b and the terms held.

    The right-hand side (v + l1 eps, a + l2 eps, alpha_h v + beta_h a + b + l3 eps) is written out
    for each stage; the innovation terms l_i eps are the same in all four."""
    x0, v, a = x
    l1e, l2e, l3e = g[0] * eps, g[1] * eps, g[2] * eps
    k1x, k1v, k1a = v + l1e, a + l2e, al * v + be * a + b + l3e
    h2 = 0.5 * h
    v2, a2 = v + h2 * k1v, a + h2 * k1a
    k2x, k2v, k2a = v2 + l1e, a2 + l2e, al * v2 + be * a2 + b + l3e
    v3, a3 = v + h2 * k2v, a + h2 * k2a
    k3x, k3v, k3a = v3 + l1e, a3 + l2e, al * v3 + be * a3 + b + l3e
    v4, a4 = v + h * k3v, a + h * k3a
    k4x, k4v, k4a = v4 + l1e, a4 + l2e, al * v4 + be * a4 + b + l3e
    h6 = h / 6.0
    return (
        x0 + h6 * (k1x + 2.0 * (k2x + k3x) + k4x),
        v + h6 * (k1v + 2.0 * (k2v + k3v) + k4v),
        a + h6 * (k1a + 2.0 * (k2a + k3a) + k4a),
    )
