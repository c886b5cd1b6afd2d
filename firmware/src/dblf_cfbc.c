/**
 * @file    dblf_cfbc.c
 * @brief   DBLF-CFBC / FBLF / ABLF control law in fixed point (formats: dblf_cfbc.h,
 *          derivations: firmware/README.md).
 */
#include "dblf_cfbc.h"

#include "fixmath.h"

/* exp(-x) is 0 in Q30 for x >= 22 (fixmath.h: fx_exp_neg_q30). */
#define CTL_EXP_ZERO_Q16 ((uint64_t)22U << 16U)

static void filt_reset(dblf_filt_t *f)
{
    f->x1 = 0;
    f->x2 = 0;
    f->u_prev = 0;
    f->r1 = 0;
    f->r2 = 0;
    f->started = 0U;
}

static void comp_reset(dblf_comp_t *cp)
{
    cp->v = 0;
    cp->in_prev = 0;
    cp->r = 0;
    cp->started = 0U;
}

void dblf_cfbc_init(dblf_cfbc_t *c, const aseha_ctl_cfg_t *cfg)
{
    c->cfg = cfg;
    dblf_cfbc_reset(c);
}

void dblf_cfbc_reset(dblf_cfbc_t *c)
{
    filt_reset(&c->f1);
    filt_reset(&c->f2);
    comp_reset(&c->c1);
    comp_reset(&c->c2);
    c->E = FX_ONE_Q30;
    c->Er = 0;
    c->k0 = c->cfg->k0;
    c->t0_tick = 0U;
    c->last_tick = 0U;
    c->have_tick = 0U;
}

/* Lemma 1's start: chi1(0) = alpha(0), chi2(0) = 0 (the first update then has du = 0). */
static void filt_start(dblf_filt_t *f, int32_t a)
{
    if (f->started == 0U)
    {
        f->x1 = a;
        f->x2 = 0;
        f->u_prev = a;
        f->r1 = 0;
        f->r2 = 0;
        f->started = 1U;
    }
}

/* x+ = P x + G0 a + G1 (a - a_prev) with chi1 in Q(n), chi2 in Q(n - d) (d = 7 for filter 1:
 * Q29/Q22, d = 6 for filter 2: Q22/Q16).  chi1 accumulates in Q(n + 28): P00, G00, G10 (Q28)
 * exactly, P01 chi2 (Q38 + n - d) >> (10 - d); chi2 accumulates in Q(n + 18): P10, G01, G11
 * (Q18) exactly, P11 chi2 (Q28 + n - d) >> (10 - d).  With the coefficient bounds of
 * aseha_filt_cfg_t every product is < 2^61 and each sum < 2^63.  Remainders are carried. */
static inline void filt_update(dblf_filt_t *f, const aseha_filt_cfg_t *fc, int32_t a, uint32_t d,
                               uint32_t *fl)
{
    const int32_t du = fx_sat32_f((int64_t)a - (int64_t)f->u_prev, fl, ASEHA_F_CTL_SAT);
    const int64_t s1 = ((int64_t)fc->P00 * (int64_t)f->x1) + fx_mul_rs(fc->P01, f->x2, 10U - d)
                       + ((int64_t)fc->G00 * (int64_t)a) + ((int64_t)fc->G10 * (int64_t)du);
    const int64_t s2 = ((int64_t)fc->P10 * (int64_t)f->x1) + fx_mul_rs(fc->P11, f->x2, 10U - d)
                       + ((int64_t)fc->G01 * (int64_t)a) + ((int64_t)fc->G11 * (int64_t)du);
    f->x1 = fx_sat32_f(fx_q_ef(s1, &f->r1, 28U), fl, ASEHA_F_CTL_SAT);
    f->x2 = fx_sat32_f(fx_q_ef(s2, &f->r2, 18U + d), fl, ASEHA_F_CTL_SAT);
    f->u_prev = a;
}

/* v+ = v + (a - 1) v + b0 in + b1 (in - in_prev):  Q34 x Q -> Q + 31 (>> 3),
 * Q39 x Q -> Q + 31 (>> 8); the remainder is carried (pole 0.995: no drift). */
