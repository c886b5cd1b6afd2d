/**
 * @file    pabeso.c
 * @brief   ESO of eq. 10 (one RK4 step, innovation held) with PABESO / SESO / VBESO laws.
 *          Formats and overflow behaviour: pabeso.h; derivations: firmware/README.md.
 */
#include "pabeso.h"

#include "fixmath.h"

void pabeso_init(pabeso_t *o, const aseha_obs_cfg_t *cfg)
{
    const int32_t z0[4] = {0, 0, 0, 0};
    o->cfg = cfg;
    pabeso_reset(o, z0);
}

void pabeso_reset(pabeso_t *o, const int32_t z0[4])
{
    uint32_t i;
    for (i = 0U; i < 4U; i++)
    {
        o->z[i] = z0[i];
        o->zr[i] = 0;
        o->G[i] = 0;
        o->HG[i] = 0;
    }
    o->s = 0;
    o->sr = 0;
    o->s_started = 0U;
    o->held = 0U;
    o->w = o->cfg->w_min;
    o->e1 = 0;
    o->w_d = o->cfg->w_min;
    o->P_L = 0;
    o->g_w = 0;
    o->flags = 0U;
}

void pabeso_gains(const aseha_obs_cfg_t *cfg, int32_t w_q23, int32_t G[4], int32_t HG[4])
{
    /* w^i in Q(q_w[i]) (q_w[0] = 23), G_i = l_i w^i in Q(q_g[i]), T G_i in Q(q_hg[i]); the
     * generator picks each Q so that the value at w_max uses 30 bits, and guarantees every
     * shift below lies in [1, 62] (32 x 32 -> 64-bit products, one rounding each) */
    int32_t wp[4];
    uint32_t i;
    wp[0] = w_q23;
    for (i = 1U; i < 4U; i++)
    {
        wp[i] = fx_sat32(
            fx_mul_rs(wp[i - 1U], w_q23, (cfg->q_w[i - 1U] + PABESO_Q_W) - cfg->q_w[i]));
    }
    for (i = 0U; i < 4U; i++)
    {
        G[i] = fx_sat32(fx_mul_rs(wp[i], cfg->l[i], (cfg->q_w[i] + PABESO_Q_L) - cfg->q_g[i]));
        HG[i] = fx_sat32(fx_mul_rs(G[i], cfg->h, (cfg->q_g[i] + PABESO_Q_H) - cfg->q_hg[i]));
    }
}

/* l2 w^2 e1 Q22, l3 w^3 e1 Q20, l4 w^4 e1 Q16 from G (Q q_g) x e1 (Q31), saturated */
static void obs_products(const aseha_obs_cfg_t *cfg, const int32_t G[4], int32_t e1,
                         pabeso_est_t *est, uint32_t *fl)
{
    est->ge2 = fx_sat32_f(fx_mul_rs(G[1], e1, (cfg->q_g[1] + PABESO_Q_E1) - PABESO_Q_GE2), fl,
                          ASEHA_F_OBS_SAT);
    est->ge3 = fx_sat32_f(fx_mul_rs(G[2], e1, (cfg->q_g[2] + PABESO_Q_E1) - PABESO_Q_GE3), fl,
                          ASEHA_F_OBS_SAT);
    est->ge4 = fx_sat32_f(fx_mul_rs(G[3], e1, (cfg->q_g[3] + PABESO_Q_E1) - PABESO_Q_GE4), fl,
                          ASEHA_F_OBS_SAT);
}

void pabeso_gain_products(const aseha_obs_cfg_t *cfg, int32_t w_q23, int32_t e1_q31,
                          pabeso_est_t *est)
{
    int32_t G[4];
    int32_t HG[4];
    uint32_t fl = 0U;
    pabeso_gains(cfg, w_q23, G, HG);
    obs_products(cfg, G, e1_q31, est, &fl);
    est->flags |= fl;
}

