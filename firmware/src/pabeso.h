/**
 * @file    pabeso.h
 * @brief   Extended state observer of eq. 10 with the PABESO bandwidth law (eqs. 7-9);
 *          SESO and VBESO laws as configuration (aseha_obs_cfg_t.law).
 *
 * Exactly the discrete algorithm of ecu_emulator/reference/observers.py (_ESO, PABESO, SESO,
 * VBESO): at tick k, pabeso_estimate() forms the innovation e1 = x_L - z1, the bandwidth w_k
 * and the gain products l_i w^i e1 from the estimate z_k; the controller runs; then
 * pabeso_propagate() advances z by ONE classical RK4 step of
 *     z1' = z2 + l1 w e1,  z2' = z3 + l2 w^2 e1,
 *     z3' = alpha_h z2 + beta_h z3 + z4 + gamma_u(u) u + d_phy + l3 w^3 e1,  z4' = l4 w^4 e1
 * with e1, u, the model terms and w held over the period.
 *
 * PABESO (eq. 7): w_d = w_min inside |P_L - P_nom| < delta_P, else
 * w_min + (w_max - w_min) tanh(eta (|P_L - P_nom| - delta_P) / P_max); eq. 8 discretized
 * exactly: s+ = a s + (1 - a)(1 - K_f) w_d, w = clip(s + K_f w_d, w_min, w_max),
 * s0 = (1 - K_f) w_d(0).
 *
 * <b>Scaling and overflow behaviour</b> (derivations: firmware/README.md):
 *   z1 Q31 m (+-1), z2 Q29 m/s (+-4), z3 Q22 m/s^2 (+-512), z4 Q20 m/s^3 (+-2048),
 *   e1 Q31 m, w, w_d Q23 rad/s, P_L Q4 Pa.
 *   Gains (recomputed only when w changes, from exact 64/96-bit powers of w): G_i = l_i w^i and
 *   T G_i as int32 in Q formats chosen per configuration by the generator so that the
 *   largest value (at w_max) uses 30 bits (default: G Q22/Q16/Q12/Q8, T G Q32/Q26/Q22/Q18;
 *   relative precision at w_min = 15 rad/s better than 4e-8).  Gain products: exact
 *   32 x 32 -> 64-bit products, rounded once: l2 w^2 e1 Q22 m/s^2, l3 w^3 e1 Q20 m/s^3,
 *   l4 w^4 e1 Q16 m/s^4 (controller, saturated) and T l_i w^i e1 in the RK4 increment
 *   formats (observer).
 *   RK4: the stage increments T f_i are int64 with 16 fraction bits more than the state
 *   (Q47, Q45, Q38, Q36); the stage states are rounded to the state formats; the final
 *   update z_i += (D1 + 2 D2 + 2 D3 + D4)/6 carries its rounding remainder to the next step
 *   (error feedback), so the states accumulate the exact sum of the increments: without it
 *   the slow observer mode (pole 0.99995 at w = 15) would integrate 0.5 LSB per step up to
 *   ~2e4 LSB.  Every state and signal saturates (ASEHA_F_OBS_SAT), never wraps.
 */
#ifndef PABESO_H
#define PABESO_H

#include <stdint.h>

#include "aseha_config.h"
#include "aseha_model.h"

/* ---------------------------------------------------------------------------------------
 * Fixed formats of the observer (read by ecu_emulator/fw_config.py, which chooses the
 * per-configuration formats q_w, q_g, q_hg so that every shift formed from these lies in
 * [1, 62]; each value is a Q format, i.e. a number of fraction bits)
 * ------------------------------------------------------------------------------------- */

#define PABESO_Q_W  23U /**< w, w_d, w_min, w_max: Q23 rad/s */
#define PABESO_Q_L  28U /**< l_i (aseha_obs_cfg_t.l): Q28 */
#define PABESO_Q_H  39U /**< T (aseha_obs_cfg_t.h): Q39 s */
#define PABESO_Q_E1 31U /**< e1 = x_L - z1: Q31 m */

#define PABESO_Q_Z1 31U /**< z1: Q31 m */
#define PABESO_Q_Z2 29U /**< z2: Q29 m/s */
#define PABESO_Q_Z3 22U /**< z3: Q22 m/s^2 */
#define PABESO_Q_Z4 20U /**< z4: Q20 m/s^3 */

/** Extra fraction bits of the RK4 increments (and remainders) over the state formats. */
#define PABESO_XB     16U
#define PABESO_Q_INC1 (PABESO_Q_Z1 + PABESO_XB) /**< T z1' increments: Q47 m */
#define PABESO_Q_INC2 (PABESO_Q_Z2 + PABESO_XB) /**< T z2' increments: Q45 m/s */
#define PABESO_Q_INC3 (PABESO_Q_Z3 + PABESO_XB) /**< T z3' increments: Q38 m/s^2 */
#define PABESO_Q_INC4 (PABESO_Q_Z4 + PABESO_XB) /**< T z4' increments: Q36 m/s^3 */