static inline void comp_update(dblf_comp_t *cp, const aseha_comp_cfg_t *cc, int32_t in,
                               uint32_t *fl)
{
    const int32_t d = (cp->started != 0U)
                          ? fx_sat32_f((int64_t)in - (int64_t)cp->in_prev, fl, ASEHA_F_CTL_SAT)
                          : 0;
    const int64_t acc = fx_mul_rs(cc->am1, cp->v, 3U) + fx_mul_rs(cc->b0, in, 8U)
                        + fx_mul_rs(cc->b1, d, 8U);
    cp->v = fx_sat32_f((int64_t)cp->v + fx_q_ef(acc, &cp->r, 31U), fl, ASEHA_F_CTL_SAT);
    cp->in_prev = in;
    cp->started = 1U;
}

/* exp(-lambda_c t) at this tick, Q30. */
static int32_t ctl_decay(dblf_cfbc_t *c, uint32_t tick, uint32_t *fl)
{
    const aseha_ctl_cfg_t *cfg = c->cfg;
    if ((c->have_tick != 0U) && (tick == (c->last_tick + 1U)))
    {
        /* E += (exp(-lambda_c T) - 1) E: Q34 x Q30 = Q64 -> Q61, remainder carried */
        const int64_t inc = fx_mul_rs(cfg->k_decay, c->E, 3U);
        c->E = fx_sat32((int64_t)c->E + fx_q_ef(inc, &c->Er, 31U));
    }
    else if ((c->have_tick == 0U) || (tick != c->last_tick))
    {
        /* first tick or a gap: E = exp(-lambda_c T tick), lambda_c T Q36 x tick -> Q16
         * (rounded; fx_exp_neg_q30 takes Q16, so E is exact at tick 0 and within 2^-17
         * relative after a gap; the per-tick decay then continues from it) */
        const uint64_t prod = (uint64_t)(uint32_t)cfg->lambda_T
                              * (uint64_t)(tick - c->t0_tick); /* < 2^63 */
        const uint64_t arg = (prod + 0x80000U) >> 20U;
        c->E = (arg >= CTL_EXP_ZERO_Q16) ? 0 : fx_exp_neg_q30((int32_t)arg);
        c->Er = 0;
        if (c->have_tick != 0U)
        {
            *fl |= ASEHA_F_TICK_GAP;
        }
    }
    else
    {
        /* the same tick again: keep E */
    }
    c->last_tick = tick;
    c->have_tick = 1U;
    return c->E;
}

/* ---- eq. 12: k = k0 exp(-lambda_c t) + mu_c |z4| + k_inf and k', clamped at k_min ---- */
static void ctl_barrier_k(dblf_cfbc_t *c, uint32_t tick, int32_t h, const pabeso_est_t *est,
                          dblf_out_t *w, uint32_t *fl)
{
    const aseha_ctl_cfg_t *cfg = c->cfg;
    int32_t k;
    int32_t k_dot;
    if (cfg->adaptive != 0U)
    {
        const int32_t E = ctl_decay(c, tick, fl); /* Q30 */
        int64_t dec = fx_mul_rs(c->k0, E, 30U);   /* Q31 m */
        const int32_t az4 = (est->z[3] < 0) ? fx_sat32(-(int64_t)est->z[3]) : est->z[3];
        const int64_t mz = fx_mul_rs(cfg->mu_c, az4, 31U); /* Q42 x Q20 -> Q31 */
        /* mu_c sign(z4) z4' with z4' = l4 w^4 e1: Q42 x Q16 = Q58 -> Q29 */
        const int64_t kr = fx_mul_rs(cfg->mu_c, est->ge4, 29U);
        int64_t kd;
        if (h != 0)
        {
            /* x (1 - lambda_c h): lambda_c h Q26 x Q36 -> Q30, in [0, 1) (the generator
             * requires lambda_c h_max < 1); the product is rounded once (96-bit) */
            const int64_t f = (int64_t)FX_ONE_Q30 - fx_mul_rs(cfg->lambda_c, h, 32U);
            dec = fx_mul64x32(dec, fx_sat32(f), 30U);
        }
        kd = -fx_mul_rs(cfg->lambda_c, (int32_t)dec, 28U); /* Q26 x Q31 -> Q29 */
        if (est->z[3] > 0)
        {
            kd += kr;
        }
        else if (est->z[3] < 0)
        {
            kd -= kr;
        }
        else
        {
            /* sign(0) = 0 */
        }
        k = fx_sat32_f(dec + mz + (int64_t)cfg->k_inf, fl, ASEHA_F_CTL_SAT);
        k_dot = fx_sat32_f(kd, fl, ASEHA_F_CTL_SAT);
    }
    else
    {
        k = cfg->k_fixed;
        k_dot = 0;
    }
    if (k < cfg->k_min)
    {
        k = cfg->k_min;
        *fl |= ASEHA_F_K_MIN;
    }
    w->k = k;
    w->k_dot = k_dot;
}

