/*
 * test_timing.c - plain-C tests of the delay-aware parts of the ECU task (ecu_timing.c,
 * fast_est.c, the mode machine and the barrier restart of ecu.c / dblf_cfbc.c), run under
 * -fsanitize=undefined,address by `make -C firmware test`.
 *
 * 1. The command ring keeps the newest ECU_RING commands (it wraps).
 * 2. dhat = d_m + (r - r_m) - (src - src_m) T with release times and slots that wrap modulo
 *    2^32, clamped at 0; d0 before a measurement; 0 with compensation off.
 * 3. The echo measures d = (k - src) T - age; an unmeasured command newer than the echoed
 *    one is "not applied yet": d >= (k - src) T + 1.
 * 4. Pieces of the applied command and h b_avg against a hand computation (in double).
 * 5. The fast estimator's gains against the closed form, one RK4 step against a double RK4.
 * 6. The mode machine: INIT -> RUN on the first sample; RUN -> DEGRADED on a bridged slot and
 *    back on a sample; n_fault bridged slots -> FAULT (u = u_safe, the controller does not
 *    run); a bridged slot in FAULT clears the good count; m_recover samples -> RUN with the
 *    controller and the barrier restarted (k0' = max(k0, 2 |xi1|), the decay from that slot).
 * 7. The counters saturate at UINT32_MAX.
 * 8. The horizon: d0 before an echo, the echoed constant delay after it, 0 without
 *    compensation.
 * Last line: "timing: N passed, 0 failed".  Uses double for the reference values only.
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "aseha_config.h"
#include "ecu.h"
#include "ecu_timing.h"
#include "fast_est.h"
#include "fixmath.h"

#include "test_check.h"

/* Equality of two integers, both printed on failure. */
#define CHECK_EQ(a, b)                                                                        \
    check(((long long)(a) == (long long)(b)) ? 1 : 0, #a " == " #b, __LINE__, (long long)(a), \
          (long long)(b))

static aseha_timing_cfg_t tim_cfg(uint32_t comp)
{
    aseha_timing_cfg_t c = aseha_config_default.tim;
    c.delay_comp = comp;
    c.T_us = 1000;
    c.d0_us = 500;
    return c;
}

static void test_ring_wraps(void)
{
    static ecu_timing_t t;
    const aseha_timing_cfg_t c = tim_cfg(1U);
    uint32_t i;
    ecu_timing_init(&t, &c);
    for (i = 0U; i < 20U; i++)
    {
        ecu_timing_add(&t, i, (int32_t)i * 10, i * 1000U, 500);
    }
    CHECK_EQ(t.n, ECU_RING);
    CHECK_EQ(t.c[t.head].src, 4U);                               /* oldest kept */
    CHECK_EQ(t.c[(t.head + ECU_RING - 1U) % ECU_RING].src, 19U); /* newest */
    CHECK_EQ(t.c[(t.head + 5U) % ECU_RING].u_nA, 90);
    CHECK_EQ(t.c[t.head].measured, 0U);
    ecu_timing_reset(&t);
    CHECK_EQ(t.n, 0U);
}

static void test_dhat_wraps(void)
{
    static ecu_timing_t t;
    aseha_timing_cfg_t c = tim_cfg(1U);
    const uint32_t r_m = 0xFFFFFF00U; /* 256 us before the clock wraps */
    ecu_timing_init(&t, &c);
    CHECK_EQ(ecu_timing_dhat(&t, 5U, 123U), 500); /* nothing measured: d0 */
    ecu_timing_add(&t, 0xFFFFFFFFU, 1000, r_m, 500);
    /* the sample of slot 1 (two slots after 0xFFFFFFFF) names it, applied 1300 us before s_1:
     * d = 2 T - 1300 = 700 */
    ecu_timing_echo(&t, 1U, 0xFFFFFFFFU, 1U, 1300U);
    CHECK_EQ(t.c[t.head].measured, 1U);
    CHECK_EQ(t.c[t.head].d_us, 700);
    /* a command for slot 1, released 2000 us after r_m (the clock wrapped):
     * 700 + 2000 - 2 T = 700 */
    CHECK_EQ(ecu_timing_dhat(&t, 1U, r_m + 2000U), 700);
    /* released early: 700 + 500 - 2000 < 0 -> 0 */
    CHECK_EQ(ecu_timing_dhat(&t, 1U, r_m + 500U), 0);
    /* later slot, later release: 700 + 10500 - 10 T = 1200 */
    CHECK_EQ(ecu_timing_dhat(&t, 9U, r_m + 10500U), 1200);
    CHECK_EQ(ecu_timing_diff(1U, 0xFFFFFFFFU), 2);
    CHECK_EQ(ecu_timing_diff(0xFFFFFFFFU, 1U), -2);
    CHECK_EQ(ecu_timing_diff(0x80000000U, 0U), 2147483648LL);
    c.delay_comp = 0U;
    CHECK_EQ(ecu_timing_dhat(&t, 9U, r_m + 10500U), 0);
}

