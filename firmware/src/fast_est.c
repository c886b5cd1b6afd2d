/**
 * @file    fast_est.c
 * @brief   The delay compensator's 3-state estimator (formats and overflow: fast_est.h).
 */
#include "fast_est.h"

#include "fixmath.h"

/* 6 2^16: the RK4 weights' 1/6 and the increment formats' 16 extra bits, one rounding */
#define FE_DIV6_XB ((int64_t)393216)

void fast_est_init(fast_est_t *f, const aseha_timing_cfg_t *cfg)
{
    const int32_t x0[3] = {0, 0, 0};
    f->cfg = cfg;
    fast_est_reset(f, x0);
}

void fast_est_reset(fast_est_t *f, const int32_t x0[3])
{
    uint32_t i;
    for (i = 0U; i < 3U; i++)
    {
        f->x[i] = x0[i];
    }
    f->g.l1 = 0;
    f->g.l2 = 0;
    f->g.l3 = 0;
    f->flags = 0U;
}

/* Q formats of the model terms (aseha_model.h) */
#define FE_Q_ALPHA 15U
#define FE_Q_BETA  25U

static void fe_gains(const aseha_timing_cfg_t *cfg, const aseha_terms_t *t, fast_est_gains_t *g)
{
    /* l1 = 3p + beta_h: Q25 -> Q19 */
    g->l1 = fx_sat32((int64_t)cfg->fe_3p + fx_rsr64((int64_t)t->beta_h, FE_Q_BETA - FAST_EST_Q_L1));
    /* l2 = 3p^2 + alpha_h + beta_h l1: Q15 -> Q10, Q25 x Q19 = Q44 -> Q10 */
    g->l2 = fx_sat32((int64_t)cfg->fe_3p2
                     + fx_rsr64((int64_t)t->alpha_h, FE_Q_ALPHA - FAST_EST_Q_L2)
                     + fx_mul_rs(t->beta_h, g->l1, (FE_Q_BETA + FAST_EST_Q_L1) - FAST_EST_Q_L2));
    /* l3 = p^3 + beta_h l2 + alpha_h l1: Q25 x Q10 = Q35 -> Q2, Q15 x Q19 = Q34 -> Q2 */
    g->l3 = fx_sat32((int64_t)cfg->fe_p3
                     + fx_mul_rs(t->beta_h, g->l2, (FE_Q_BETA + FAST_EST_Q_L2) - FAST_EST_Q_L3)
                     + fx_mul_rs(t->alpha_h, g->l1, (FE_Q_ALPHA + FAST_EST_Q_L1) - FAST_EST_Q_L3));
}

void fast_est_gains(const aseha_timing_cfg_t *cfg, const aseha_terms_t *t, fast_est_gains_t *g)
{
    fe_gains(cfg, t, g);
}

/* RK4 stage increments h f(v_s, a_s): Q47, Q45, Q38 */
typedef struct
{
    int64_t d1;
    int64_t d2;
    int64_t d3;
} fe_stage_t;

static inline fe_stage_t fe_stage(int32_t h, int32_t hal, int32_t hbe, int32_t v, int32_t a,
                                  int64_t C1, int64_t C2, int64_t C3)
{
    fe_stage_t d;
    d.d1 = fx_mul_rs(h, v, 21U) + C1;                            /* Q39 x Q29 -> Q47 */
    d.d2 = fx_mul_rs(h, a, 16U) + C2;                            /* Q39 x Q22 -> Q45 */
    d.d3 = fx_mul_rs(hal, v, 14U) + fx_mul_rs(hbe, a, 18U) + C3; /* Q23 x Q29, Q34 x Q22 */
    return d;
}

/* state + increment/2^sh (Q + 16 -> Q), saturated */
static inline int32_t fe_stage_state(int32_t s, int64_t d, uint32_t sh, uint32_t *fl)
{
    return fx_sat32_f((int64_t)s + fx_rsr64(d, sh), fl, ASEHA_F_OBS_SAT);
}

static inline int32_t fe_update(int32_t s, int64_t a, int64_t b, int64_t c, int64_t d, uint32_t *fl)
{
    /* |a + 2 (b + c) + d| < 6 2^59 < 2^62 */
    return fx_sat32_f((int64_t)s + fx_div_round(a + (2 * (b + c)) + d, FE_DIV6_XB), fl,
                      ASEHA_F_OBS_SAT);
}

void fast_est_rk4(const fast_est_gains_t *g, const aseha_terms_t *t, const int32_t x[3],
                  int32_t eps, int64_t hb_q38, int32_t z4_q20, int32_t h_q39, int32_t xo[3],
                  uint32_t *flags)
{
    const int32_t h = h_q39;
    /* h alpha_h: Q15 x Q39 -> Q23; h beta_h: Q25 x Q39 -> Q34 (as pabeso_propagate) */
    const int32_t hal = fx_sat32(fx_mul_rs(t->alpha_h, h, 31U));
    const int32_t hbe = fx_sat32(fx_mul_rs(t->beta_h, h, 30U));
    /* h l_i eps: eps l_i exact (Q50 < 2^62, Q41, Q33), x h (Q39) rounded to Q47, Q45, Q38 */
    const int64_t C1 = fx_mul64x32((int64_t)eps * (int64_t)g->l1, h, 42U);
    const int64_t C2 = fx_mul64x32((int64_t)eps * (int64_t)g->l2, h, 35U);
    const int64_t C3 = hb_q38 + fx_mul_rs(h, z4_q20, 21U)
                       + fx_mul64x32((int64_t)eps * (int64_t)g->l3, h, 34U);
    const int32_t v = x[1];
    const int32_t a = x[2];
    uint32_t fl = 0U;
    const fe_stage_t k1 = fe_stage(h, hal, hbe, v, a, C1, C2, C3);
    const fe_stage_t k2 = fe_stage(h, hal, hbe, fe_stage_state(v, k1.d2, 17U, &fl),
                                   fe_stage_state(a, k1.d3, 17U, &fl), C1, C2, C3);
    const fe_stage_t k3 = fe_stage(h, hal, hbe, fe_stage_state(v, k2.d2, 17U, &fl),
                                   fe_stage_state(a, k2.d3, 17U, &fl), C1, C2, C3);
    const fe_stage_t k4 = fe_stage(h, hal, hbe, fe_stage_state(v, k3.d2, 16U, &fl),
                                   fe_stage_state(a, k3.d3, 16U, &fl), C1, C2, C3);
    const int32_t x0 = fe_update(x[0], k1.d1, k2.d1, k3.d1, k4.d1, &fl);
    const int32_t x1 = fe_update(v, k1.d2, k2.d2, k3.d2, k4.d2, &fl);
    const int32_t x2 = fe_update(a, k1.d3, k2.d3, k3.d3, k4.d3, &fl);
    xo[0] = x0;
    xo[1] = x1;
    xo[2] = x2;
    *flags |= fl;
}

void fast_est_set_terms(fast_est_t *f, const aseha_terms_t *t)
{
    fe_gains(f->cfg, t, &f->g);
}

void fast_est_step(fast_est_t *f, const aseha_terms_t *t, int32_t eps, int64_t hb_q38,
                   int32_t z4_q20, int32_t h_q39)
{
    fast_est_rk4(&f->g, t, f->x, eps, hb_q38, z4_q20, h_q39, f->x, &f->flags);
}