#define PABESO_Q_GE2 22U /**< l2 w^2 e1: Q22 m/s^2 */
#define PABESO_Q_GE3 20U /**< l3 w^3 e1: Q20 m/s^3 */
#define PABESO_Q_GE4 16U /**< l4 w^4 e1: Q16 m/s^4 */

/** Estimate at one tick (what the controller uses). */
typedef struct
{
    int32_t z[4];   /**< Q31 m, Q29 m/s, Q22 m/s^2, Q20 m/s^3: z_k before propagation */
    int32_t e1;     /**< Q31 m     x_L - z1 */
    int32_t w;      /**< Q23 rad/s bandwidth used this period */
    int32_t w_d;    /**< Q23 rad/s desired (unsmoothed) bandwidth */
    int32_t P_L;    /**< Q4 Pa     P_p - P_r A_r / A_p */
    int32_t ge2;    /**< Q22 m/s^2  l2 w^2 e1 (saturated, ASEHA_F_OBS_SAT) */
    int32_t ge3;    /**< Q20 m/s^3  l3 w^3 e1 (saturated) */
    int32_t ge4;    /**< Q16 m/s^4  l4 w^4 e1 = z4' (saturated) */
    uint32_t flags; /**< ASEHA_F_OBS_SAT if anything saturated */
} pabeso_est_t;

/** Observer instance (caller-owned). */
typedef struct
{
    const aseha_obs_cfg_t *cfg;
    int32_t z[4];       /**< Q31 m, Q29 m/s, Q22 m/s^2, Q20 m/s^3 */
    int32_t zr[4];      /**< rounding remainders of z, Q47, Q45, Q38, Q36 (|zr| <= 2^15) */
    int32_t s;          /**< Q23 rad/s  PABESO filter state s = w_opt - K_f w_d */
    int32_t sr;         /**< remainder of s, Q54 (|sr| <= 2^30) */
    uint32_t s_started; /**< 0 until the first estimate (s0 = (1 - K_f) w_d) */
    uint32_t held;      /**< 1 between estimate and propagate */
    int32_t w;          /**< Q23 rad/s  held bandwidth */
    int32_t e1;         /**< Q31 m      held innovation (0 after pabeso_bridge()) */
    int32_t w_d;        /**< Q23 rad/s  desired bandwidth of the last estimate */
    int32_t P_L;        /**< Q4 Pa      load pressure of the last estimate */
    /* gains of the last bandwidth (recomputed only when w changes) */
    int32_t g_w;    /**< Q23 rad/s  bandwidth of G, HG (0: none yet) */
    int32_t G[4];   /**< l_i w^i in Q(cfg->q_g[i]) (default Q22 1/s, Q16, Q12, Q8) */
    int32_t HG[4];  /**< T l_i w^i in Q(cfg->q_hg[i]) (default Q32, Q26, Q22, Q18) */
    uint32_t flags; /**< saturation flags of the current tick */
} pabeso_t;

/**
 * @brief  Bind the observer to its configuration and reset it (z0 = 0).
 * @param[out] o    instance (caller-owned).
 * @param[in]  cfg  observer configuration (kept by reference; must outlive o).
 *
 * <b>Scaling and overflow behaviour:</b> none (no arithmetic).
 */
void pabeso_init(pabeso_t *o, const aseha_obs_cfg_t *cfg);

/**
 * @brief  Restart from an estimate; restarts the bandwidth filter.
 * @param[in,out] o   instance.
 * @param[in]     z0  estimate in the state formats (Q31 m, Q29 m/s, Q22 m/s^2, Q20 m/s^3).
 *
 * <b>Scaling and overflow behaviour:</b> none; remainders cleared.
 */
void pabeso_reset(pabeso_t *o, const int32_t z0[4]);

/**
 * @brief  Bandwidth law and innovation of this tick; holds e1 and w for pabeso_propagate().
 * @param[in,out] o       instance (gains recomputed when w changes).
 * @param[in]     x_q31   measured x_L, Q31 m.
 * @param[in]     p_p_pa  P_p, Q0 Pa.
 * @param[in]     p_r_pa  P_r, Q0 Pa.
 * @param[out]    est     z_k, e1, w, w_d, P_L and the gain products (formats of pabeso_est_t).
 *
 * <b>Scaling and overflow behaviour:</b> e1, P_L and the gain products saturate to their
 * formats (ASEHA_F_OBS_SAT in est->flags); w is clamped to [w_min, w_max].
 */
void pabeso_estimate(pabeso_t *o, int32_t x_q31, int32_t p_p_pa, int32_t p_r_pa, pabeso_est_t *est);

/**
 * @brief  One RK4 step of eq. 10 with e1, u, the model terms and w held over the period.
 * @param[in,out] o          instance (after pabeso_estimate() of this tick).
 * @param[in]     t          model terms of this tick (alpha_h Q15, beta_h Q25, d_phy Q20).
 * @param[in]     gamma_q38  gamma_u of sign(u), Q38 (m/s^3)/nA.
 * @param[in]     u_nA       applied command, Q0 nA.
 *
 * <b>Scaling and overflow behaviour:</b> stage increments in Q(state + PABESO_XB), stage
 * states rounded to the state formats, the final update with error feedback (file
 * comment); every state saturates (ASEHA_F_OBS_SAT in o->flags), never wraps.
 */