static void test_echo_not_yet_applied(void)
{
    static ecu_timing_t t;
    const aseha_timing_cfg_t c = tim_cfg(1U);
    ecu_timing_init(&t, &c);
    ecu_timing_add(&t, 10U, 1, 10000U, 500);
    ecu_timing_add(&t, 11U, 2, 10000U, 500); /* released at the same time as 10 */
    ecu_timing_add(&t, 12U, 3, 13000U, 500);
    /* sample of slot 12: command 10 in effect for 200 us: d10 = 2 T - 200 = 1800 */
    ecu_timing_echo(&t, 12U, 10U, 1U, 200U);
    CHECK_EQ(t.c[0].d_us, 1800);
    /* 11: dhat = 1800 + 0 - T = 800, but not applied at s_12: >= (12 - 11) T + 1 = 1001 */
    CHECK_EQ(t.c[1].d_us, 1001);
    CHECK_EQ(t.c[1].measured, 0U);
    /* 12: dhat = 1800 + 3000 - 2 T = 2800 (>= 1) */
    CHECK_EQ(t.c[2].d_us, 2800);
    /* an echo without an age measures nothing but re-predicts with the same rule */
    ecu_timing_reset(&t);
    ecu_timing_add(&t, 10U, 1, 10000U, 0);
    ecu_timing_add(&t, 11U, 2, 10000U, 0);
    ecu_timing_echo(&t, 12U, 10U, 0U, 0U);
    CHECK_EQ(t.c[0].measured, 0U);
    CHECK_EQ(t.c[0].d_us, 500); /* d0 */
    CHECK_EQ(t.c[1].d_us, 1001);
}

/* h b_avg in double: sum_i n_i/len h gamma(u_i) u_i + h d_phy, in Q38 */
static double hb_ref(const ecu_segments_t *s, double h, const aseha_terms_t *tm, double len)
{
    double acc = 0.0;
    uint32_t i;
    for (i = 0U; i < s->n; i++)
    {
        const double g = ldexp((double)((s->u_nA[i] >= 0) ? tm->gamma_pos : tm->gamma_neg), -38);
        acc += ((double)s->len_us[i] / len) * h * g * (double)s->u_nA[i];
    }
    acc += h * ldexp((double)tm->d_phy, -20);
    return ldexp(acc, 38);
}