/* ---- eq. 18: theta = (pi/2) (xi1/k)^2 (clamped), cos^2 theta and Xi xi1; returns xi1/k
 * in Q30 (|r| < 2) for eq. 14 ---- */
static int32_t ctl_theta_xi(const aseha_ctl_cfg_t *cfg, dblf_out_t *w, uint32_t *fl)
{
    const int32_t xi1 = w->xi1;
    /* 1/k Q20 1/m, <= 2^30 (k >= k_min = 2^-10 m) */
    const int32_t ik = (int32_t)fx_div_round(fx_pow2(51U), (int64_t)w->k);
    const int64_t r51 = (int64_t)xi1 * (int64_t)ik;                          /* xi1/k, Q51 exact */
    const int32_t r30 = fx_sat32_f(fx_rsr64(r51, 21U), fl, ASEHA_F_CTL_SAT); /* Q30, |r| < 2 */
    /* theta = (pi/2) r^2: Q60 x Q30 -> Q29 (int64: no overflow before the clamp) */
    const int64_t th = fx_mul64x32((int64_t)r30 * (int64_t)r30, FX_HALF_PI_Q30, 61U);
    int32_t c2;
    int32_t sec2;
    int64_t xi_g;
    if (th > (int64_t)cfg->theta_max)
    {
        w->theta = cfg->theta_max;
        *fl |= ASEHA_F_BARRIER;
    }
    else
    {
        w->theta = (int32_t)th;
    }
    c2 = fx_cos2_q30(w->theta); /* Q30 */
    if (c2 < 1)
    {
        c2 = 1; /* unreachable for theta <= 1.5 (c2 >= 0.005); keeps the division defined */
    }
    sec2 = fx_sat32(fx_div_round(fx_pow2(53U), (int64_t)c2)); /* Q23, <= 200 */
    /* Xi xi1 = (pi/2) xi1 (1/k)^2 sec^2: (1/k) sec^2 Q20 x Q23 = Q43 exact (< 2^61),
     * x pi/2 (Q30) -> Q43, x 1/k (Q20) -> Q43 (Xi), x xi1 (Q31) -> Q22 m/s^2 */
    xi_g = fx_mul64x32(fx_mul64x32((int64_t)ik * (int64_t)sec2, FX_HALF_PI_Q30, 30U), ik, 20U);
    w->c2 = c2;
    w->xi_xi1 = fx_sat32_f(fx_mul64x32(xi_g, xi1, 52U), fl, ASEHA_F_CTL_SAT);
    return r30;
}

/* ---- eq. 14: alpha1 = x_d' - K1 xi1 (2/pi) k^2 cos^2 theta + xi1 k'/k, Q29 m/s ---- */
static void ctl_alpha1(const aseha_ctl_cfg_t *cfg, int32_t v_d, int32_t r30, dblf_out_t *w,
                       uint32_t *fl)
{
    /* (2 K1/pi) k^2: k^2 Q62 -> Q34 (k < 0.35 m), x Q20 -> Q26; x cos^2 Q30 -> Q26;
     * x xi1 Q31 -> Q29.  xi1 k'/k = r k': Q30 x Q29 -> Q29 */
    const int32_t kq = fx_sat32(fx_mul_rs(w->k, w->k, 28U));
    const int32_t kk1 = fx_sat32(fx_mul_rs(kq, cfg->K1p, 28U));
    const int32_t kk1c = fx_sat32(fx_mul_rs(kk1, w->c2, 30U));
    const int64_t t1 = fx_mul_rs(kk1c, w->xi1, 28U);
    const int64_t t2 = fx_mul_rs(r30, w->k_dot, 30U);
    w->alpha1 = fx_sat32_f((int64_t)v_d - t1 + t2, fl, ASEHA_F_CTL_SAT);
}