static int32_t obs_pabeso_bandwidth(const aseha_obs_cfg_t *cfg, int32_t P_L_q4)
{
    const int64_t dev = (int64_t)fx_mag64((int64_t)P_L_q4
                                          - (int64_t)cfg->P_nom); /* Q4 Pa, < 2^32 */
    int32_t w_d = cfg->w_min;
    if (dev >= (int64_t)cfg->delta_P)
    {
        /* eta (dev - delta_P) / P_max: Q4 x Q48 = Q52 -> Q27, clamped below 16 */
        const int64_t arg = fx_mul64x32(dev - (int64_t)cfg->delta_P, cfg->eta_pmax, 25U);
        const int32_t x = fx_sat32(arg);   /* >= 0 */
        const int32_t th = fx_tanh_q30(x); /* Q30, [0, 1] */
        w_d = fx_sat32((int64_t)cfg->w_min + fx_mul_rs(cfg->w_span, th, 30U));
    }
    return w_d;
}

int32_t pabeso_bandwidth(const aseha_obs_cfg_t *cfg, int32_t P_L_q4)
{
    return obs_pabeso_bandwidth(cfg, P_L_q4);
}

/* Bandwidth of the configured law; also returns the desired bandwidth. */
static int32_t obs_law(pabeso_t *o, int32_t e1, int32_t P_L, int32_t *w_d_out)
{
    const aseha_obs_cfg_t *c = o->cfg;
    int32_t w;
    int32_t w_d;
    if (c->law == ASEHA_LAW_PABESO)
    {
        w_d = obs_pabeso_bandwidth(c, P_L);
        if (o->s_started == 0U)
        {
            /* start settled: w_opt(0) = w_d(0) */
            o->s = (int32_t)fx_mul_rs(c->K_f1, w_d, 31U);
            o->sr = 0;
            o->s_started = 1U;
        }
        w = fx_clamp32(fx_sat32((int64_t)o->s + fx_mul_rs(c->K_f, w_d, 31U)), c->w_min, c->w_max);
        /* s+ = s + (a - 1) s + (1 - a)(1 - K_f) w_d: Q31 x Q23 = Q54, remainder kept */
        {
            const int64_t inc = ((int64_t)c->s_decay * (int64_t)o->s)
                                + ((int64_t)c->s_gain * (int64_t)w_d);
            o->s = fx_sat32((int64_t)o->s + fx_q_ef(inc, &o->sr, 31U));
        }
    }
    else if (c->law == ASEHA_LAW_SESO)
    {
        w = (fx_mag64((int64_t)e1) > (uint64_t)c->seso_eps) ? c->seso_w : c->w_min;
        w_d = w;
    }
    else if (c->law == ASEHA_LAW_VBESO)
    {
        const int64_t a = (int64_t)fx_mag64((int64_t)e1); /* Q31 m */
        w = c->w_min;
        if (a > (int64_t)c->vb_delta)
        {
            /* t = k (|e1| - delta): Q16 x Q31 = Q47 -> Q40 */
            const int64_t t = fx_rsr64((int64_t)c->vb_k * (a - (int64_t)c->vb_delta), 7U);
            w = fx_sat32((int64_t)c->w_min + fx_mul_rs(c->vb_gain, fx_atan_q30(t), 30U));
        }
        w_d = w;
    }
    else
    {
        /* unknown law (not produced by the generator): the slowest bandwidth */
        w = c->w_min;
        w_d = w;
    }
    *w_d_out = w_d;
    return w;
}

void pabeso_estimate(pabeso_t *o, int32_t x_q31, int32_t p_p_pa, int32_t p_r_pa, pabeso_est_t *est)
{
    const aseha_obs_cfg_t *c = o->cfg;
    uint32_t i;
    int32_t e1;
    int32_t P_L;
    int32_t w_d = 0;
    o->flags = 0U;
    e1 = fx_sat32_f((int64_t)x_q31 - (int64_t)o->z[0], &o->flags, ASEHA_F_OBS_SAT);
    /* P_L = P_p - P_r A_r/A_p: Pa Q0 -> Q4 (x 16), Q31 x Q0 -> Q4 */
    P_L = fx_sat32(((int64_t)p_p_pa * 16) - fx_mul_rs(c->A_ratio, p_r_pa, 27U));
    o->w = obs_law(o, e1, P_L, &w_d);
    if (o->w != o->g_w)
    {
        pabeso_gains(c, o->w, o->G, o->HG);
        o->g_w = o->w;
    }
    obs_products(c, o->G, e1, est, &o->flags);
    o->e1 = e1;
    o->w_d = w_d;
    o->P_L = P_L;
    o->held = 1U;
    for (i = 0U; i < 4U; i++)
    {
        est->z[i] = o->z[i];
    }
    est->e1 = e1;
    est->w = o->w;
    est->w_d = w_d;
    est->P_L = P_L;
    est->flags = o->flags;
}