static void test_segments_and_b_avg(void)
{
    static ecu_timing_t t;
    static aseha_model_t m;
    const aseha_timing_cfg_t c = tim_cfg(1U);
    ecu_segments_t s;
    aseha_terms_t tm;
    const int32_t h = aseha_config_default.obs.h; /* T in Q39 */
    const double hd = ldexp((double)h, -39);
    int64_t hb;
    double want;
    (void)memset(&tm, 0, sizeof tm);
    tm.gamma_pos = 1000000000; /* 3.6e-3 (m/s^3)/nA */
    tm.gamma_neg = 700000000;
    tm.valid = ASEHA_TERMS_GPOS | ASEHA_TERMS_GNEG;
    tm.d_phy = -52428800; /* -50 m/s^3 */
    aseha_model_init(&m, &aseha_config_default.model);
    ecu_timing_init(&t, &c);
    /* empty ring: one piece of u = 0, h b = h d_phy */
    ecu_timing_segments(&t, 2U, -1000, 0, &s);
    CHECK_EQ(s.n, 1U);
    CHECK_EQ(s.u_nA[0], 0);
    hb = ecu_timing_hb(&t, 2U, -1000, 0, h, &m, &tm);
    CHECK(fabs((double)hb - hb_ref(&s, hd, &tm, 1000.0)) <= 1.0);
    /* command 0 (u = 1000 nA) applied at s_0, command 1 (-2000 nA) at s_1 + 400 us:
     * over [s_1, s_2]: 400 us of 1000 nA, 600 us of -2000 nA */
    ecu_timing_add(&t, 0U, 1000, 0U, 0);
    ecu_timing_add(&t, 1U, -2000, 1000U, 400);
    ecu_timing_segments(&t, 2U, -1000, 0, &s);
    CHECK_EQ(s.n, 2U);
    CHECK_EQ(s.len_us[0], 400);
    CHECK_EQ(s.u_nA[0], 1000);
    CHECK_EQ(s.len_us[1], 600);
    CHECK_EQ(s.u_nA[1], -2000);
    hb = ecu_timing_hb(&t, 2U, -1000, 0, h, &m, &tm);
    want = hd * (0.4 * ldexp(1e9, -38) * 1000.0 + 0.6 * ldexp(7e8, -38) * -2000.0 - 50.0);
    CHECK(fabs(ldexp((double)hb, -38) - want) <= ldexp(3.0, -38));
    CHECK(fabs((double)hb - hb_ref(&s, hd, &tm, 1000.0)) <= 3.0);
    /* before the first command: its value; one piece: bit for bit pabeso_propagate()'s term */
    ecu_timing_segments(&t, 2U, -3000, -2000, &s);
    CHECK_EQ(s.n, 1U);
    CHECK_EQ(s.u_nA[0], 1000);
    hb = ecu_timing_hb(&t, 2U, -3000, -2000, h, &m, &tm);
    {
        const int32_t hg = fx_sat32(fx_mul_rs(h, tm.gamma_pos, 31U));
        CHECK(hb == (fx_mul_rs(hg, 1000, 8U) + fx_mul_rs(h, tm.d_phy, 21U)));
    }
    /* FIFO: a command predicted to act before its predecessor acts with it */
    ecu_timing_add(&t, 2U, 5000, 2000U, -900); /* p = -900 < -600 -> -600 */
    ecu_timing_segments(&t, 2U, -1000, 0, &s);
    CHECK_EQ(s.n, 2U);
    CHECK_EQ(s.len_us[1], 600);
    CHECK_EQ(s.u_nA[1], 5000);
    /* a sub-step of the prediction (length 500 us, the Q39 h of 500 us) */
    ecu_timing_segments(&t, 2U, -800, -300, &s);
    CHECK_EQ(s.n, 2U);
    hb = ecu_timing_hb(&t, 2U, -800, -300, h / 2, &m, &tm);
    CHECK(fabs((double)hb - hb_ref(&s, ldexp((double)(h / 2), -39), &tm, 500.0)) <= 3.0);
}

