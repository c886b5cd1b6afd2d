/**
 * @file    ecu.c
 * @brief   The delay-aware ECU task (see ecu.h).
 */
#include "ecu.h"

#include <string.h>

#include "fixmath.h"

/* 2^31 / 1e9 in Q29: round(2.147483648 * 2^29). */
#define ECU_NM_TO_Q31_Q29 ((int32_t)1152921505)
/* 1 s in us. */
#define ECU_US_PER_S ((int64_t)1000000)

/* |x_nm| <= 2^31: |product| < 2^62; Q0 x Q29 -> Q31 (>> 29), saturated */
static int32_t ecu_nm_to_q31(int32_t x_nm)
{
    return fx_sat32(fx_mul_rs(x_nm, ECU_NM_TO_Q31_Q29, 29U));
}

int32_t ecu_x_nm_to_q31(int32_t x_nm)
{
    return ecu_nm_to_q31(x_nm);
}

static void ecu_do_reset(ecu_t *e, const int32_t z0[4])
{
    aseha_model_reset(&e->model);
    pabeso_reset(&e->obs, z0);
    dblf_cfbc_reset(&e->ctl);
    ecu_timing_reset(&e->tim);
    fast_est_reset(&e->fe, z0);
    (void)memset(&e->terms, 0, sizeof(e->terms));
    (void)memset(&e->est, 0, sizeof(e->est));
    (void)memset(&e->ctl_out, 0, sizeof(e->ctl_out));
    e->eps = 0;
    e->k_last = 0U;
    e->have_k = 0U;
    e->have_terms = 0U;
    e->misses = 0U;
    e->good = 0U;
    e->restart = 0U;
    e->mode = (e->cfg_ok != 0U) ? ECU_MODE_INIT : ECU_MODE_FAULT;
}

void ecu_init(ecu_t *e, const aseha_config_t *cfg)
{
    const int32_t z0[4] = {0, 0, 0, 0};
    e->cfg = cfg;
    if (cfg->version == ASEHA_CONFIG_VERSION)
    {
        e->cfg_ok = 1U;
    }
    else
    {
        e->cfg_ok = 0U;
    }
    aseha_model_init(&e->model, &cfg->model);
    pabeso_init(&e->obs, &cfg->obs);
    dblf_cfbc_init(&e->ctl, &cfg->ctl);
    ecu_timing_init(&e->tim, &cfg->tim);
    fast_est_init(&e->fe, &cfg->tim);
    ecu_do_reset(e, z0);
}

void ecu_reset(ecu_t *e, const int32_t z0[4])
{
    ecu_do_reset(e, z0);
}

/* Flags bit when v lies outside [lo, hi]; returns 1 when inside. */
static uint32_t ecu_in_range(int32_t v, int32_t lo, int32_t hi, uint32_t *fl, uint32_t bit)
{
    uint32_t ok = 1U;
    if ((v < lo) || (v > hi))
    {
        *fl |= bit;
        ok = 0U;
    }
    return ok;
}

static uint32_t ecu_sat_inc(uint32_t n)
{
    return (n == UINT32_MAX) ? n : (n + 1U);
}

/* Step length in us -> Q39 s (exact T for a full period), len <= T_us < 3906 */
static int32_t ecu_us_to_q39(const aseha_config_t *cfg, int32_t len_us)
{
    int32_t h;
    if (len_us == cfg->tim.T_us)
    {
        h = cfg->obs.h;
    }
    else
    {
        h = fx_sat32(fx_div_round(fx_scale64((int64_t)len_us, 39U), ECU_US_PER_S));
    }
    return h;
}

