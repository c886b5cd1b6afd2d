/**
 * @file    ecu_timing.c
 * @brief   Command ring, echoed delays, delay prediction and the applied input over an
 *          interval (formats and overflow behaviour: ecu_timing.h).
 */
#include "ecu_timing.h"

#include <stddef.h>

#include "fixmath.h"

/* |h b| of one piece is clamped at 2^TIM_HB_PIECE_BITS in Q38 (4096 m/s^2 over one
 * interval; h gamma u_max is < 1 m/s^2 in the envelope) before it is weighted: with
 * n_i < 2^12 the weighted product stays below 2^62 (fx_div_round's precondition). */
#define TIM_HB_PIECE_BITS 50U
/* Longest interval in us that ecu_timing_hb() weights (h < 2^-8 s). */
#define TIM_LEN_MAX ((int64_t)4095)

int64_t ecu_timing_diff(uint32_t a, uint32_t b)
{
    const uint32_t d = a - b;
    int64_t r;
    if (d > 0x80000000U)
    {
        r = (int64_t)d - fx_pow2(32U);
    }
    else
    {
        r = (int64_t)d;
    }
    return r;
}

static int32_t tim_sat_us(int64_t v)
{
    return fx_sat32(v);
}

static ecu_cmd_t *tim_at(ecu_timing_t *t, uint32_t i)
{
    return &t->c[(t->head + i) % ECU_RING];
}

static const ecu_cmd_t *tim_at_c(const ecu_timing_t *t, uint32_t i)
{
    return &t->c[(t->head + i) % ECU_RING];
}

void ecu_timing_init(ecu_timing_t *t, const aseha_timing_cfg_t *cfg)
{
    t->cfg = cfg;
    ecu_timing_reset(t);
}

void ecu_timing_reset(ecu_timing_t *t)
{
    uint32_t i;
    for (i = 0U; i < ECU_RING; i++)
    {
        t->c[i].src = 0U;
        t->c[i].u_nA = 0;
        t->c[i].r_us = 0U;
        t->c[i].d_us = 0;
        t->c[i].measured = 0U;
    }
    t->head = 0U;
    t->n = 0U;
    t->pa_k = 0U;
    t->pa_valid = 0U;
}

/* The newest measured command, or NULL. */
static const ecu_cmd_t *tim_newest_measured(const ecu_timing_t *t)
{
    const ecu_cmd_t *m = NULL;
    uint32_t i = t->n;
    while ((m == NULL) && (i > 0U))
    {
        i--;
        if (tim_at_c(t, i)->measured != 0U)
        {
            m = tim_at_c(t, i);
        }
    }
    return m;
}

/* dhat from the newest measured command m (NULL: none), compensation on */
static int32_t tim_dhat(const aseha_timing_cfg_t *cfg, const ecu_cmd_t *m, uint32_t src,
                        uint32_t r_us)
{
    int32_t d;
    if (m == NULL)
    {
        d = cfg->d0_us;
    }
    else
    {
        /* |terms| < 2^31 each, the slot term < 2^31 x 3900: the sum fits int64 */
        const int64_t v = (int64_t)m->d_us + ecu_timing_diff(r_us, m->r_us)
                          - (ecu_timing_diff(src, m->src) * (int64_t)cfg->T_us);
        d = (v < 0) ? 0 : tim_sat_us(v);
    }
    return d;
}

int32_t ecu_timing_dhat(const ecu_timing_t *t, uint32_t src, uint32_t r_us)
{
    const aseha_timing_cfg_t *cfg = t->cfg;
    int32_t d = 0;
    if (cfg->delay_comp != 0U)
    {
        d = tim_dhat(cfg, tim_newest_measured(t), src, r_us);
    }
    return d;
}

void ecu_timing_echo(ecu_timing_t *t, uint32_t k, uint32_t src, uint32_t age_valid, uint32_t age_us)
{
    const aseha_timing_cfg_t *cfg = t->cfg;
    const int64_t T = (int64_t)cfg->T_us;
    t->pa_valid = 0U;
    if (cfg->delay_comp != 0U)
    {
        uint32_t i;
        if (age_valid != 0U)
        {
            uint32_t found = 0U;
            for (i = 0U; (i < t->n) && (found == 0U); i++)
            {
                ecu_cmd_t *c = tim_at(t, i);
                if (c->src == src)
                {
                    c->d_us = tim_sat_us((ecu_timing_diff(k, c->src) * T) - (int64_t)age_us);
                    c->measured = 1U;
                    found = 1U;
                }
            }
        }
        const ecu_cmd_t *m = tim_newest_measured(t);
        for (i = 0U; i < t->n; i++)
        {
            ecu_cmd_t *c = tim_at(t, i);
            if (c->measured == 0U)
            {
                int32_t d = tim_dhat(cfg, m, c->src, c->r_us);
                if (ecu_timing_diff(c->src, src) > 0)
                {
                    /* newer than the command in effect at s_k: not applied yet */
                    const int32_t lo = tim_sat_us((ecu_timing_diff(k, c->src) * T) + 1);
                    d = (d < lo) ? lo : d;
                }
                c->d_us = d;
            }
        }
    }
}

