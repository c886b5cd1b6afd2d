/**
 * @file    aseha_model.c
 * @brief   Eq. 6 model terms in fixed point (see aseha_model.h for formats and bounds).
 */
#include "aseha_model.h"

#include "fixmath.h"

/* Guard of L_p + x and L_r - x: 2^-4 m in Q31 (never active for |x| <= 0.1 m, where both
 * are >= 0.080 m); A/V then stays <= 16 1/m (Q26: < 2^30) and their sum fits int32. */
#define MODEL_L_MIN_Q31 ((int32_t)134217728)
/* Largest pressure drop fed to the square root: 2^25 - 1 Pa (33.5 MPa > any valid drop). */
#define MODEL_DP_MAX_PA ((int64_t)33554431)

void aseha_model_init(aseha_model_t *m, const aseha_model_cfg_t *cfg)
{
    m->cfg = cfg;
    aseha_model_reset(m);
}

void aseha_model_reset(aseha_model_t *m)
{
    uint32_t i;
    for (i = 0U; i < 4U; i++)
    {
        m->sqrt_seed[i] = 0U;
    }
}

/* 1 / L in Q26 from L in Q31 (L guarded at >= MODEL_L_MIN_Q31 = 2^-4 m): round(2^57 / L). */
static int32_t model_recip_q26(int32_t l_q31)
{
    const int32_t l = (l_q31 < MODEL_L_MIN_Q31) ? MODEL_L_MIN_Q31 : l_q31;
    return fx_sat32(fx_div_round(fx_pow2(57U), (int64_t)l));
}

/* sqrt(max(dP, 0)) in Q18 from dP in Pa (int64 so that no difference can overflow); the
 * previous root of the same slot seeds Newton's method (the result does not depend on it). */
static int32_t model_sqrt_q18(int64_t dp, uint32_t *seed)
{
    uint32_t r = 0U;
    if (dp > 0)
    {
        const int64_t d = (dp > MODEL_DP_MAX_PA) ? MODEL_DP_MAX_PA : dp;
        r = fx_sqrt_round_seeded((uint64_t)d << 36U, seed); /* < 2^61: Q36 Pa -> Q18 */
    }
    return (int32_t)r; /* <= sqrt(2^25) 2^18 < 2^31 */
}

void aseha_model_base(const aseha_model_t *m, int32_t x_q31, int32_t p_p_pa, int32_t p_r_pa,
                      aseha_terms_t *t)
{
    const aseha_model_cfg_t *c = m->cfg;
    int32_t sum_av;
    int32_t bp;
    t->x = x_q31;
    t->p_p = p_p_pa;
    t->p_r = p_r_pa;
    t->apvp = model_recip_q26(fx_sat32((int64_t)c->L_p + (int64_t)x_q31));
    t->arvr = model_recip_q26(fx_sat32((int64_t)c->L_r - (int64_t)x_q31));
    sum_av = fx_sat32((int64_t)t->apvp + (int64_t)t->arvr); /* Q26, <= 32 (< 25 in range) */
    /* alpha_h = -(c_ap A_p/V_p + c_ar A_r/V_r): Q19 x Q26 = Q45 -> Q15 */
    t->alpha_h = fx_sat32(-(fx_mul_rs(c->c_ap, t->apvp, 30U) + fx_mul_rs(c->c_ar, t->arvr, 30U)));
    /* beta_h = -B/m - cl0 (A_p/V_p + A_r/V_r): Q30 x Q26 = Q56 -> Q25 */
    t->beta_h = fx_sat32(-(int64_t)c->b_m - fx_mul_rs(sum_av, c->cl0, 31U));
    /* d_phy = -cl0 g (A_p/V_p + A_r/V_r) + (beta_e/m) c_ep P_r (A_r/V_r):
     *   Q26 x Q26 = Q52 -> Q20;  (Q48 x Q0 -> Q26, <= 12 in range) x Q26 = Q52 -> Q20 */
    bp = fx_sat32(fx_mul_rs(c->bmcep, p_r_pa, 22U));
    t->d_phy = fx_sat32(fx_mul_rs(bp, t->arvr, 32U) - fx_mul_rs(sum_av, c->clg, 32U));
    t->gamma_pos = 0;
    t->gamma_neg = 0;
    t->valid = 0U;
}

int32_t aseha_model_gamma(aseha_model_t *m, aseha_terms_t *t, int positive)
{
    const aseha_model_cfg_t *c = m->cfg;
    int32_t s1;
    int32_t s2;
    int32_t acc;
    int32_t g;
    if (positive != 0)
    {
        s1 = model_sqrt_q18((int64_t)c->P_s - (int64_t)t->p_p, &m->sqrt_seed[0]); /* Psi_1 */
        s2 = model_sqrt_q18((int64_t)t->p_r - (int64_t)c->P_0, &m->sqrt_seed[1]); /* Psi_2 */
    }
    else
    {
        s1 = model_sqrt_q18((int64_t)t->p_p - (int64_t)c->P_0, &m->sqrt_seed[2]);
        s2 = model_sqrt_q18((int64_t)c->P_s - (int64_t)t->p_r, &m->sqrt_seed[3]);
    }
    /* A_p Psi_1 / V_p + A_r Psi_2 / V_r: Q26 x Q18 = Q44 -> Q14 (< 1.3e5 in range: < 2^31);
     * x gq Q54 -> Q38 */
    acc = fx_sat32(
        fx_rsr64(((int64_t)t->apvp * (int64_t)s1) + ((int64_t)t->arvr * (int64_t)s2), 30U));
    g = fx_sat32(fx_mul_rs(acc, c->gq, 30U));
    if (positive != 0)
    {
        t->gamma_pos = g;
        t->valid |= ASEHA_TERMS_GPOS;
    }
    else
    {
        t->gamma_neg = g;
        t->valid |= ASEHA_TERMS_GNEG;
    }
    return g;
}

void aseha_model_step(aseha_model_t *m, int32_t x_q31, int32_t p_p_pa, int32_t p_r_pa,
                      aseha_terms_t *t)
{
    aseha_model_base(m, x_q31, p_p_pa, p_r_pa, t);
    (void)aseha_model_gamma(m, t, 1);
    (void)aseha_model_gamma(m, t, 0);
}

int32_t aseha_model_gamma_of(aseha_model_t *m, aseha_terms_t *t, int32_t u_nA)
{
    int32_t g;
    if (u_nA >= 0)
    {
        g = ((t->valid & ASEHA_TERMS_GPOS) != 0U) ? t->gamma_pos : aseha_model_gamma(m, t, 1);
    }
    else
    {
        g = ((t->valid & ASEHA_TERMS_GNEG) != 0U) ? t->gamma_neg : aseha_model_gamma(m, t, 0);
    }
    return g;
}