/* 2. PABESO and the fast estimator from the last release's slot to slot k */
static void ecu_time_update(ecu_t *e, uint32_t k, uint32_t *fl)
{
    const aseha_config_t *cfg = e->cfg;
    const int64_t gap = ecu_timing_diff(k, e->k_last);
    const int32_t T = cfg->tim.T_us;
    if (gap > 0)
    {
        /* the period of the last release holds its innovation; a gap longer than ECU_GAP_MAX
         * advances only the last ECU_GAP_MAX periods, without innovation */
        uint32_t held_first;
        uint32_t steps;
        uint32_t i;
        if (gap > (int64_t)ECU_GAP_MAX)
        {
            held_first = 0U;
            steps = ECU_GAP_MAX;
            *fl |= ASEHA_F_SLOT_GAP;
        }
        else
        {
            held_first = 1U;
            steps = (uint32_t)gap;
        }
        for (i = 0U; i < steps; i++)
        {
            /* period [s_j, s_j+1] relative to s_k: t0 = -(steps - i) T (>= -32 x 3906) */
            const uint32_t back = steps - i;
            const int32_t t0 = -((int32_t)back * T);
            const int64_t hb = ecu_timing_hb(&e->tim, k, t0, t0 + T, cfg->obs.h, &e->model,
                                             &e->terms);
            const int32_t z4 = e->obs.z[3];
            uint32_t held = 0U;
            if (i == 0U)
            {
                held = held_first;
            }
            pabeso_advance(&e->obs, &e->terms, hb, held);
            fast_est_step(&e->fe, &e->terms, (held != 0U) ? e->eps : 0, hb, z4, cfg->obs.h);
        }
        *fl |= e->obs.flags | e->fe.flags;
    }
}

/* 4. the mode machine (firmware/README.md, "Mode machine") */
static void ecu_modes(ecu_t *e, uint32_t sample)
{
    const aseha_timing_cfg_t *tc = &e->cfg->tim;
    if (sample != 0U)
    {
        e->misses = 0U;
        e->good = ecu_sat_inc(e->good);
        if (e->mode != ECU_MODE_FAULT)
        {
            e->mode = ECU_MODE_RUN;
        }
        else if (e->good >= tc->m_recover)
        {
            e->mode = ECU_MODE_RUN;
            e->restart = 1U;
        }
        else
        {
            /* FAULT: counting good samples */
        }
    }
    else
    {
        e->good = 0U;
        e->misses = ecu_sat_inc(e->misses);
        if (e->mode != ECU_MODE_FAULT)
        {
            e->mode = (e->misses >= tc->n_fault) ? ECU_MODE_FAULT : ECU_MODE_DEGRADED;
        }
    }
}

/* The controller's view at s_k + H: y, reference and the estimate it acts on. */
typedef struct
{
    int32_t y;       /**< Q31 m */
    int32_t x_d;     /**< Q31 m */
    int32_t v_d;     /**< Q29 m/s */
    int32_t h36;     /**< Q36 s horizon */
    pabeso_est_t ce; /**< z replaced by the prediction for H > 0 */
} ecu_view_t;

