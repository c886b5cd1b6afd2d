/**
 * @file    aseha_model.h
 * @brief   Third-order model of the ASEHA (paper eq. 6) from measured x_L, P_p, P_r.
 *
 * Fixed-point port of plant_sim/third_order.py (ThirdOrderModel.terms), same formulas and
 * guards:
 *   alpha_h = -(beta_e/m)(A_p^2/V_p + A_r^2/V_r) - cl B/m     = -c_ap/(L_p + x) - c_ar/(L_r - x)
 *   beta_h  = -B/m - cl,   cl = cl0 (A_p/V_p + A_r/V_r)
 *   gamma_u = (beta_e/m) k_t k_sv (A_p Psi_1/V_p + A_r Psi_2/V_r), Psi of sign(u), sqrt(max(dP, 0))
 *   d_phy   = -cl g + (beta_e/m)(A_r/V_r) c_ep P_r
 * with A_p/V_p = 1/(L_p + x), A_r/V_r = 1/(L_r - x), L_p = V_p0/A_p, L_r = V_r0/A_r.
 *
 * <b>Scaling and overflow behaviour:</b>
 *   x Q31 m (the caller clamps |x| <= 0.1 m, so L_p + x and L_r - x lie in [0.080, 0.281] m;
 *   they are additionally guarded at >= 2^-4 m so no input can divide by <= 0),
 *   pressures Q0 Pa (caller clamps to [0, 25 MPa]; pressure drops are clamped to
 *   [0, 2^25 - 1] Pa before the square root, as the float model's max(dP, 0)),
 *   A/V Q26 1/m (<= 12.4 over the stroke: 2^57 / (L + x) by one rounded 64-bit division each),
 *   alpha_h Q15 1/s^2 (-3.6e4 .. -1.6e4), beta_h Q25 1/s (-26 .. -1), d_phy Q20 m/s^3
 *   (-250 .. 150), sqrt(dP) Q18 sqrt(Pa) (<= 5793), gamma Q38 (m/s^3)/nA (<= 4.1e-3,
 *   i.e. 4.1e6 (m/s^3)/A).  Every result is rounded once from an exact int64 (or 96-bit)
 *   intermediate and saturated to int32; within the envelope nothing saturates.
 *   Errors: A/V <= 0.5 LSB; alpha_h <= 0.5 LSB + 2^-30 relative; gamma relative <= 2e-9.
 */
#ifndef ASEHA_MODEL_H
#define ASEHA_MODEL_H

#include <stdint.h>

#include "aseha_config.h"

#define ASEHA_TERMS_GPOS 1U /**< gamma_pos is valid */
#define ASEHA_TERMS_GNEG 2U /**< gamma_neg is valid */

/** Model terms at one sample. */
typedef struct
{
    int32_t x;         /**< Q31 m    position the terms were evaluated at */
    int32_t p_p;       /**< Q0 Pa    */
    int32_t p_r;       /**< Q0 Pa    */
    int32_t apvp;      /**< Q26 1/m  A_p / V_p */
    int32_t arvr;      /**< Q26 1/m  A_r / V_r */
    int32_t alpha_h;   /**< Q15 1/s^2 */
    int32_t beta_h;    /**< Q25 1/s  */
    int32_t d_phy;     /**< Q20 m/s^3 */
    int32_t gamma_pos; /**< Q38 (m/s^3)/nA, for u >= 0 */
    int32_t gamma_neg; /**< Q38 (m/s^3)/nA, for u < 0 */
    uint32_t valid;    /**< ASEHA_TERMS_GPOS | ASEHA_TERMS_GNEG: which gammas are computed */
} aseha_terms_t;

/** Model instance: the configuration and the seeds of the square roots (the previous root of
 *  each of the four pressure drops; they only make Newton's method start close, the roots
 *  are exactly rounded whatever the seed). */
typedef struct
{
    const aseha_model_cfg_t *cfg;
    uint32_t sqrt_seed[4]; /**< floor(sqrt(dP 2^36)) of the last call: Q18 sqrt(Pa) */
} aseha_model_t;