static void test_fast_est(void)
{
    const aseha_timing_cfg_t c = aseha_config_default.tim; /* p = 300 rad/s */
    aseha_terms_t tm;
    fast_est_gains_t g;
    const double p = 300.0;
    const double al = -25000.0;
    const double be = -10.0;
    double l1;
    double l2;
    double l3;
    (void)memset(&tm, 0, sizeof tm);
    tm.alpha_h = (int32_t)lround(ldexp(al, 15));
    tm.beta_h = (int32_t)lround(ldexp(be, 25));
    fast_est_gains(&c, &tm, &g);
    l1 = 3.0 * p + be;
    l2 = 3.0 * p * p + al + be * l1;
    l3 = p * p * p + be * l2 + al * l1;
    CHECK(fabs(ldexp((double)g.l1, -19) - l1) <= ldexp(1.0, -19));
    CHECK(fabs(ldexp((double)g.l2, -10) - l2) <= ldexp(1.0, -10));
    CHECK(fabs(ldexp((double)g.l3, -2) - l3) <= ldexp(1.0, -2));
    {
        /* one RK4 step of 1 ms from (1 mm, 0.1 m/s, 2 m/s^2), eps = 10 um, b + z4 = 30 m/s^3 */
        const double h = 1e-3;
        const double x0[3] = {1e-3, 0.1, 2.0};
        const double eps = 1e-5;
        const double bz = 30.0;
        double k[4][3];
        double xs[3];
        double want[3];
        int32_t xq[3];
        int32_t xo[3];
        uint32_t fl = 0U;
        int s;
        int i;
        xq[0] = (int32_t)lround(ldexp(x0[0], 31));
        xq[1] = (int32_t)lround(ldexp(x0[1], 29));
        xq[2] = (int32_t)lround(ldexp(x0[2], 22));
        for (s = 0; s < 4; s++)
        {
            const double f = (s == 0) ? 0.0 : ((s == 3) ? 1.0 : 0.5);
            for (i = 0; i < 3; i++)
            {
                xs[i] = x0[i] + ((s == 0) ? 0.0 : f * h * k[s - 1][i]);
            }
            k[s][0] = xs[1] + l1 * eps;
            k[s][1] = xs[2] + l2 * eps;
            k[s][2] = al * xs[1] + be * xs[2] + bz + l3 * eps;
        }
        for (i = 0; i < 3; i++)
        {
            want[i] = x0[i] + h / 6.0 * (k[0][i] + 2.0 * (k[1][i] + k[2][i]) + k[3][i]);
        }
        fast_est_rk4(&g, &tm, xq, (int32_t)lround(ldexp(eps, 31)),
                     (int64_t)llround(ldexp(h * 20.0, 38)), (int32_t)lround(ldexp(10.0, 20)),
                     aseha_config_default.obs.h, xo, &fl);
        printf("  fast_est rk4: x %.3e m, v %.3e m/s, a %.3e m/s^2 off the double step\n",
               ldexp((double)xo[0], -31) - want[0], ldexp((double)xo[1], -29) - want[1],
               ldexp((double)xo[2], -22) - want[2]);
        /* the gains' quantization (l3: 0.25 of 1.4e7) and a few roundings */
        CHECK(fabs(ldexp((double)xo[0], -31) - want[0]) <= 4e-9);
        CHECK(fabs(ldexp((double)xo[1], -29) - want[1]) <= 4e-8);
        CHECK(fabs(ldexp((double)xo[2], -22) - want[2]) <= 4e-6);
        CHECK_EQ(fl, 0U);
    }
}

/* ---- the task: mode machine, u_safe, barrier restart, counters, horizon ---- */

static ecu_in_t rel(uint32_t k, uint32_t sample, int32_t x_d, uint32_t delay_us)
{
    /* a constant sampling-to-actuation delay: the command of slot j acts at s_j + delay; at
     * s_k the newest such command is src = k - max(1, ceil(delay / T)) */
    ecu_in_t in;
    const uint32_t back = (delay_us <= 1000U) ? 1U : ((delay_us + 999U) / 1000U);
    (void)memset(&in, 0, sizeof in);
    in.x_L_nm = 0;
    in.p_p_pa = 5600000;
    in.p_r_pa = 12000000;
    in.x_d = x_d;
    in.k = k;
    in.r_us = (k * 1000U) + 77U; /* the ECU's clock: any offset */
    in.have_sample = sample;
    in.echo_valid = (k >= back) ? 1U : 0U;
    in.echo_src = k - back;
    in.echo_age_valid = in.echo_valid;
    in.echo_age_us = (back * 1000U) - delay_us;
    return in;
}