void pabeso_propagate(pabeso_t *o, const aseha_terms_t *t, int32_t gamma_q38, int32_t u_nA);

/**
 * @brief  One RK4 step of eq. 10 with an effective input: the time update of the
 *         delay-aware task (the MIL's ``advance(b, held)``).
 * @param[in,out] o       instance.
 * @param[in]     t       model terms of the period's start sample (alpha_h Q15, beta_h Q25).
 * @param[in]     hb_q38  Q38 m/s^2  T b, b = the applied gamma_u(u) u + d_phy averaged over
 *                        the period (ecu_timing_hb()), |.| < 2^56.
 * @param[in]     held    1: the innovation, gains and bandwidth of the last estimate are held
 *                        over the period; 0: no innovation (a period after a missing sample
 *                        or the later periods of a gap).
 *
 * <b>Scaling and overflow behaviour:</b> as pabeso_propagate(), whose T gamma u + T d_phy
 * is hb_q38 here: for a single command over the period the two are bit for bit equal.
 */
void pabeso_advance(pabeso_t *o, const aseha_terms_t *t, int64_t hb_q38, uint32_t held);

/**
 * @brief  No sample for this slot: the estimate is the state, the innovation 0, the
 *         bandwidth, desired bandwidth and P_L of the last estimate kept (the bandwidth
 *         filter does not advance).
 * @param[in,out] o    instance (held innovation set to 0).
 * @param[out]    est  z, e1 = 0, w, w_d, P_L; the gain products 0.
 *
 * <b>Scaling and overflow behaviour:</b> none (copies).
 */
void pabeso_bridge(pabeso_t *o, pabeso_est_t *est);

/**
 * @brief  pabeso_estimate() and pabeso_propagate() in one call (observer-only use).
 * @param[in,out] o          instance.
 * @param[in]     x_q31      measured x_L, Q31 m.
 * @param[in]     p_p_pa     P_p, Q0 Pa.
 * @param[in]     p_r_pa     P_r, Q0 Pa.
 * @param[in]     t          model terms of this tick.
 * @param[in]     gamma_q38  gamma_u of sign(u), Q38 (m/s^3)/nA.
 * @param[in]     u_nA       applied command, Q0 nA.
 * @param[out]    est        the estimate used (before propagation); flags of both calls.
 *
 * <b>Scaling and overflow behaviour:</b> as the two functions.
 */
void pabeso_step(pabeso_t *o, int32_t x_q31, int32_t p_p_pa, int32_t p_r_pa, const aseha_terms_t *t,
                 int32_t gamma_q38, int32_t u_nA, pabeso_est_t *est);

/**
 * @brief  Gains of eq. 9 for a bandwidth.
 * @param[in]  cfg    observer configuration (q_w, q_g, q_hg, l, h).
 * @param[in]  w_q23  bandwidth, Q23 rad/s, in [0, w_max].
 * @param[out] G      l_i w^i in Q(cfg->q_g[i]).
 * @param[out] HG     T l_i w^i in Q(cfg->q_hg[i]).
 *
 * <b>Scaling and overflow behaviour:</b> 32 x 32 -> 64-bit products, each rounded once
 * (ties up) and saturated to int32; the generator chooses the formats so that the value
 * at w_max uses 30 bits and every shift lies in [1, 62].
 */
void pabeso_gains(const aseha_obs_cfg_t *cfg, int32_t w_q23, int32_t G[4], int32_t HG[4]);

/**
 * @brief  Gain products l2 w^2 e1, l3 w^3 e1, l4 w^4 e1 (the controller's inputs).
 * @param[in]     cfg     observer configuration.
 * @param[in]     w_q23   bandwidth, Q23 rad/s.
 * @param[in]     e1_q31  innovation, Q31 m.
 * @param[in,out] est     ge2 (Q22 m/s^2), ge3 (Q20 m/s^3), ge4 (Q16 m/s^4) written;
 *                        ASEHA_F_OBS_SAT ORed into est->flags on saturation.
 *
 * <b>Scaling and overflow behaviour:</b> one rounding per product (ties up), saturated.
 */
void pabeso_gain_products(const aseha_obs_cfg_t *cfg, int32_t w_q23, int32_t e1_q31,
                          pabeso_est_t *est);

/**
 * @brief  Desired bandwidth of eq. 7 (PABESO).
 * @param[in] cfg     observer configuration.
 * @param[in] P_L_q4  load pressure, Q4 Pa.
 * @return w_d in Q23 rad/s, in [w_min, w_max].
 *
 * <b>Scaling and overflow behaviour:</b> eta (|P_L - P_nom| - delta_P) / P_max in Q27
 * (saturated below 16), fx_tanh_q30() (<= 6 LSB of Q30), one rounded product with
 * w_max - w_min.
 */
int32_t pabeso_bandwidth(const aseha_obs_cfg_t *cfg, int32_t P_L_q4);

#endif /* PABESO_H */