/**
 * @brief  Bind the model to its configuration and reset it.
 * @param[out] m    instance (caller-owned).
 * @param[in]  cfg  model configuration (kept by reference; must outlive m).
 *
 * <b>Scaling and overflow behaviour:</b> none (no arithmetic).
 */
void aseha_model_init(aseha_model_t *m, const aseha_model_cfg_t *cfg);

/**
 * @brief  Forget the square-root seeds.
 * @param[in,out] m  instance.
 *
 * <b>Scaling and overflow behaviour:</b> none; the results never depend on the seeds.
 */
void aseha_model_reset(aseha_model_t *m);

/**
 * @brief  All eq. 6 terms, both gamma directions (4 square roots).
 * @param[in,out] m       instance (square-root seeds updated).
 * @param[in]     x_q31   x_L, Q31 m, |x| <= 0.1 m (the ECU clamps it).
 * @param[in]     p_p_pa  P_p, Q0 Pa, in [0, 25 MPa] (clamped by the ECU).
 * @param[in]     p_r_pa  P_r, Q0 Pa, in [0, 25 MPa].
 * @param[out]    t       terms in the formats of aseha_terms_t; t->valid = GPOS | GNEG.
 *
 * <b>Scaling and overflow behaviour:</b> as the file comment (every term saturates to its
 * format; divisors guarded at 2^-4 m; pressure drops clamped to [0, 2^25 - 1] Pa).
 */
void aseha_model_step(aseha_model_t *m, int32_t x_q31, int32_t p_p_pa, int32_t p_r_pa,
                      aseha_terms_t *t);

/**
 * @brief  All terms but the gammas (the ECU computes only the gamma of sign(u) later).
 * @param[in]  m       instance (read only).
 * @param[in]  x_q31   x_L, Q31 m, |x| <= 0.1 m.
 * @param[in]  p_p_pa  P_p, Q0 Pa, in [0, 25 MPa].
 * @param[in]  p_r_pa  P_r, Q0 Pa, in [0, 25 MPa].
 * @param[out] t       x, p_p, p_r, apvp, arvr, alpha_h, beta_h, d_phy; t->valid = 0.
 *
 * <b>Scaling and overflow behaviour:</b> as aseha_model_step().
 */
void aseha_model_base(const aseha_model_t *m, int32_t x_q31, int32_t p_p_pa, int32_t p_r_pa,
                      aseha_terms_t *t);

/**
 * @brief  gamma_u of one direction of u from the terms of aseha_model_base().
 * @param[in,out] m         instance (the seeds of the two square roots used are updated).
 * @param[in,out] t         terms of this tick; gamma_pos or gamma_neg and t->valid are set.
 * @param[in]     positive  non-zero: u >= 0 (P_s - P_p, P_r - P_0), else u < 0.
 * @return gamma_u in Q38 (m/s^3)/nA (>= 0 over the envelope; <= 4.1e-3).
 *
 * <b>Scaling and overflow behaviour:</b> two exactly rounded square roots (Q18 sqrt(Pa)),
 * products rounded once and the result saturated to int32.
 */
int32_t aseha_model_gamma(aseha_model_t *m, aseha_terms_t *t, int positive);

/**
 * @brief  gamma_u(u) of the terms: gamma_pos for u >= 0, gamma_neg for u < 0, computed with
 *         aseha_model_gamma() only if the terms do not hold it yet (t->valid).
 * @param[in,out] m     instance (square-root seeds, when a gamma is computed).
 * @param[in,out] t     terms of aseha_model_base() (the computed gamma is cached in them).
 * @param[in]     u_nA  Q0 nA  the command whose direction selects the gamma.
 * @return gamma_u in Q38 (m/s^3)/nA.
 *
 * <b>Scaling and overflow behaviour:</b> as aseha_model_gamma().
 */
int32_t aseha_model_gamma_of(aseha_model_t *m, aseha_terms_t *t, int32_t u_nA);

#endif /* ASEHA_MODEL_H */
