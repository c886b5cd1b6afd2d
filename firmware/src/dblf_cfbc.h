/**
 * @file    dblf_cfbc.h
 * @brief   Disturbance-adaptive barrier-Lyapunov command-filtered backstepping (eqs. 11-27);
 *          FBLF (static k) and ABLF (no d_phy) as configuration flags.
 *
 * Exactly the discrete algorithm of ecu_emulator/reference/controllers.py (DBLFCFBC.step):
 *   k      = k0 exp(-lambda_c t) + mu_c |z4| + k_inf,  k' = -lambda_c k0 exp(-lambda_c t)
 *            + mu_c sign(z4) l4 w^4 e1                                           (eq. 12)
 *   theta  = pi xi1^2 / (2 k^2) clamped at theta_max,  Xi = pi / (2 k^2 cos^2 theta)
 *   alpha1 = x_d' - K1 xi1 (2 k^2 / pi) cos^2 theta + xi1 k' / k                 (eq. 14)
 *   xi2    = z2 - alpha1f - v1
 *   alpha2 = alpha1f' - rho1 v1 + (alpha1f - alpha1) - Xi xi1 - l2 w^2 e1 - K2 xi2 (eq. 21)
 *   xi3    = z3 - alpha2f - v2,  v2' = -rho2 v2 + (alpha2f - alpha2)
 *   u      = (-K3 xi3 - alpha_h z2 - beta_h z3 - d_phy - z4 + alpha2f' + v2' - xi2
 *             - l3 w^3 e1) / gamma_u(sign of the numerator)                      (eq. 27)
 * then the compensators and command filters advance one period (predictive first-order
 * hold, coefficients from reference/filters.py in the configuration).
 *
 * With a prediction horizon h > 0 (dblf_in_t.h) the barrier is taken at t + h,
 * k0 exp(-lambda_c t) (1 - lambda_c h) (first order, as the reference's boundary()).
 * exp(-lambda_c t) is a per-tick multiplicative decay E <- E (1 + (e^(-lambda_c T) - 1))
 * (remainder carried); a tick that does not follow the previous one re-synchronises E with
 * fx_exp_neg_q30(lambda_c T tick) and sets ASEHA_F_TICK_GAP.  The divisions are 1/k,
 * 1/cos^2 theta and 1/gamma_u (and 1/V_p, 1/V_r in the model); cos^2 is one lean
 * polynomial (fx_cos2_q30).
 *
 * <b>Scaling and overflow behaviour</b> (derivations: firmware/README.md):
 *   positions Q31 m (xi1, k, k0 exp, mu|z4|), velocities Q29 m/s (alpha1, chi1 of filter 1,
 *   v1, xi2, k'), accelerations Q22 m/s^2 (alpha2, chi1 of filter 2, chi2 of filter 1, v2,
 *   xi3, Xi xi1), jerks Q16 m/s^3 (chi2 of filter 2),
 *   1/k Q20 1/m, theta Q29 rad, cos^2 Q30, 1/cos^2 Q23, Xi = (pi/2) (1/k)^2 sec^2 Q43
 *   (int64), the numerator of eq. 27 Q36 m/s^3 (int64), gamma_u Q38 (m/s^3)/nA, u in nA
 *   (Q0).  Sums are formed in int64 and rounded once; every stored signal saturates to its format
 * (ASEHA_F_CTL_SAT), never wraps; u is clamped at u_max (ASEHA_F_U_SAT); gamma_u <= 0 gives u = 0
 * (ASEHA_F_GAMMA_ZERO).
 */
#ifndef DBLF_CFBC_H
#define DBLF_CFBC_H

#include <stdint.h>

#include "aseha_config.h"
#include "aseha_model.h"
#include "pabeso.h"

/** Reference and measurement at one tick. */
typedef struct
{
    uint32_t tick; /**< sample index k, t = k T */
    int32_t x;     /**< Q31 m     measured x_L (range-checked) */
    int32_t x_d;   /**< Q31 m     reference */
    int32_t v_d;   /**< Q29 m/s   reference velocity */
    int32_t h;     /**< Q36 s     prediction horizon (0: none), < 2^-5 s: the barrier's
                        exp(-lambda_c (t + h)) is taken as E (1 - lambda_c h) */
} dblf_in_t;

/** Command filter state. */
typedef struct
{
    int32_t x1;     /**< chi1: Q29 m/s (filter 1), Q22 m/s^2 (filter 2) */
    int32_t x2;     /**< chi2 = chi1': Q22 m/s^2 (filter 1), Q16 m/s^3 (filter 2) */
    int32_t u_prev; /**< previous input sample, format of chi1 */
    int32_t r1;     /**< rounding remainders of chi1 (Q of chi1 + 28) and chi2 */
    int32_t r2;
    uint32_t started;
} dblf_filt_t;

/** Compensator state. */
typedef struct
{
    int32_t v;       /**< Q29 (v1) or Q22 (v2) */
    int32_t in_prev; /**< previous input, same Q */
    int32_t r;       /**< rounding remainder, Q + 31 */
    uint32_t started;
} dblf_comp_t;

