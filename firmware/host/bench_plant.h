/**
 * @file bench_plant.h
 *
 * @brief Host-only helper of the virtual bench (not firmware): the fixed-step RK4 integration of
 *        the nonlinear plant of plant_sim/plant.py (Plant.rhs, Plant.advance with method "rk4"),
 *        operation for operation in the same order, so that every result is the same double
 *        (IEEE 754 binary64, no contraction into fused multiply-adds). The disturbance
 *        profiles of plant_sim/disturbance.py (Zero, Step, Sine, Noise, Sum) are evaluated here
 *        too, as the same doubles (bench_profile_value); other profiles stay in Python, which
 *        passes their values at the stage times (bench_plant_rk4, bench_plant_rhs).
 *        tests/test_plant_c.py shows the profiles, states and rates equal bit for bit.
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

/* bench_profile_t.kind */
#define BENCH_PROFILE_ZERO  0
#define BENCH_PROFILE_STEP  1
#define BENCH_PROFILE_SINE  2
#define BENCH_PROFILE_NOISE 3
#define BENCH_PROFILE_SUM   4

/* results of the profile evaluations */
#define BENCH_PROFILE_OK 0
/* Python's value(t) raises there (Noise: t / hold + 1e-9 is not finite, int() refuses it; Sine:
   its argument is infinite, math.sin refuses it): nothing is written, the caller asks Python */
#define BENCH_PROFILE_DOMAIN 1
/* not a profile of the layout below (see bench_profile_value): nothing is written */
#define BENCH_PROFILE_MALFORMED 2
#define BENCH_PROFILE_MAX_DEPTH 32

/**
 * One node of a disturbance profile (plant_sim/disturbance.py). A profile is an array of nodes
 * in pre-order, node 0 its root: a sum's parts follow it, each part's own parts follow that part,
 * so every index a node names is greater than the node's own.
 */
typedef struct
{
    int32_t kind;       /* BENCH_PROFILE_* */
    uint32_t first;     /* sum: the index of its first part, 0: no parts */
    uint32_t next;      /* the index of the next part of the sum this node is a part of, 0: last */
    uint32_t n_samples; /* noise: the number of samples (>= 1) */
    double amplitude;   /* step, sine */
    double t_on, t_off; /* step: amplitude for t_on <= t < t_off, else 0.0 */
    double freq_hz;     /* sine: amplitude * sin(2 pi freq_hz t + phase) */
    double phase;
    double hold;           /* noise: samples[int(t / hold + 1e-9)], held beyond the last */
    const double *samples; /* noise: n_samples values */
} bench_profile_t;

/** The disturbances of a plant: each a profile (a node array, node 0 its root) or none. */
typedef struct
{
    const bench_profile_t *force; /* F_f in N, or NULL (no force: 0.0 is subtracted, as Plant) */
    uint32_t n_force;             /* nodes of force */
    const bench_profile_t *jerk;  /* the jerk disturbance in m/s^3, or NULL (nothing is added) */
    uint32_t n_jerk;              /* nodes of jerk */
} bench_disturbances_t;