/* RK4 stage: increments D = T f(zs) (Q47, Q45, Q38; the fourth is the constant C4). */
typedef struct
{
    int64_t d1;
    int64_t d2;
    int64_t d3;
} obs_stage_t;

static inline obs_stage_t obs_stage(int32_t h, int32_t hal, int32_t hbe, int32_t zs2, int32_t zs3,
                                    int32_t zs4, int64_t C1, int64_t C2, int64_t C3)
{
    obs_stage_t d;
    d.d1 = fx_mul_rs(h, zs2, 21U) + C1;                        /* Q39 x Q29 -> Q47 */
    d.d2 = fx_mul_rs(h, zs3, 16U) + C2;                        /* Q39 x Q22 -> Q45 */
    d.d3 = fx_mul_rs(hal, zs2, 14U) + fx_mul_rs(hbe, zs3, 18U) /* Q23 x Q29, Q34 x Q22 */
           + fx_mul_rs(h, zs4, 21U) + C3;                      /* Q39 x Q20 -> Q38 */
    return d;
}

/* z_i += (D1 + 2 D2 + 2 D3 + D4) / 6 in Q(z_i + 16), remainder carried (error feedback). */
static inline int32_t obs_update(int32_t z, int64_t a, int64_t b, int64_t c, int64_t d,
                                 int32_t *res, uint32_t *fl)
{
    const int64_t inc = fx_div_round(a + (2 * (b + c)) + d, 6);
    return fx_sat32_f((int64_t)z + fx_q_ef(inc, res, PABESO_XB), fl, ASEHA_F_OBS_SAT);
}