static void test_mode_machine(void)
{
    static aseha_config_t cfg;
    static ecu_t e;
    const int32_t z0[4] = {0, 0, 0, 0};
    const int32_t far = (int32_t)lround(ldexp(0.04, 31)); /* 4 cm: xi1 beyond k0 / 2 */
    ecu_out_t o;
    ecu_in_t in;
    uint32_t k = 0U;
    uint32_t i;
    cfg = aseha_config_default;
    cfg.tim.n_fault = 3U;
    cfg.tim.m_recover = 2U;
    cfg.tim.u_safe_nA = 123456;
    ecu_init(&e, &cfg);
    ecu_reset(&e, z0);
    /* INIT: a bridged release before any sample: u_safe, still INIT */
    in = rel(k++, 0U, 0, 0U);
    ecu_step(&e, &in, &o);
    CHECK_EQ(o.mode, ECU_MODE_INIT);
    CHECK_EQ(o.u_nA, 123456);
    /* INIT -> RUN on the first sample */
    in = rel(k++, 1U, 0, 0U);
    ecu_step(&e, &in, &o);
    CHECK_EQ(o.mode, ECU_MODE_RUN);
    /* RUN -> DEGRADED (bridged), misses counted; -> RUN on a sample, misses cleared */
    in = rel(k++, 0U, 0, 0U);
    ecu_step(&e, &in, &o);
    CHECK_EQ(o.mode, ECU_MODE_DEGRADED);
    CHECK_EQ(e.misses, 1U);
    CHECK((o.flags & ASEHA_F_BRIDGED) != 0U);
    in = rel(k++, 1U, 0, 0U);
    ecu_step(&e, &in, &o);
    CHECK_EQ(o.mode, ECU_MODE_RUN);
    CHECK_EQ(e.misses, 0U);
    /* n_fault = 3 bridged slots: DEGRADED, DEGRADED, FAULT (u = u_safe) */
    for (i = 0U; i < 3U; i++)
    {
        in = rel(k++, 0U, 0, 0U);
        ecu_step(&e, &in, &o);
        CHECK_EQ(o.mode, (i < 2U) ? ECU_MODE_DEGRADED : ECU_MODE_FAULT);
    }
    CHECK_EQ(o.u_nA, 123456);
    /* FAULT: a sample (1 of m_recover = 2) keeps FAULT and u_safe; a bridged slot clears the
     * count; the reference moves away meanwhile */
    in = rel(k++, 1U, far, 0U);
    ecu_step(&e, &in, &o);
    CHECK_EQ(o.mode, ECU_MODE_FAULT);
    CHECK_EQ(o.u_nA, 123456);
    CHECK_EQ(e.good, 1U);
    in = rel(k++, 0U, far, 0U);
    ecu_step(&e, &in, &o);
    CHECK_EQ(o.mode, ECU_MODE_FAULT);
    CHECK_EQ(e.good, 0U);
    in = rel(k++, 1U, far, 0U);
    ecu_step(&e, &in, &o);
    CHECK_EQ(o.mode, ECU_MODE_FAULT);
    /* the second consecutive sample: RUN, controller and barrier restarted at this slot */
    in = rel(k, 1U, far, 0U);
    ecu_step(&e, &in, &o);
    CHECK_EQ(o.mode, ECU_MODE_RUN);
    CHECK((o.flags & ASEHA_F_RESTART) != 0U);
    CHECK_EQ(e.ctl.t0_tick, k);
    /* k0' = max(k0, 2 |xi1|) with |xi1| = 4 cm - x (x ~ 0): 2 |xi1| > k0 = 5 cm */
    CHECK_EQ(e.ctl.k0, 2 * (o.xi1 < 0 ? -o.xi1 : o.xi1));
    CHECK(e.ctl.k0 > cfg.ctl.k0);
    CHECK_EQ(e.ctl.E, FX_ONE_Q30); /* exp(-lambda_c (t - t0)) = 1 at the restart */
    CHECK((o.flags & (ASEHA_F_TICK_GAP | ASEHA_F_BARRIER)) == 0U);
    /* theta <= pi/8 at the restart: k >= 2 |xi1| */
    CHECK(o.k >= 2 * (o.xi1 < 0 ? -o.xi1 : o.xi1));
    k++;
    in = rel(k, 1U, far, 0U);
    ecu_step(&e, &in, &o);
    CHECK_EQ(o.mode, ECU_MODE_RUN);
    CHECK((o.flags & ASEHA_F_RESTART) == 0U);
    CHECK(e.ctl.E < FX_ONE_Q30); /* the decay continues per slot */
    /* a small error keeps k0 */
    ecu_reset(&e, z0);
    in = rel(0U, 1U, 0, 0U);
    ecu_step(&e, &in, &o);
    for (i = 1U; i <= 3U; i++)
    {
        in = rel(i, 0U, 0, 0U);
        ecu_step(&e, &in, &o);
    }
    CHECK_EQ(o.mode, ECU_MODE_FAULT);
    for (i = 4U; i <= 5U; i++)
    {
        in = rel(i, 1U, 0, 0U);
        ecu_step(&e, &in, &o);
    }
    CHECK_EQ(o.mode, ECU_MODE_RUN);
    CHECK_EQ(e.ctl.k0, cfg.ctl.k0);
}