/**
 * @brief  The value at @p t of the profile @p nodes: the double Profile.value(t) of
 *         plant_sim/disturbance.py gives, operation for operation:
 *         zero 0.0; step amplitude if t_on <= t < t_off, else 0.0; sine
 *         amplitude * sin(((2 pi) freq_hz) t + phase) (libm's sin, as math.sin); noise
 *         i = trunc(t / hold + 1e-9), 0.0 if i < 0, samples[i] if i < n_samples, else the last
 *         sample; sum acc = 0.0, acc += each part's value in order.
 * @param[in]  nodes  the profile, @p count nodes in pre-order (see bench_profile_t).
 * @param[in]  count  the number of nodes (>= 1).
 * @param[in]  t      the time, s (any double: NaN and infinities included).
 * @param[out] value  the value; written only on BENCH_PROFILE_OK.
 * @return BENCH_PROFILE_OK; BENCH_PROFILE_DOMAIN where Python raises instead of giving a value
 *         (a noise node's t / hold + 1e-9 is NaN or infinite; a sine node's argument is
 *         infinite); BENCH_PROFILE_MALFORMED for a node array outside the layout (count 0, an
 *         unknown kind, an index not greater than its node's or not below @p count, a noise
 *         node without samples or with a hold not > 0, sums nested deeper than
 *         BENCH_PROFILE_MAX_DEPTH).
 * Scaling and overflow behaviour: binary64 throughout, IEEE overflow to infinity and NaN
 *         propagate as in Python; the noise index is computed in double and converted only
 *         when it lies in [0, n_samples), so no conversion overflows; the recursion into sums is
 *         at most BENCH_PROFILE_MAX_DEPTH deep and every index is checked before it is read.
 */
int32_t bench_profile_value(const bench_profile_t *nodes, uint32_t count, double t, double *value);

/**
 * @brief  @p n RK4 steps of length @p h from state @p s (5 values, updated in place) under the
 *         held command @p u_cmd, as Plant.advance: stage times t_j, t_j + h/2 (twice),
 *         t_j + h, t_(j+1) = t_j + h.
 *         The caller evaluated the disturbance profiles (those bench_profile_t cannot describe).
 * @param[in]  p      the plant's constants.
 * @param[in,out] s   the state, 5 values.
 * @param[in]  u_cmd  the valve command, A.
 * @param[in]  h      the step, s.
 * @param[in]  n      the number of steps (0: nothing changes).
 * @param[in]  force  F_f at the 2n + 1 distinct stage times t_0, t_0 + h/2, t_1, t_1 + h/2, ...,
 *                    t_n, or NULL (no force: 0 is subtracted, as in Python).
 * @param[in]  jerk   the jerk disturbance at the same times, or NULL (none: nothing is added).
 * @param[out] start_rate  the derivative at the start (the first stage), 5 values (n >= 1).
 * Scaling and overflow behaviour: binary64, the operations of Plant.advance and Plant.rhs in
 *         their order; overflow to infinity and NaN propagate as they do in Python.
 */
void bench_plant_rk4(const bench_plant_t *p, double *s, double u_cmd, double h, uint32_t n,
                     const double *force, const double *jerk, double *start_rate);

/**
 * @brief  Plant.rhs: the state derivative at one instant under the held command @p u_cmd, the
 *         disturbances given by the caller.
 * @param[in]  p      the plant's constants.
 * @param[in]  s      state (5 values).
 * @param[in]  u_cmd  the valve command, A.
 * @param[in]  force  F_f at that instant (0.0 without a force, as Python subtracts).
 * @param[in]  jerk   the jerk disturbance at that instant, or NULL (none: nothing is added).
 * @param[out] out    the derivative, 5 values.
 * Scaling and overflow behaviour: binary64, the operations of Plant.rhs in its order.
 */
void bench_plant_rhs(const bench_plant_t *p, const double *s, double u_cmd, double force,
                     const double *jerk, double *out);

/**
 * @brief  Plant.advance (method "rk4") with the disturbances evaluated here: @p n RK4 steps of
 *         length @p h from state @p s and time @p t under the held command @p u_cmd, the
 *         profiles of @p d evaluated at t_j, t_j + h/2 and t_(j+1) = t_j + h (accumulated one
 *         addition per step from *t, as Plant.advance does); as bench_plant_rk4 given their
 *         values.
 * @param[in]     p           the plant's constants.
 * @param[in]     d           the disturbances (bench_disturbances_t).
 * @param[in,out] s           the state, 5 values; written only on BENCH_PROFILE_OK.
 * @param[in,out] t           the time, s: t_0 in, t_n out; written only on BENCH_PROFILE_OK.
 * @param[in]     u_cmd       the valve command, A.
 * @param[in]     h           the step, s.
 * @param[in]     n           the number of steps (0: nothing changes).
 * @param[out]    start_rate  the derivative at the start (the first stage), 5 values; written
 *                            only on BENCH_PROFILE_OK with n >= 1.
 * @return BENCH_PROFILE_OK, or the first non-OK result of bench_profile_value at a stage time:
 *         then nothing is written (the caller evaluates that advance in Python, which raises
 *         where its profiles raise).
 * Scaling and overflow behaviour: binary64, the operations of Plant.advance and Plant.rhs in
 *         their order; a state that overflows to infinity or NaN is returned as Python computes
 *         it (the caller checks the stroke).
 */
