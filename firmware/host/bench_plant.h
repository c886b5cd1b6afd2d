/**
 * @file bench_plant.h
 *
 * @brief Host-only helper of the virtual bench (not firmware): the fixed-step RK4 integration of
 *        the nonlinear plant of plant_sim/plant.py (Plant.rhs, Plant.advance with method "rk4"),
 *        operation for operation in the same order, so that every result is the same double
 *        (IEEE 754 binary64, no contraction into fused multiply-adds). The disturbance
 *        profiles stay in Python: the caller evaluates them at the stage times and passes the
 *        values. tests/test_plant_c.py shows the states equal bit for bit.
 */

#ifndef BENCH_PLANT_H
#define BENCH_PLANT_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/** The constants of Plant's hot path (plant_sim/plant.py, Plant.__init__). */
typedef struct
{
    double tau, umax, kq, Ps, P0, Ap, Ar, cip, cep, be, B, mg, inv_m, Vp0, Vr0;
    double c_li;      /* 2 c_ip / (A_p + A_r) */
    double jerk_flow; /* m_L / A_p */
    int32_t remark2;  /* 1: Remark 2's leakage form, 0: the physical one */
} bench_plant_t;

/**
 * @brief  @p n RK4 steps of length @p h from state @p s (5 values, updated in place) under the
 *         held command @p u_cmd, as Plant.advance: stage times t_j, t_j + h/2 (twice),
 *         t_j + h, t_(j+1) = t_j + h.
 * @param[in]  force  F_f at the 2n + 1 distinct stage times t_0, t_0 + h/2, t_1, t_1 + h/2, ...,
 *                    t_n, or NULL (no force: 0 is subtracted, as in Python).
 * @param[in]  jerk   the jerk disturbance at the same times, or NULL (none: nothing is added).
 * @param[out] start_rate  the derivative at the start (the first stage), 5 values.
 */
void bench_plant_rk4(const bench_plant_t *p, double *s, double u_cmd, double h, uint32_t n,
                     const double *force, const double *jerk, double *start_rate);

/**
 * @brief  Plant.rhs: the state derivative at one instant under the held command @p u_cmd.
 * @param[in]  s      state (5 values).
 * @param[in]  force  F_f at that instant (0.0 without a force, as Python subtracts).
 * @param[in]  jerk   the jerk disturbance at that instant, or NULL (none: nothing is added).
 * @param[out] out    the derivative, 5 values.
 * Scaling and overflow behaviour: binary64, the operations of Plant.rhs in its order.
 */
void bench_plant_rhs(const bench_plant_t *p, const double *s, double u_cmd, double force,
                     const double *jerk, double *out);

#ifdef __cplusplus
}
#endif

#endif /* BENCH_PLANT_H */