/** Controller instance (caller-owned). */
typedef struct
{
    const aseha_ctl_cfg_t *cfg;
    dblf_filt_t f1;
    dblf_filt_t f2;
    dblf_comp_t c1;
    dblf_comp_t c2;
    int32_t E;  /**< Q30  exp(-lambda_c t_k) */
    int32_t Er; /**< rounding remainder of E, Q61 (|Er| <= 2^30) */
    int32_t k0; /**< Q31 m  k0 of eq. 12 (cfg->k0; max(k0, 2 |xi1|) after a barrier restart) */
    uint32_t t0_tick; /**< slot where the decay of eq. 12 starts (0; the restart's slot) */
    uint32_t last_tick;
    uint32_t have_tick; /**< 0 until the first step (then E is synchronised to the tick) */
} dblf_cfbc_t;

/** Outputs and internal signals of one tick. */
typedef struct
{
    int32_t u_nA;     /**< Q0 nA    applied command (after the current limit) */
    int32_t u_raw_nA; /**< Q0 nA    before the limit (saturated to int32) */
    int32_t gamma;    /**< Q38 (m/s^3)/nA  gamma_u of sign(num) */
    int32_t k;        /**< Q31 m    barrier */
    int32_t k_dot;    /**< Q29 m/s  */
    int32_t xi1;      /**< Q31 m    x_L - x_d */
    int32_t theta;    /**< Q29 rad  after the clamp */
    int32_t c2;       /**< Q30      cos^2 theta */
    int32_t xi_xi1;   /**< Q22 m/s^2  Xi xi1 */
    int32_t alpha1;   /**< Q29 m/s  */
    int32_t alpha1f;  /**< Q29 m/s  */
    int32_t alpha2;   /**< Q22 m/s^2 */
    int32_t alpha1fd; /**< Q22 m/s^2 alpha1f' */
    int32_t alpha2f;  /**< Q22 m/s^2 */
    int32_t alpha2fd; /**< Q16 m/s^3 alpha2f' */
    int32_t xi2;      /**< Q29 m/s  */
    int32_t xi3;      /**< Q22 m/s^2 */
    int32_t v1;       /**< Q29      */
    int32_t v2;       /**< Q22      */
    int64_t num;      /**< Q36 m/s^3 numerator of eq. 27 */
    uint32_t flags;   /**< ASEHA_F_* */
} dblf_out_t;

/**
 * @brief  Bind the controller to its configuration and reset it.
 * @param[out] c    instance (caller-owned).
 * @param[in]  cfg  controller configuration (kept by reference; must outlive c).
 *
 * <b>Scaling and overflow behaviour:</b> none (no arithmetic).
 */
void dblf_cfbc_init(dblf_cfbc_t *c, const aseha_ctl_cfg_t *cfg);

/**
 * @brief  Restart the command filters and compensators (as the reference's reset()).
 * @param[in,out] c  instance.
 *
 * <b>Scaling and overflow behaviour:</b> none.  The time base is the tick, so E =
 * exp(-lambda_c t) is re-synchronised at the next step.
 */
void dblf_cfbc_reset(dblf_cfbc_t *c);

/**
 * @brief  Restart eq. 12 around the current error (after FAULT): k0 = max(cfg k0, 2 |xi1|),
 *         the decay exp(-lambda_c (t - t0)) restarted at this slot (t0 = tick T), so that
 *         theta <= pi/8 at the restart.
 * @param[in,out] c          instance (call after dblf_cfbc_reset() for a full restart).
 * @param[in]     tick       the slot of the restart.
 * @param[in]     xi1_abs    Q31 m  |xi1| at the restart (>= 0).
 *
 * <b>Scaling and overflow behaviour:</b> 2 |xi1| saturates to Q31; E = 1 exactly at the
 * restart's slot (re-synchronised at the next step, without ASEHA_F_TICK_GAP).
 */
void dblf_cfbc_restart_barrier(dblf_cfbc_t *c, uint32_t tick, int32_t xi1_abs);

/**
 * @brief  One control tick (eqs. 12-27), then the filters and compensators advance.
 * @param[in,out] c    instance.
 * @param[in]     in   tick, x_L, x_d (Q31 m), x_d' (Q29 m/s).
 * @param[in]     est  observer estimate of this tick (pabeso_estimate()).
 * @param[in,out] m    model instance: the gamma of sign(num) is computed here.
 * @param[in,out] t    model terms of this tick from aseha_model_base(); its gamma is set.
 * @param[out]    out  command u (nA) and every internal signal (formats of dblf_out_t),
 *                     the values before the filters advance; out->flags ASEHA_F_*.
 *
 * <b>Scaling and overflow behaviour:</b> as the file comment: sums in int64 rounded once,
 * every stored signal saturates (ASEHA_F_CTL_SAT), u limited at u_max (ASEHA_F_U_SAT),
 * gamma_u <= 0 gives u = 0 (ASEHA_F_GAMMA_ZERO), k clamped at k_min (ASEHA_F_K_MIN),
 * theta at theta_max (ASEHA_F_BARRIER).
 */
void dblf_cfbc_step(dblf_cfbc_t *c, const dblf_in_t *in, const pabeso_est_t *est, aseha_model_t *m,
                    aseha_terms_t *t, dblf_out_t *out);

#endif /* DBLF_CFBC_H */