int32_t bench_plant_rk4_dist(const bench_plant_t *p, const bench_disturbances_t *d, double *s,
                             double *t, double u_cmd, double h, uint32_t n, double *start_rate);

/**
 * @brief  Plant.rhs at time @p t with the disturbances of @p d evaluated here.
 * @param[in]  p      the plant's constants.
 * @param[in]  d      the disturbances (bench_disturbances_t).
 * @param[in]  t      the time, s.
 * @param[in]  s      state (5 values).
 * @param[in]  u_cmd  the valve command, A.
 * @param[out] out    the derivative, 5 values; written only on BENCH_PROFILE_OK.
 * @return BENCH_PROFILE_OK, or the non-OK result of bench_profile_value at @p t (nothing is
 *         written: the caller evaluates it in Python).
 * Scaling and overflow behaviour: binary64, the operations of Plant.rhs in its order.
 */
int32_t bench_plant_rhs_dist(const bench_plant_t *p, const bench_disturbances_t *d, double t,
                             const double *s, double u_cmd, double *out);

/**
 * The constants of the ECU's nominal third-order model (plant_sim/third_order.py,
 * ThirdOrderModel: the nominal parameters and the four it derives in its constructor, passed
 * as the doubles Python computed).
 */
typedef struct
{
    double Ap, Ar, Vp0, Vr0; /* m^2, m^2, m^3, m^3 */
    double B, mL, Ps, P0;    /* N s/m, kg, Pa, Pa */
    double g, cep;           /* m/s^2; m^3/(s Pa) */
    double bm;               /* beta_e / m_L, Pa/(kg) */
    double cl0;              /* 2 beta_e c_ip / (A_p + A_r) */
    double gq;               /* bm k_q */
    double beta0;            /* -B / m_L, 1/s */
} bench_model_t;

/**
 * @brief  The true disturbance of the jerk channel that the observer has to estimate (the
 *         trace's d_ext, ecu_emulator/bench/common.py true_d_ext): the plant's jerk minus what
 *         eq. 6 of the nominal model predicts, jerk - (alpha_h v + beta_h a + gamma(u) u + d_phy),
 *         with the terms of ThirdOrderModel.terms at (x, P_p, P_r).
 * @param[in] m     the nominal model's constants.
 * @param[in] x     piston position, m.
 * @param[in] v     piston velocity, m/s.
 * @param[in] P_p   piston-side pressure, Pa.
 * @param[in] P_r   rod-side pressure, Pa.
 * @param[in] acc   the plant's acceleration, m/s^2.
 * @param[in] jerk  the plant's jerk, m/s^3.
 * @param[in] u     the valve current acting, A (gamma's branch: u >= 0 or not).
 * @return d_ext, m/s^3.
 * Scaling and overflow behaviour: binary64, the operations of terms and true_d_ext in their
 * order (a negative pressure drop is taken as 0 under its square root, NaN passes through);
 * no overflow handling beyond IEEE 754's (inf, NaN).
 */
double bench_model_d_ext(const bench_model_t *m, double x, double v, double P_p, double P_r,
                         double acc, double jerk, double u);

#ifdef __cplusplus
}
#endif

#endif /* BENCH_PLANT_H */