/* Start the command filter at its first input, then the tracking error z - alpha_f - v of the
 * next step (xi2 = z2 - alpha1f - v1, xi3 = z3 - alpha2f - v2), saturated; alpha_f and v out. */
static int32_t ctl_error(dblf_filt_t *f, const dblf_comp_t *cp, int32_t alpha, int32_t z,
                         int32_t *af, int32_t *v, uint32_t *fl)
{
    filt_start(f, alpha);
    *af = f->x1;
    *v = cp->v;
    return fx_sat32_f((int64_t)z - (int64_t)*af - (int64_t)*v, fl, ASEHA_F_CTL_SAT);
}

/* ---- eqs. 17 and 21: first command filter and compensator, xi2 and alpha2 (Q22) ---- */
static void ctl_alpha2(dblf_cfbc_t *c, const pabeso_est_t *est, dblf_out_t *w, uint32_t *fl)
{
    const aseha_ctl_cfg_t *cfg = c->cfg;
    int32_t a1f;
    int32_t v1;
    const int32_t xi2 = ctl_error(&c->f1, &c->c1, w->alpha1, est->z[1], &a1f, &v1, fl);
    int64_t s;
    /* all terms in Q49 (each < 2^58), one rounding to Q22 */
    s = fx_scale64((int64_t)c->f1.x2, 27U);                  /* alpha1f', Q22 -> Q49 */
    s -= fx_mul_rs(cfg->c1.rho, v1, 4U);                     /* Q24 x Q29 = Q53 -> Q49 */
    s += fx_scale64((int64_t)a1f - (int64_t)w->alpha1, 20U); /* Q29 -> Q49 */
    s -= fx_scale64((int64_t)w->xi_xi1, 27U);                /* Q22 -> Q49 */
    s -= fx_scale64((int64_t)est->ge2, 27U);                 /* Q22 -> Q49 */
    s -= (int64_t)cfg->K2 * (int64_t)xi2;                    /* Q20 x Q29 = Q49 */
    w->alpha1f = a1f;
    w->alpha1fd = c->f1.x2;
    w->v1 = v1;
    w->xi2 = xi2;
    w->alpha2 = fx_sat32_f(fx_rsr64(s, 27U), fl, ASEHA_F_CTL_SAT);
}

/* ---- eq. 23 and the numerator of eq. 27: second command filter and compensator, xi3, v2'
 * (Q36 m/s^3, int64) ---- */
static void ctl_numerator(dblf_cfbc_t *c, const aseha_terms_t *t, const pabeso_est_t *est,
                          dblf_out_t *w, uint32_t *fl)
{
    const aseha_ctl_cfg_t *cfg = c->cfg;
    int32_t a2f;
    int32_t v2;
    const int32_t xi3 = ctl_error(&c->f2, &c->c2, w->alpha2, est->z[2], &a2f, &v2, fl);
    int64_t num;
    /* numerator in Q36 (every term < 2^58) */
    num = -fx_mul_rs(cfg->K3, xi3, 6U);          /* Q42 -> Q36 */
    num -= fx_mul_rs(t->alpha_h, est->z[1], 8U); /* Q15 x Q29 = Q44 */
    num -= fx_mul_rs(t->beta_h, est->z[2], 11U); /* Q25 x Q22 = Q47 */
    if (cfg->use_dphy != 0U)
    {
        num -= fx_scale64((int64_t)t->d_phy, 16U); /* Q20 -> Q36 */
    }
    num -= fx_scale64((int64_t)est->z[3], 16U); /* Q20 -> Q36 */
    num += fx_scale64((int64_t)c->f2.x2, 20U);  /* alpha2f': Q16 -> Q36 */
    /* v2' = -rho2 v2 + (alpha2f - alpha2) */
    num -= fx_mul_rs(cfg->c2.rho, v2, 10U);                    /* Q46 -> Q36 */
    num += fx_scale64((int64_t)a2f - (int64_t)w->alpha2, 14U); /* Q22 -> Q36 */
    num -= fx_scale64((int64_t)w->xi2, 7U);                    /* Q29 -> Q36 */
    num -= fx_scale64((int64_t)est->ge3, 16U);                 /* Q20 -> Q36 */
    w->alpha2f = a2f;
    w->alpha2fd = c->f2.x2;
    w->v2 = v2;
    w->xi3 = xi3;
    w->num = num;
}