/* 5. H > 0: the fast estimator predicted to s_k + H, the reference extrapolated to it */
static void ecu_predict(ecu_t *e, const ecu_in_t *in, int32_t H, ecu_view_t *v, uint32_t *fl)
{
    const aseha_config_t *cfg = e->cfg;
    const int32_t T = (cfg->tim.T_us > 0) ? cfg->tim.T_us : 1; /* generated: >= 1 */
    const int32_t n_sub = (H + T - 1) / T;                     /* ceil(H / T) >= 1 */
    const uint32_t n = (uint32_t)n_sub;
    const int32_t z4 = e->est.z[3];
    int32_t xp[3];
    uint32_t i;
    int64_t in3;
    int64_t in2;
    int64_t t2;
    xp[0] = e->fe.x[0];
    xp[1] = e->fe.x[1];
    xp[2] = e->fe.x[2];
    for (i = 0U; i < n; i++)
    {
        /* sub-step [i H / n, (i + 1) H / n] (floors), <= T us */
        const int32_t t0 = (int32_t)(((int64_t)i * (int64_t)H) / (int64_t)n);
        const int32_t t1 = (int32_t)((((int64_t)i + 1) * (int64_t)H) / (int64_t)n);
        const int32_t h39 = ecu_us_to_q39(cfg, t1 - t0);
        const int32_t eps = (t0 < T) ? e->eps : 0;
        const int64_t hb = ecu_timing_hb(&e->tim, in->k, t0, t1, h39, &e->model, &e->terms);
        fast_est_rk4(&e->fe.g, &e->terms, xp, eps, hb, z4, h39, xp, fl);
    }
    /* h in Q36 s: H 2^36 / 1e6 rounded (H < 31.25 ms: < 2^31) */
    v->h36 = fx_sat32(fx_div_round(fx_scale64((int64_t)H, 36U), ECU_US_PER_S));
    /* x_d + h (v_d + h (a_d / 2 + h j_d / 6)):  a_d/2 Q22 -> Q40 (x 2^17), h j_d Q56 / 6 ->
     * Q40; x h -> Q45 (96-bit product, rounded), + v_d (Q29 -> Q45); x h -> Q31 */
    in3 = fx_scale64((int64_t)in->a_d, 17U)
          + fx_div_round((int64_t)v->h36 * (int64_t)in->j_d, (int64_t)6 * fx_pow2(16U));
    t2 = fx_scale64((int64_t)in->v_d, 16U) + fx_mul64x32(in3, v->h36, 31U);
    v->x_d = fx_sat32_f((int64_t)in->x_d + fx_mul64x32(t2, v->h36, 50U), fl, ASEHA_F_CTL_SAT);
    /* v_d + h (a_d + h j_d / 2): a_d Q22 -> Q40, h j_d Q56 -> Q40 (/2); x h -> Q29 */
    in2 = fx_scale64((int64_t)in->a_d, 18U) + fx_rsr64((int64_t)v->h36 * (int64_t)in->j_d, 17U);
    v->v_d = fx_sat32_f((int64_t)in->v_d + fx_mul64x32(in2, v->h36, 47U), fl, ASEHA_F_CTL_SAT);
    v->y = xp[0];
    v->ce.z[0] = xp[0];
    v->ce.z[1] = xp[1];
    v->ce.z[2] = xp[2];
}

/* The task proper (configuration checked, a sample seen at some point). */
static void ecu_run(ecu_t *e, const ecu_in_t *in, uint32_t sample, uint32_t fl_in, ecu_out_t *out)
{
    const aseha_config_t *cfg = e->cfg;
    const uint32_t k = in->k;
    uint32_t fl = fl_in;
    int32_t x = 0;
    int32_t H;
    int32_t u;
    int32_t xi1;
    ecu_view_t v;
    uint32_t i;
    /* 1. echo */
    if ((cfg->tim.delay_comp != 0U) && (in->echo_valid != 0U))
    {
        ecu_timing_echo(&e->tim, k, in->echo_src, in->echo_age_valid, in->echo_age_us);
    }
    ecu_timing_prepare(&e->tim, k);
    /* 2. time update to s_k */
    if (e->have_k != 0U)
    {
        ecu_time_update(e, k, &fl);
    }
    e->k_last = k;
    e->have_k = 1U;
    /* 3. the sample, or the bridge */
    if (sample != 0U)
    {
        x = ecu_nm_to_q31(in->x_L_nm);
        aseha_model_base(&e->model, x, in->p_p_pa, in->p_r_pa, &e->terms);
        pabeso_estimate(&e->obs, x, in->p_p_pa, in->p_r_pa, &e->est);
        e->eps = fx_sat32_f((int64_t)x - (int64_t)e->fe.x[0], &fl, ASEHA_F_OBS_SAT);
        fast_est_set_terms(&e->fe, &e->terms);
        e->have_terms = 1U;
    }
    else
    {
        pabeso_bridge(&e->obs, &e->est);
        e->eps = 0;
    }
    /* 4. modes */
    ecu_modes(e, sample);
    /* 5. horizon and the controller's view */
    H = ecu_timing_dhat(&e->tim, k, in->r_us);
    if (H > cfg->tim.h_max_us)
    {
        H = cfg->tim.h_max_us;
        fl |= ASEHA_F_H_MAX;
    }
    v.ce = e->est;
    if (H > 0)
    {
        ecu_predict(e, in, H, &v, &fl);
    }
    else
    {
        v.y = (sample != 0U) ? x : e->est.z[0];
        v.x_d = in->x_d;
        v.v_d = in->v_d;
        v.h36 = 0;
    }
    xi1 = fx_sat32_f((int64_t)v.y - (int64_t)v.x_d, &fl, ASEHA_F_CTL_SAT);
    /* 6. command */
    if (e->mode == ECU_MODE_FAULT)
    {
        u = cfg->tim.u_safe_nA;
        out->u_raw_nA = u;
        out->k = 0;
        out->gamma = 0;
    }
    else
    {
        dblf_in_t ci;
        if (e->restart != 0U)
        {
            dblf_cfbc_reset(&e->ctl);
            dblf_cfbc_restart_barrier(&e->ctl, k, (xi1 < 0) ? fx_sat32(-(int64_t)xi1) : xi1);
            e->restart = 0U;
            fl |= ASEHA_F_RESTART;
        }
        ci.tick = k;
        ci.x = v.y;
        ci.x_d = v.x_d;
        ci.v_d = v.v_d;
        ci.h = v.h36;
        dblf_cfbc_step(&e->ctl, &ci, &v.ce, &e->model, &e->terms, &e->ctl_out);
        u = e->ctl_out.u_nA;
        xi1 = e->ctl_out.xi1;
        out->u_raw_nA = e->ctl_out.u_raw_nA;
        out->k = e->ctl_out.k;
        out->gamma = e->ctl_out.gamma;
        fl |= e->ctl_out.flags;
    }
    /* 7. history */
    ecu_timing_add(&e->tim, k, u, in->r_us, H);
    fl |= e->est.flags;
    out->u_nA = u;
    out->xi1 = xi1;
    for (i = 0U; i < 4U; i++)
    {
        out->z[i] = e->est.z[i];
    }
    out->w = e->est.w;
    out->w_d = e->est.w_d;
    out->P_L = e->est.P_L;
    out->mode = e->mode;
    out->horizon_us = (uint32_t)H;
    out->flags = fl;
}