static void test_counters_saturate(void)
{
    static ecu_t e;
    const int32_t z0[4] = {0, 0, 0, 0};
    ecu_out_t o;
    ecu_in_t in;
    ecu_init(&e, &aseha_config_default);
    ecu_reset(&e, z0);
    in = rel(0U, 1U, 0, 0U);
    ecu_step(&e, &in, &o);
    e.good = UINT32_MAX;
    in = rel(1U, 1U, 0, 0U);
    ecu_step(&e, &in, &o);
    CHECK_EQ(e.good, UINT32_MAX);
    e.misses = UINT32_MAX - 1U;
    in = rel(2U, 0U, 0, 0U);
    ecu_step(&e, &in, &o);
    CHECK_EQ(e.misses, UINT32_MAX);
    CHECK_EQ(o.mode, ECU_MODE_FAULT);
    in = rel(3U, 0U, 0, 0U);
    ecu_step(&e, &in, &o);
    CHECK_EQ(e.misses, UINT32_MAX);
    CHECK_EQ(e.good, 0U);
    CHECK_EQ(o.u_nA, aseha_config_default.tim.u_safe_nA);
}

static void test_horizon(void)
{
    static aseha_config_t cfg;
    static ecu_t e;
    const int32_t z0[4] = {0, 0, 0, 0};
    const uint32_t delays[3] = {500U, 2300U, 4500U};
    ecu_out_t o;
    ecu_in_t in;
    uint32_t d;
    uint32_t k;
    cfg = aseha_config_default;
    for (d = 0U; d < 3U; d++)
    {
        int ok = 1;
        ecu_init(&e, &cfg);
        ecu_reset(&e, z0);
        for (k = 0U; k < 40U; k++)
        {
            in = rel(k, 1U, 0, delays[d]);
            ecu_step(&e, &in, &o);
            if (k == 0U)
            {
                CHECK_EQ(o.horizon_us, (uint32_t)cfg.tim.d0_us); /* nothing measured */
            }
            else if ((in.echo_valid != 0U) && (in.echo_src > 0U))
            {
                /* measured from the echo: the same delay for every later command */
                ok = ok && (o.horizon_us == delays[d]) && (o.mode == ECU_MODE_RUN);
            }
            else
            {
                /* echoes of slot 0 only so far */
            }
        }
        CHECK(ok);
    }
    /* compensation off: H = 0 whatever the echoes say */
    cfg.tim.delay_comp = 0U;
    ecu_init(&e, &cfg);
    ecu_reset(&e, z0);
    for (k = 0U; k < 10U; k++)
    {
        in = rel(k, 1U, 0, 4500U);
        ecu_step(&e, &in, &o);
        CHECK_EQ(o.horizon_us, 0U);
    }
    /* the horizon guard: a release 20 ms late after a measured 4.5 ms: dhat = 24.5 ms */
    cfg = aseha_config_default;
    ecu_init(&e, &cfg);
    ecu_reset(&e, z0);
    for (k = 0U; k < 20U; k++)
    {
        in = rel(k, 1U, 0, 4500U);
        ecu_step(&e, &in, &o);
    }
    CHECK((o.flags & ASEHA_F_H_MAX) == 0U);
    in = rel(k, 1U, 0, 4500U);
    in.r_us += 20000U;
    ecu_step(&e, &in, &o);
    CHECK_EQ(o.horizon_us, (uint32_t)cfg.tim.h_max_us);
    CHECK((o.flags & ASEHA_F_H_MAX) != 0U);
}

int main(void)
{
    test_ring_wraps();
    test_dhat_wraps();
    test_echo_not_yet_applied();
    test_segments_and_b_avg();
    test_fast_est();
    test_mode_machine();
    test_counters_saturate();
    test_horizon();
    return check_summary("timing");
}