/* ---- eq. 27: u = num / gamma_u(sign num) in nA, current limit ---- */
static void ctl_command(const aseha_ctl_cfg_t *cfg, aseha_model_t *m, aseha_terms_t *t,
                        dblf_out_t *w, uint32_t *fl)
{
    const int64_t num = w->num;
    const int32_t gamma = aseha_model_gamma(m, t, (num >= 0) ? 1 : 0);
    int64_t u_raw;
    int32_t u;
    if (gamma > 0)
    {
        /* |num| <= 2^60 (1.7e7 m/s^3, far beyond u_max gamma_max = 2e5) keeps 4 num < 2^62 */
        const int64_t lim = fx_pow2(60U);
        const int64_t nc = (num > lim) ? lim : ((num < -lim) ? -lim : num);
        u_raw = fx_div_round(fx_scale64(nc, 2U), (int64_t)gamma); /* Q38 / Q38 -> nA */
    }
    else
    {
        u_raw = 0;
        *fl |= ASEHA_F_GAMMA_ZERO;
    }
    if (u_raw > (int64_t)cfg->u_max_nA)
    {
        u = cfg->u_max_nA;
        *fl |= ASEHA_F_U_SAT;
    }
    else if (u_raw < -(int64_t)cfg->u_max_nA)
    {
        u = -cfg->u_max_nA;
        *fl |= ASEHA_F_U_SAT;
    }
    else
    {
        u = (int32_t)u_raw;
    }
    w->gamma = gamma;
    w->u_nA = u;
    w->u_raw_nA = fx_sat32(u_raw);
}

/* ---- advance the compensators and command filters to the next tick ---- */
static void ctl_advance(dblf_cfbc_t *c, const dblf_out_t *w, uint32_t *fl)
{
    const aseha_ctl_cfg_t *cfg = c->cfg;
    const int32_t d1 = fx_sat32_f((int64_t)w->alpha1f - (int64_t)w->alpha1, fl, ASEHA_F_CTL_SAT);
    comp_update(&c->c1, &cfg->c1, d1, fl);
    {
        const int32_t d2 = fx_sat32_f((int64_t)w->alpha2f - (int64_t)w->alpha2, fl,
                                      ASEHA_F_CTL_SAT);
        comp_update(&c->c2, &cfg->c2, d2, fl);
    }
    filt_update(&c->f1, &cfg->f1, w->alpha1, 7U, fl);
    filt_update(&c->f2, &cfg->f2, w->alpha2, 6U, fl);
}

void dblf_cfbc_restart_barrier(dblf_cfbc_t *c, uint32_t tick, int32_t xi1_abs)
{
    const int32_t k2 = fx_sat32(2 * (int64_t)xi1_abs);
    c->k0 = (k2 > c->cfg->k0) ? k2 : c->cfg->k0;
    c->t0_tick = tick;
    c->have_tick = 0U; /* the next step synchronises E = exp(-lambda_c (tick - t0) T) */
    c->E = FX_ONE_Q30;
    c->Er = 0;
}

void dblf_cfbc_step(dblf_cfbc_t *c, const dblf_in_t *in, const pabeso_est_t *est, aseha_model_t *m,
                    aseha_terms_t *t, dblf_out_t *out)
{
    uint32_t fl = 0U;
    int32_t r30;
    /* xi1 = x_L - x_d, Q31 m; every field of out is written by the steps below */
    out->xi1 = fx_sat32_f((int64_t)in->x - (int64_t)in->x_d, &fl, ASEHA_F_CTL_SAT);
    ctl_barrier_k(c, in->tick, in->h, est, out, &fl);
    r30 = ctl_theta_xi(c->cfg, out, &fl);
    ctl_alpha1(c->cfg, in->v_d, r30, out, &fl);
    ctl_alpha2(c, est, out, &fl);
    ctl_numerator(c, t, est, out, &fl);
    ctl_command(c->cfg, m, t, out, &fl);
    /* the outputs are the signals before the filters advance */
    ctl_advance(c, out, &fl);
    out->flags = fl;
}
