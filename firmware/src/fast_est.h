/**
 * @file    fast_est.h
 * @brief   The delay compensator's state estimator: position, velocity and acceleration of
 *          eq. 6 with PABESO's disturbance estimate z4 as a known input (fixed-point port of
 *          ecu_emulator/ecu/mil/fast_estimator.py).
 *
 *     x' = v + l1 eps,   v' = a + l2 eps,   a' = alpha_h v + beta_h a + b + z4 + l3 eps,
 *     eps = y - x held over a step (0 on a bridged slot and on prediction sub-steps after
 *     the first period), b = gamma_u u + d_phy averaged over the step (ecu_timing_hb()).
 *
 * Gains placing the three error poles at -p (closed form for the companion structure):
 *     l1 = 3 p + beta_h,  l2 = 3 p^2 + alpha_h + beta_h l1,  l3 = p^3 + beta_h l2 + alpha_h l1.
 *
 * One classical RK4 step of any length h <= 2^-8 s with eps, b, z4 and the terms held (the
 * time update: h = T; the prediction across the horizon H: ceil(H / T) sub-steps of H / n).
 *
 * <b>Scaling and overflow behaviour:</b>
 *   x Q31 m, v Q29 m/s, a Q22 m/s^2 (the formats of PABESO's z1..z3), eps Q31 m, z4 Q20 m/s^3,
 *   h Q39 s, h b Q38 m/s^2 (int64); l1 Q19 1/s (|.| < 4096), l2 Q10 1/s^2 (< 2^21),
 *   l3 Q2 1/s^3 (< 2^29): the generator requires 0 < p <= 600 rad/s, for which (with
 *   alpha_h in [-6.6e4, 0], beta_h in [-64, 0]) all three fit.  The innovation products
 *   eps l_i are exact in int64 (Q50, Q41, Q33), times h rounded once (96-bit product) into
 *   the increment formats Q47, Q45, Q38 (16 fraction bits more than the states); stage
 *   states are rounded to the state formats; the update x += (D1 + 2 D2 + 2 D3 + D4) / 6
 *   is rounded once (one division by 6 2^16).  No error feedback: the error poles at -p
 *   (0.74 per 1 ms step at p = 300) do not integrate roundings.  Every state saturates
 *   (ASEHA_F_OBS_SAT), never wraps.
 */
#ifndef FAST_EST_H
#define FAST_EST_H

#include <stdint.h>

#include "aseha_config.h"
#include "aseha_model.h"

#define FAST_EST_Q_L1 19U /**< l1: Q19 1/s */
#define FAST_EST_Q_L2 10U /**< l2: Q10 1/s^2 */
#define FAST_EST_Q_L3 2U  /**< l3: Q2 1/s^3 */

/** Gains of the estimator for one set of model terms. */
typedef struct
{
    int32_t l1; /**< Q19 1/s */
    int32_t l2; /**< Q10 1/s^2 */
    int32_t l3; /**< Q2 1/s^3 */
} fast_est_gains_t;

/** Estimator instance (caller-owned). */
typedef struct
{
    const aseha_timing_cfg_t *cfg;
    int32_t x[3];       /**< Q31 m, Q29 m/s, Q22 m/s^2 */
    fast_est_gains_t g; /**< gains of the terms last given to fast_est_set_terms() */
    uint32_t flags;     /**< ASEHA_F_OBS_SAT if a state saturated (sticky until reset) */
} fast_est_t;

/**
 * @brief  Bind the estimator to the timing configuration and reset it to 0.
 * @param[out] f    instance (caller-owned).
 * @param[in]  cfg  timing configuration (fe_3p, fe_3p2, fe_p3; kept by reference).
 *
 * <b>Scaling and overflow behaviour:</b> none (no arithmetic).
 */
void fast_est_init(fast_est_t *f, const aseha_timing_cfg_t *cfg);

/**
 * @brief  Restart from a state.
 * @param[in,out] f   instance.
 * @param[in]     x0  Q31 m, Q29 m/s, Q22 m/s^2.
 *
 * <b>Scaling and overflow behaviour:</b> none; gains cleared, flags cleared.
 */
void fast_est_reset(fast_est_t *f, const int32_t x0[3]);

/**
 * @brief  Gains l1, l2, l3 for the model terms (poles at -p).
 * @param[in]  cfg  timing configuration (3p Q19, 3p^2 Q10, p^3 Q2).
 * @param[in]  t    model terms (alpha_h Q15, beta_h Q25).
 * @param[out] g    gains (Q19, Q10, Q2).
 *
 * <b>Scaling and overflow behaviour:</b> each term rounded once to the gain's format (ties
 * up), the sum saturated to int32; l2 uses the rounded l1, l3 the rounded l1 and l2.
 */
void fast_est_gains(const aseha_timing_cfg_t *cfg, const aseha_terms_t *t, fast_est_gains_t *g);

/**
 * @brief  One RK4 step of length h with eps, h b, z4 and the terms held.
 * @param[in]     g       gains (fast_est_gains()).
 * @param[in]     t       model terms (alpha_h Q15, beta_h Q25).
 * @param[in]     x       state at the start: Q31 m, Q29 m/s, Q22 m/s^2.
 * @param[in]     eps     Q31 m   innovation y - x (0: none).
 * @param[in]     hb_q38  Q38 m/s^2  h b over the step (ecu_timing_hb()), |.| < 2^56.
 * @param[in]     z4_q20  Q20 m/s^3  disturbance estimate (held).
 * @param[in]     h_q39   Q39 s   step length, 0 < h < 2^-8 s.
 * @param[out]    xo      state at the end (may alias x).
 * @param[in,out] flags   ASEHA_F_OBS_SAT ORed in when a state saturates.
 *
 * <b>Scaling and overflow behaviour:</b> as the file comment; every partial sum < 2^62.
 */
void fast_est_rk4(const fast_est_gains_t *g, const aseha_terms_t *t, const int32_t x[3],
                  int32_t eps, int64_t hb_q38, int32_t z4_q20, int32_t h_q39, int32_t xo[3],
                  uint32_t *flags);

/**
 * @brief  Store the gains of new model terms (on every sample).
 * @param[in,out] f  instance.
 * @param[in]     t  model terms of the sample.
 *
 * <b>Scaling and overflow behaviour:</b> as fast_est_gains().
 */
void fast_est_set_terms(fast_est_t *f, const aseha_terms_t *t);

/**
 * @brief  Advance the estimator's own state by one step (the time update, h = T).
 * @param[in,out] f       instance (its gains: fast_est_set_terms()).
 * @param[in]     t       model terms the gains were computed from.
 * @param[in]     eps     Q31 m   innovation of the step's start slot (0: none).
 * @param[in]     hb_q38  Q38 m/s^2  h b over the step.
 * @param[in]     z4_q20  Q20 m/s^3  PABESO's z4 at the step's start.
 * @param[in]     h_q39   Q39 s   step length.
 *
 * <b>Scaling and overflow behaviour:</b> as fast_est_rk4().
 */
void fast_est_step(fast_est_t *f, const aseha_terms_t *t, int32_t eps, int64_t hb_q38,
                   int32_t z4_q20, int32_t h_q39);

#endif /* FAST_EST_H */