void ecu_timing_add(ecu_timing_t *t, uint32_t src, int32_t u_nA, uint32_t r_us, int32_t d_us)
{
    ecu_cmd_t *c;
    t->pa_valid = 0U;
    if (t->n == ECU_RING)
    {
        t->head = (t->head + 1U) % ECU_RING; /* drop the oldest */
        t->n--;
    }
    c = tim_at(t, t->n);
    c->src = src;
    c->u_nA = u_nA;
    c->r_us = r_us;
    if (t->cfg->delay_comp != 0U)
    {
        c->d_us = d_us;
        c->measured = 0U;
    }
    else
    {
        c->d_us = 0;
        c->measured = 1U;
    }
    t->n++;
}

static void seg_push(ecu_segments_t *seg, int64_t len, int32_t u)
{
    if (seg->n < ECU_SEG_MAX)
    {
        seg->len_us[seg->n] = tim_sat_us(len);
        seg->u_nA[seg->n] = u;
        seg->n++;
    }
}

/* the FIFO apply times relative to s_k (ecu_timing_prepare) */
static void tim_apply_times(const ecu_timing_t *t, uint32_t k, int64_t pa[ECU_RING])
{
    const int64_t T = (int64_t)t->cfg->T_us;
    int64_t prev = 0;
    uint32_t i;
    for (i = 0U; i < t->n; i++)
    {
        const ecu_cmd_t *c = tim_at_c(t, i);
        int64_t p = (ecu_timing_diff(c->src, k) * T) + (int64_t)c->d_us;
        if ((i > 0U) && (p < prev))
        {
            p = prev; /* in the order they were sent */
        }
        pa[i] = p;
        prev = p;
    }
}

void ecu_timing_prepare(ecu_timing_t *t, uint32_t k)
{
    tim_apply_times(t, k, t->pa);
    t->pa_k = k;
    t->pa_valid = 1U;
}

static void tim_segments(const ecu_timing_t *t, uint32_t k, int32_t t0_us, int32_t t1_us,
                         ecu_segments_t *seg)
{
    const int64_t t0 = (int64_t)t0_us;
    const int64_t t1 = (int64_t)t1_us;
    seg->n = 0U;
    if (t->n == 0U)
    {
        seg_push(seg, t1 - t0, 0);
    }
    else
    {
        int64_t local[ECU_RING];
        const int64_t *pa = t->pa;
        uint32_t i = t->n;
        int32_t u_cur;
        int64_t ta = t0;
        if ((t->pa_valid == 0U) || (t->pa_k != k))
        {
            tim_apply_times(t, k, local);
            pa = local;
        }
        /* pa is non-decreasing: the commands in effect by t0 are a prefix; the last of them
         * (or, before the first command, its value) is the input at t0 */
        while ((i > 0U) && (pa[i - 1U] > t0))
        {
            i--;
        }
        u_cur = (i > 0U) ? tim_at_c(t, i - 1U)->u_nA : tim_at_c(t, 0U)->u_nA;
        while ((i < t->n) && (pa[i] < t1))
        {
            if (pa[i] > ta)
            {
                seg_push(seg, pa[i] - ta, u_cur);
            }
            u_cur = tim_at_c(t, i)->u_nA;
            ta = pa[i];
            i++;
        }
        seg_push(seg, t1 - ta, u_cur);
    }
}

void ecu_timing_segments(const ecu_timing_t *t, uint32_t k, int32_t t0_us, int32_t t1_us,
                         ecu_segments_t *seg)
{
    tim_segments(t, k, t0_us, t1_us, seg);
}

/* h gamma(u) u: (Q39 x Q38 -> Q46, saturated) x Q0 -> Q38, as pabeso_propagate() */
static int64_t tim_hgu(int32_t h_q39, aseha_model_t *m, aseha_terms_t *terms, int32_t u)
{
    const int32_t g = aseha_model_gamma_of(m, terms, u);
    const int32_t hg = fx_sat32(fx_mul_rs(h_q39, g, 31U));
    return fx_mul_rs(hg, u, 8U);
}

int64_t ecu_timing_hb(const ecu_timing_t *t, uint32_t k, int32_t t0_us, int32_t t1_us,
                      int32_t h_q39, aseha_model_t *m, aseha_terms_t *terms)
{
    ecu_segments_t seg;
    int64_t acc = 0;
    tim_segments(t, k, t0_us, t1_us, &seg);
    if (seg.n == 1U)
    {
        acc = tim_hgu(h_q39, m, terms, seg.u_nA[0]);
    }
    else
    {
        const int64_t len = (int64_t)t1_us - (int64_t)t0_us;
        const int64_t den = (len < 1) ? 1 : ((len > TIM_LEN_MAX) ? TIM_LEN_MAX : len);
        const int64_t pmax = fx_pow2(TIM_HB_PIECE_BITS);
        uint32_t i;
        for (i = 0U; i < seg.n; i++)
        {
            const int64_t p = tim_hgu(h_q39, m, terms, seg.u_nA[i]);
            const int64_t pc = (p > pmax) ? pmax : ((p < -pmax) ? -pmax : p);
            const int64_t n = (int64_t)seg.len_us[i]; /* 1 .. len */
            const int64_t nc = (n > den) ? den : n;
            acc += fx_div_round(pc * nc, den);
        }
    }
    return acc + fx_mul_rs(h_q39, terms->d_phy, 21U);
}