void pabeso_advance(pabeso_t *o, const aseha_terms_t *t, int64_t hb_q38, uint32_t held)
{
    const aseha_obs_cfg_t *c = o->cfg;
    const int32_t h = c->h; /* Q39 s */
    /* h alpha_h: Q15 x Q39 -> Q23 (|.| < 140); h beta_h: Q25 x Q39 -> Q34 (|.| < 0.11) */
    const int32_t hal = fx_sat32(fx_mul_rs(t->alpha_h, h, 31U));
    const int32_t hbe = fx_sat32(fx_mul_rs(t->beta_h, h, 30U));
    /* constant parts of the stage increments (e1, b, model terms held over the period):
     * T l_i w^i e1 = HG_i e1: Q(q_hg) x Q31 -> Q47, Q45, Q38, Q36 (the generator guarantees
     * every shift q_hg + 31 - Q >= 1); e1 = 0 for a period after a missing sample */
    const int32_t e1 = (held != 0U) ? o->e1 : 0;
    const int64_t C1 = fx_mul_rs(o->HG[0], e1, (c->q_hg[0] + PABESO_Q_E1) - PABESO_Q_INC1);
    const int64_t C2 = fx_mul_rs(o->HG[1], e1, (c->q_hg[1] + PABESO_Q_E1) - PABESO_Q_INC2);
    const int64_t C4 = fx_mul_rs(o->HG[3], e1, (c->q_hg[3] + PABESO_Q_E1) - PABESO_Q_INC4);
    /* T b (Q38, from the caller) + T l3 w^3 e1 */
    const int64_t C3 = hb_q38 + fx_mul_rs(o->HG[2], e1, (c->q_hg[2] + PABESO_Q_E1) - PABESO_Q_INC3);
    const int32_t z2 = o->z[1];
    const int32_t z3 = o->z[2];
    const int32_t z4 = o->z[3];
    /* the fourth increment is C4 at every stage: z4 + C4/2 and z4 + C4 (Q36 -> Q20) */
    const int32_t z4h = fx_sat32((int64_t)z4 + fx_rsr64(C4, PABESO_XB + 1U));
    const int32_t z4f = fx_sat32((int64_t)z4 + fx_rsr64(C4, PABESO_XB));
    /* stage states are rounded to the state formats and saturated (never wrap) */
    const obs_stage_t k1 = obs_stage(h, hal, hbe, z2, z3, z4, C1, C2, C3);
    const obs_stage_t k2 = obs_stage(
        h, hal, hbe, fx_sat32((int64_t)z2 + fx_rsr64(k1.d2, PABESO_XB + 1U)),
        fx_sat32((int64_t)z3 + fx_rsr64(k1.d3, PABESO_XB + 1U)), z4h, C1, C2, C3);
    const obs_stage_t k3 = obs_stage(
        h, hal, hbe, fx_sat32((int64_t)z2 + fx_rsr64(k2.d2, PABESO_XB + 1U)),
        fx_sat32((int64_t)z3 + fx_rsr64(k2.d3, PABESO_XB + 1U)), z4h, C1, C2, C3);
    const obs_stage_t k4 = obs_stage(
        h, hal, hbe, fx_sat32((int64_t)z2 + fx_rsr64(k3.d2, PABESO_XB)),
        fx_sat32((int64_t)z3 + fx_rsr64(k3.d3, PABESO_XB)), z4f, C1, C2, C3);
    o->z[0] = obs_update(o->z[0], k1.d1, k2.d1, k3.d1, k4.d1, &o->zr[0], &o->flags);
    o->z[1] = obs_update(z2, k1.d2, k2.d2, k3.d2, k4.d2, &o->zr[1], &o->flags);
    o->z[2] = obs_update(z3, k1.d3, k2.d3, k3.d3, k4.d3, &o->zr[2], &o->flags);
    o->z[3] = obs_update(z4, C4, C4, C4, C4, &o->zr[3], &o->flags);
    o->held = 0U;
}

/* T b for one command held over the period: T gamma u (Q39 x Q38 -> Q46, x Q0 -> Q38;
 * T gamma < 3.1e-5 /nA fits Q46) + T d_phy (Q39 x Q20 -> Q38) */
static int64_t obs_hb(const pabeso_t *o, const aseha_terms_t *t, int32_t gamma_q38, int32_t u_nA)
{
    const int32_t h = o->cfg->h; /* Q39 s */
    const int32_t hg = fx_sat32(fx_mul_rs(h, gamma_q38, 31U));
    return fx_mul_rs(hg, u_nA, 8U) + fx_mul_rs(h, t->d_phy, 21U);
}

void pabeso_propagate(pabeso_t *o, const aseha_terms_t *t, int32_t gamma_q38, int32_t u_nA)
{
    pabeso_advance(o, t, obs_hb(o, t, gamma_q38, u_nA), 1U);
}

void pabeso_bridge(pabeso_t *o, pabeso_est_t *est)
{
    uint32_t i;
    o->flags = 0U;
    o->e1 = 0;
    o->held = 1U;
    for (i = 0U; i < 4U; i++)
    {
        est->z[i] = o->z[i];
    }
    est->e1 = 0;
    est->w = o->w;
    est->w_d = o->w_d;
    est->P_L = o->P_L;
    est->ge2 = 0;
    est->ge3 = 0;
    est->ge4 = 0;
    est->flags = 0U;
}

void pabeso_step(pabeso_t *o, int32_t x_q31, int32_t p_p_pa, int32_t p_r_pa, const aseha_terms_t *t,
                 int32_t gamma_q38, int32_t u_nA, pabeso_est_t *est)
{
    pabeso_estimate(o, x_q31, p_p_pa, p_r_pa, est);
    pabeso_advance(o, t, obs_hb(o, t, gamma_q38, u_nA), 1U);
    est->flags |= o->flags;
}