void ecu_step(ecu_t *e, const ecu_in_t *in, ecu_out_t *out)
{
    const aseha_config_t *cfg = e->cfg;
    uint32_t fl = 0U;
    uint32_t sample = 0U;
    if (in->have_sample != 0U)
    {
        const uint32_t ok_x = ecu_in_range(in->x_L_nm, -cfg->x_max_nm, cfg->x_max_nm, &fl,
                                           ASEHA_F_XL_RANGE);
        const uint32_t ok_p = ecu_in_range(in->p_p_pa, 0, cfg->p_max_pa, &fl, ASEHA_F_PP_RANGE);
        const uint32_t ok_r = ecu_in_range(in->p_r_pa, 0, cfg->p_max_pa, &fl, ASEHA_F_PR_RANGE);
        sample = ok_x & ok_p & ok_r;
    }
    if (sample == 0U)
    {
        fl |= ASEHA_F_BRIDGED;
    }
    if (e->cfg_ok == 0U)
    {
        /* wrong configuration layout: command nothing */
        (void)memset(out, 0, sizeof(*out));
        out->mode = ECU_MODE_FAULT;
        out->flags = fl;
    }
    else if ((sample == 0U) && (e->have_terms == 0U))
    {
        /* no sample yet: nothing to estimate from; the safe command, mode INIT */
        (void)memset(out, 0, sizeof(*out));
        out->u_nA = cfg->tim.u_safe_nA;
        out->u_raw_nA = cfg->tim.u_safe_nA;
        out->mode = e->mode;
        out->flags = fl;
    }
    else
    {
        ecu_run(e, in, sample, fl, out);
    }
}

uint32_t ecu_abi_size(uint32_t which)
{
    static const uint32_t sizes[13] = {
        (uint32_t)sizeof(aseha_config_t), (uint32_t)sizeof(ecu_t),
        (uint32_t)sizeof(ecu_in_t),       (uint32_t)sizeof(ecu_out_t),
        (uint32_t)sizeof(aseha_terms_t),  (uint32_t)sizeof(pabeso_t),
        (uint32_t)sizeof(pabeso_est_t),   (uint32_t)sizeof(dblf_cfbc_t),
        (uint32_t)sizeof(dblf_out_t),     (uint32_t)sizeof(dblf_in_t),
        (uint32_t)sizeof(ecu_timing_t),   (uint32_t)sizeof(ecu_segments_t),
        (uint32_t)sizeof(fast_est_t)};
    return (which < 13U) ? sizes[which] : 0U;
}
