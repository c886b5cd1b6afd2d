/*
 * test_ecu.c - plain-C tests of the ECU task (ecu.c, pabeso.c, dblf_cfbc.c, aseha_model.c)
 * and of the lean primitives of fixmath.c, run under -fsanitize=undefined,address by
 * `make -C firmware test` (the Makefile links every src/ object).
 *
 * 1. fixmath error bounds against the C library in double precision (dense sweeps of the
 *    domains the firmware uses; the bounds are the ones derived in firmware/README.md);
 *    fx_mul64x32 and fx_sqrt_round exactly, against a 128-bit limb reference.
 * 2. Extreme but valid inputs (full-scale pressures, x_L = +-0.1 m, z4 at +-2047 m/s^3, the
 *    observer states at their limits, u at its limit): every output stays in its range, nothing
 *    wraps (UBSan would stop on any overflow), and the flags say what saturated.
 * 3. Out-of-range samples (|x_L| > 0.1 m up to INT32_MIN/MAX nm, negative and > 25 MPa
 *    pressures) are not used and flagged: the release is identical to one without a sample
 *    (a bridged slot), and the mode is DEGRADED; at the range limit the sample is used.
 * 4. A randomized soak (fixed seed) over the whole int32 input space.
 * Last line: "ecu: N passed, 0 failed"; the exit code is non-zero on any failure.
 * Uses floating point (the reference values only); firmware/src never does.
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "aseha_config.h"
#include "aseha_model.h"
#include "dblf_cfbc.h"
#include "ecu.h"
#include "fixmath.h"
#include "pabeso.h"

#include "test_check.h"

/* ---- deterministic generator (xorshift64*) ---- */
static uint64_t g_rng = 0x9E3779B97F4A7C15ULL;

static uint64_t rnd64(void)
{
    g_rng ^= g_rng >> 12;
    g_rng ^= g_rng << 25;
    g_rng ^= g_rng >> 27;
    return g_rng * 2685821657736338717ULL;
}

static int32_t rnd32(void)
{
    return (int32_t)(uint32_t)(rnd64() >> 32);
}

/* uniform in [lo, hi] */
static double rndu(double lo, double hi)
{
    return lo + (hi - lo) * ((double)(rnd64() >> 11) / 9007199254740992.0);
}

/* ---- 1. fixmath ---- */

/* |a| * |b| as a 96-bit value in three 32-bit limbs (schoolbook), then round(. / 2^sh). */
static int64_t ref_mul64x32(int64_t a, int32_t b, unsigned sh, int *sat)
{
    const uint64_t ua = (a < 0) ? ((uint64_t)0U - (uint64_t)a) : (uint64_t)a;
    const uint64_t ub = (b < 0) ? ((uint64_t)0U - (uint64_t)(int64_t)b) : (uint64_t)(int64_t)b;
    uint64_t limb[4] = {0, 0, 0, 0}; /* 32-bit limbs, little endian */
    uint64_t p0 = (ua & 0xFFFFFFFFULL) * ub;
    uint64_t p1 = (ua >> 32) * ub;
    uint64_t carry;
    uint64_t q_hi;
    uint64_t q_lo;
    unsigned i;
    limb[0] = p0 & 0xFFFFFFFFULL;
    carry = (p0 >> 32) + (p1 & 0xFFFFFFFFULL);
    limb[1] = carry & 0xFFFFFFFFULL;
    carry = (carry >> 32) + (p1 >> 32);
    limb[2] = carry & 0xFFFFFFFFULL;
    limb[3] = carry >> 32;
    /* add 2^(sh-1) for rounding (ties away from zero on the magnitude) */
    if (sh > 0U)
    {
        unsigned bit = sh - 1U;
        uint64_t add = 1ULL << (bit % 32U);
        for (i = bit / 32U; i < 4U; i++)
        {
            uint64_t s = limb[i] + add;
            limb[i] = s & 0xFFFFFFFFULL;
            add = s >> 32;
        }
    }
    /* shift right by sh: take the 128-bit value (limbs 0..3) */
    q_hi = (limb[3] << 32) | limb[2];
    q_lo = (limb[1] << 32) | limb[0];
    if (sh >= 64U)
    {
        q_lo = q_hi >> (sh - 64U);
        q_hi = 0U;
    }
    else if (sh > 0U)
    {
        q_lo = (q_lo >> sh) | (q_hi << (64U - sh));
        q_hi >>= sh;
    }
    *sat = (q_hi != 0U) || (q_lo > (uint64_t)INT64_MAX);
    if (*sat != 0)
    {
        q_lo = (uint64_t)INT64_MAX;
    }
    return (((a < 0) != (b < 0)) ? -(int64_t)q_lo : (int64_t)q_lo);
}

static void test_mul64x32(void)
{
    int bad = 0;
    int k;
    for (k = 0; k < 200000; k++)
    {
        const int64_t a = (int64_t)rnd64() >> (rnd64() % 40U);
        const int32_t b = rnd32() >> (int)(rnd64() % 20U);
        const unsigned sh = (unsigned)(rnd64() % 64U);
        int sat = 0;
        const int64_t want = ref_mul64x32(a, b, sh, &sat);
        const int64_t got = fx_mul64x32(a, b, sh);
        if (got != want)
        {
            bad++;
        }
    }
    CHECK(bad == 0);
    CHECK(fx_mul64x32(INT64_MIN, INT32_MIN, 0U) == INT64_MAX); /* 2^94: saturates */
    CHECK(fx_mul64x32(INT64_MIN, 1, 0U) == -INT64_MAX);        /* |INT64_MIN| saturates */
    CHECK(fx_mul64x32(-3, 1, 1U) == -2);                       /* ties away from zero */
    CHECK(fx_mul64x32(3, 1, 1U) == 2);
    CHECK(fx_mul64x32(1, 1, 63U) == 0);
}

static void test_rsr_and_sat(void)
{
    CHECK(fx_rsr64(3, 1U) == 2);   /* 1.5 -> 2 */
    CHECK(fx_rsr64(-3, 1U) == -1); /* -1.5 -> -1 (ties up) */
    CHECK(fx_rsr64(-5, 2U) == -1); /* -1.25 -> -1 */
    CHECK(fx_rsr64(((int64_t)1 << 62) - 1, 62U) == 1);
    CHECK(fx_rsr64(-((int64_t)1 << 62) + 1, 62U) == -1);
    CHECK(fx_sat32((int64_t)INT32_MAX + 1) == INT32_MAX);
    CHECK(fx_sat32((int64_t)INT32_MIN - 1) == INT32_MIN);
    CHECK(fx_sat32(INT64_MAX) == INT32_MAX);
    CHECK(fx_sat32(INT64_MIN) == INT32_MIN);
    CHECK(fx_sat32(-7) == -7);
    {
        /* error feedback: the sum of 1000 increments of 1/3 LSB is exact to 0.5 LSB */
        int32_t res = 0;
        int64_t z = 0;
        int i;
        for (i = 0; i < 1000; i++)
        {
            z += fx_q_ef(((int64_t)1 << 16) / 3, &res, 16U);
        }
        CHECK(z == 333);
    }
}

static void test_sqrt(void)
{
    int bad = 0;
    int k;
    uint32_t seed = 0U;
    for (k = 0; k < 100000; k++)
    {
        const uint64_t n = rnd64() >> (2U + (unsigned)(rnd64() % 62U));
        const uint64_t r = fx_sqrt_round(n);
        const uint64_t r2 = fx_sqrt_round_seeded(n, &seed);
        /* round(sqrt n) = r  <=>  (2r - 1)^2 <= 4n < (2r + 1)^2 (ties cannot occur) */
        const int ok = (r == r2)
                       && ((r == 0U) ? (n == 0U) : ((2U * r - 1U) * (2U * r - 1U) <= 4U * n))
                       && (4U * n < (2U * r + 1U) * (2U * r + 1U));
        if (!ok)
        {
            bad++;
        }
        if ((k % 3) == 0)
        {
            seed = (uint32_t)rnd64(); /* any seed must give the same root */
        }
    }
    CHECK(bad == 0);
    CHECK(fx_sqrt_round(0U) == 0U);
    CHECK(fx_sqrt_round(1U) == 1U);
    CHECK(fx_sqrt_round(2U) == 1U);
    CHECK(fx_sqrt_round(3U) == 2U);
    CHECK(fx_sqrt_round(UINT64_MAX) == 2147483648U); /* clamped to 2^62 - 1 */
    /* the valve flow range: dP in [0, 2^25) Pa in Q36 */
    {
        uint64_t dp;
        for (dp = 0U; dp < (1U << 25); dp += 997U)
        {
            const double want = sqrt((double)dp) * 262144.0;
            if (fabs((double)fx_sqrt_round(dp << 36) - want) > 0.5 + 1e-6)
            {
                bad++;
            }
        }
        CHECK(bad == 0);
    }
}

static void test_cos2(void)
{
    double worst = 0.0;
    int32_t th;
    for (th = 0; th <= 805306368; th += 769)
    {
        const double x = ldexp((double)th, -29);
        const double c = cos(x);
        const double e = fabs((double)fx_cos2_q30(th) - ldexp(c * c, 30));
        if (e > worst)
        {
            worst = e;
        }
    }
    printf("  fx_cos2_q30: max error %.3f LSB of Q30 on [0, 1.5]\n", worst);
    CHECK(worst <= 7.0);
    CHECK(fx_cos2_q30(0) == FX_ONE_Q30);
    CHECK(fx_cos2_q30(-5) == FX_ONE_Q30);                    /* clamped to 0 */
    CHECK(fx_cos2_q30(INT32_MAX) == fx_cos2_q30(805306368)); /* clamped to 1.5 */
}

static void test_tanh(void)
{
    double worst = 0.0;
    int32_t x;
    for (x = 0; x < 2113929216; x += 4099) /* [0, 15.75) in Q27 */
    {
        const double e = fabs((double)fx_tanh_q30(x) - ldexp(tanh(ldexp((double)x, -27)), 30));
        if (e > worst)
        {
            worst = e;
        }
    }
    printf("  fx_tanh_q30: max error %.3f LSB of Q30 on [0, 16)\n", worst);
    CHECK(worst <= 6.0);
    CHECK(fx_tanh_q30(-100) == 0);
    CHECK(fx_tanh_q30(INT32_MAX) == FX_ONE_Q30);
}

static void test_atan(void)
{
    double worst = 0.0;
    int k;
    for (k = 0; k < 400000; k++)
    {
        /* t in [0, 2^14) with a log-uniform spread */
        const double t = exp(rndu(-25.0, 9.7));
        const int64_t tq = (int64_t)llround(ldexp(t, 40));
        const double e = fabs((double)fx_atan_q30(tq) - ldexp(atan(ldexp((double)tq, -40)), 30));
        if (e > worst)
        {
            worst = e;
        }
    }
    printf("  fx_atan_q30: max error %.3f LSB of Q30\n", worst);
    CHECK(worst <= 6.0);
    CHECK(fx_atan_q30(0) == 0);
    CHECK(fx_atan_q30(-1) == 0);
    CHECK(fx_atan_q30(INT64_MAX) <= FX_HALF_PI_Q30);
}

/* ---- 2-4. the ECU task ---- */

static ecu_in_t nominal_input(uint32_t tick)
{
    ecu_in_t in;
    in.x_L_nm = 1000;
    in.p_p_pa = 5600000;
    in.p_r_pa = 12000000;
    in.x_d = 0;
    in.v_d = 0;
    in.a_d = 0;
    in.j_d = 0;
    in.k = tick;
    in.r_us = tick * 1000U;
    in.have_sample = 1U;
    /* no delay: the previous slot's command, in effect for one period */
    in.echo_valid = (tick > 0U) ? 1U : 0U;
    in.echo_src = tick - 1U;
    in.echo_age_valid = in.echo_valid;
    in.echo_age_us = 1000U;
    return in;
}

static int out_in_range(const ecu_out_t *o, const aseha_config_t *cfg)
{
    int ok = (o->u_nA >= -cfg->ctl.u_max_nA) && (o->u_nA <= cfg->ctl.u_max_nA)
             && (o->mode <= ECU_MODE_FAULT);
    if ((o->mode == ECU_MODE_RUN) || (o->mode == ECU_MODE_DEGRADED))
    {
        ok = ok && (o->k >= cfg->ctl.k_min) && (o->w >= cfg->obs.w_min) && (o->w <= cfg->obs.w_max);
    }
    else
    {
        ok = ok && (o->u_nA == cfg->tim.u_safe_nA); /* INIT before a sample, FAULT */
    }
    return ok;
}

/* Two ECUs in the same state (one good sample at slot 0), stepped with inputs a and b:
 * identical outputs? */
static int same_step(const ecu_in_t *a, const ecu_in_t *b, ecu_out_t *oa)
{
    static ecu_t e1;
    static ecu_t e2;
    ecu_out_t ob;
    const int32_t z0[4] = {ecu_x_nm_to_q31(1000), 0, 0, 0};
    const ecu_in_t first = nominal_input(0U);
    ecu_init(&e1, &aseha_config_default);
    ecu_init(&e2, &aseha_config_default);
    ecu_reset(&e1, z0);
    ecu_reset(&e2, z0);
    ecu_step(&e1, &first, oa);
    ecu_step(&e2, &first, &ob);
    ecu_step(&e1, a, oa);
    ecu_step(&e2, b, &ob);
    return (oa->u_nA == ob.u_nA) && (oa->k == ob.k) && (oa->xi1 == ob.xi1) && (oa->z[0] == ob.z[0])
           && (oa->w == ob.w) && (oa->P_L == ob.P_L) && (oa->mode == ob.mode)
           && (oa->horizon_us == ob.horizon_us)
           && (memcmp(&e1.obs.z, &e2.obs.z, sizeof e1.obs.z) == 0);
}

static void test_out_of_range_is_bridged_and_flagged(void)
{
    const aseha_config_t *cfg = &aseha_config_default;
    ecu_out_t o;
    ecu_in_t a = nominal_input(1U);
    ecu_in_t b = nominal_input(1U);
    b.have_sample = 0U; /* the reference: the same slot without a sample */
    /* position beyond +-0.1 m: the slot is bridged and flagged */
    a.x_L_nm = INT32_MAX;
    CHECK(same_step(&a, &b, &o));
    CHECK((o.flags & ASEHA_F_XL_RANGE) != 0U);
    CHECK((o.flags & ASEHA_F_BRIDGED) != 0U);
    CHECK(o.mode == ECU_MODE_DEGRADED);
    CHECK(out_in_range(&o, cfg));
    a.x_L_nm = INT32_MIN;
    CHECK(same_step(&a, &b, &o));
    CHECK((o.flags & ASEHA_F_XL_RANGE) != 0U);
    a.x_L_nm = cfg->x_max_nm + 1;
    CHECK(same_step(&a, &b, &o));
    CHECK((o.flags & ASEHA_F_XL_RANGE) != 0U);
    /* exactly at the limit: used, not flagged */
    a.x_L_nm = cfg->x_max_nm;
    (void)same_step(&a, &a, &o);
    CHECK((o.flags & (ASEHA_F_XL_RANGE | ASEHA_F_BRIDGED)) == 0U);
    CHECK(o.mode == ECU_MODE_RUN);
    /* pressures: negative or above 25 MPa */
    a = nominal_input(1U);
    a.p_p_pa = -5;
    CHECK(same_step(&a, &b, &o));
    CHECK((o.flags & ASEHA_F_PP_RANGE) != 0U);
    a.p_p_pa = INT32_MIN;
    CHECK(same_step(&a, &b, &o));
    a = nominal_input(1U);
    a.p_r_pa = INT32_MAX;
    CHECK(same_step(&a, &b, &o));
    CHECK((o.flags & ASEHA_F_PR_RANGE) != 0U);
    CHECK((o.flags & ASEHA_F_PP_RANGE) == 0U);
    CHECK(o.mode == ECU_MODE_DEGRADED);
    a.p_r_pa = cfg->p_max_pa + 1;
    CHECK(same_step(&a, &b, &o));
    CHECK((o.flags & ASEHA_F_PR_RANGE) != 0U);
    a.p_r_pa = cfg->p_max_pa;
    (void)same_step(&a, &a, &o);
    CHECK((o.flags & ASEHA_F_PR_RANGE) == 0U);
}

static void test_extreme_valid_inputs(void)
{
    const aseha_config_t *cfg = &aseha_config_default;
    static ecu_t e;
    ecu_out_t o;
    const int32_t xs[3] = {-100000000, 0, 100000000};
    const int32_t ps[4] = {0, 400, 17800000, 25000000};
    const int32_t z4s[3] = {-(2047 << 20), 0, 2047 << 20};
    unsigned ix;
    unsigned ip;
    unsigned ir;
    unsigned iz;
    int ok = 1;
    int u_sat_seen = 0;
    for (ix = 0U; ix < 3U; ix++)
    {
        for (ip = 0U; ip < 4U; ip++)
        {
            for (ir = 0U; ir < 4U; ir++)
            {
                for (iz = 0U; iz < 3U; iz++)
                {
                    /* observer far from the measurement (e1 = 0.2 m), fast, accelerating,
                     * with a large disturbance estimate: the worst the states can be */
                    const int32_t z0[4] = {-ecu_x_nm_to_q31(xs[ix]), INT32_MAX, INT32_MIN, z4s[iz]};
                    uint32_t k;
                    ecu_init(&e, cfg);
                    ecu_reset(&e, z0);
                    for (k = 0U; k < 50U; k++)
                    {
                        ecu_in_t in = nominal_input(k);
                        in.x_L_nm = xs[ix];
                        in.p_p_pa = ps[ip];
                        in.p_r_pa = ps[ir];
                        in.x_d = (k % 2U) ? INT32_MAX : INT32_MIN; /* +-1 m reference */
                        in.v_d = (k % 3U) ? INT32_MAX : INT32_MIN;
                        ecu_step(&e, &in, &o);
                        ok =
                            ok && out_in_range(&o, cfg)
                            && ((o.flags & (ASEHA_F_XL_RANGE | ASEHA_F_PP_RANGE | ASEHA_F_PR_RANGE))
                                == 0U)
                            && (o.mode == ECU_MODE_RUN);
                        u_sat_seen = u_sat_seen || ((o.flags & ASEHA_F_U_SAT) != 0U);
                    }
                }
            }
        }
    }
    CHECK(ok);
    CHECK(u_sat_seen);
}

static void test_gamma_zero_and_barrier(void)
{
    static ecu_t e;
    ecu_out_t o;
    const int32_t z0[4] = {0, 0, 0, 0};
    ecu_in_t in = nominal_input(0U);
    /* P_p = P_s and P_r = P_0: gamma_pos = 0 (no flow can extend the piston) */
    ecu_init(&e, &aseha_config_default);
    ecu_reset(&e, z0);
    in.p_p_pa = aseha_config_default.model.P_s;
    in.p_r_pa = 0;
    in.x_d = -ecu_x_nm_to_q31(57000000); /* xi1 = 5.7 cm, k(0) = 5.8 cm: theta = 1.517 */
    in.x_L_nm = 0;
    ecu_step(&e, &in, &o);
    CHECK((o.flags & ASEHA_F_BARRIER) != 0U);
    CHECK(out_in_range(&o, &aseha_config_default));
    /* force the sign: far below the reference, the numerator is positive, gamma_pos = 0 */
    ecu_reset(&e, z0);
    in.x_d = ecu_x_nm_to_q31(90000000);
    ecu_step(&e, &in, &o);
    CHECK(((o.flags & ASEHA_F_GAMMA_ZERO) != 0U) == (o.gamma <= 0));
    CHECK((o.gamma > 0) || (o.u_nA == 0));
}

static void test_tick_gap(void)
{
    static ecu_t e;
    static ecu_t f;
    ecu_out_t o;
    ecu_out_t p;
    const int32_t z0[4] = {ecu_x_nm_to_q31(1000), 0, 0, 0};
    uint32_t k;
    ecu_init(&e, &aseha_config_default);
    ecu_reset(&e, z0);
    for (k = 0U; k < 10U; k++)
    {
        ecu_in_t in = nominal_input(k);
        ecu_step(&e, &in, &o);
        CHECK((o.flags & ASEHA_F_TICK_GAP) == 0U);
    }
    {
        /* a jump of 1000 ticks: exp(-lambda_c t) recomputed, flagged; k is k0 e^-5 + ... */
        ecu_in_t in = nominal_input(1010U);
        ecu_step(&e, &in, &o);
        CHECK((o.flags & ASEHA_F_TICK_GAP) != 0U);
        CHECK((o.flags & ASEHA_F_SLOT_GAP) != 0U); /* the time update: last 32 periods only */
        /* the per-tick decay after 1010 consecutive ticks agrees with the recomputed one */
        ecu_init(&f, &aseha_config_default);
        ecu_reset(&f, z0);
        for (k = 0U; k <= 1010U; k++)
        {
            ecu_in_t in2 = nominal_input(k);
            ecu_step(&f, &in2, &p);
        }
        printf("  exp(-lambda_c t) at tick 1010: per-tick %ld, recomputed %ld (Q30)\n",
               (long)f.ctl.E, (long)e.ctl.E);
        /* the recomputation takes its argument in Q16: relative error <= 2^-17 (+ 0.51 LSB) */
        CHECK(fabs((double)(f.ctl.E - e.ctl.E)) <= ldexp((double)f.ctl.E, -17) + 2.0);
    }
}

static void test_random_soak(void)
{
    static ecu_t e;
    ecu_out_t o;
    const int32_t z0[4] = {0, 0, 0, 0};
    int ok = 1;
    int k;
    ecu_init(&e, &aseha_config_default);
    ecu_reset(&e, z0);
    for (k = 0; k < 20000; k++)
    {
        ecu_in_t in;
        in.x_L_nm = rnd32();
        in.p_p_pa = rnd32();
        in.p_r_pa = rnd32();
        in.x_d = rnd32();
        in.v_d = rnd32();
        in.a_d = rnd32();
        in.j_d = rnd32();
        in.k = (uint32_t)rnd32();
        in.r_us = (uint32_t)rnd32();
        in.have_sample = (uint32_t)rnd32() & 1U;
        in.echo_valid = (uint32_t)rnd32() & 1U;
        in.echo_src = ((rnd32() & 1) != 0) ? (uint32_t)rnd32() : (in.k - 1U);
        in.echo_age_valid = (uint32_t)rnd32() & 1U;
        in.echo_age_us = (uint32_t)rnd32();
        if ((k % 1000) == 0)
        {
            int32_t zr[4];
            zr[0] = rnd32();
            zr[1] = rnd32();
            zr[2] = rnd32();
            zr[3] = rnd32();
            ecu_reset(&e, zr);
        }
        ecu_step(&e, &in, &o);
        ok = ok && out_in_range(&o, &aseha_config_default);
    }
    CHECK(ok);
}

static void test_wrong_config_version_faults(void)
{
    static aseha_config_t bad;
    static ecu_t e;
    ecu_out_t o;
    ecu_in_t in = nominal_input(0U);
    const int32_t z0[4] = {0, 0, 0, 0};
    bad = aseha_config_default;
    bad.version = ASEHA_CONFIG_VERSION + 1U;
    ecu_init(&e, &bad);
    ecu_reset(&e, z0);
    ecu_step(&e, &in, &o);
    CHECK(o.mode == ECU_MODE_FAULT);
    CHECK(o.u_nA == 0);
}

static void test_abi_sizes(void)
{
    CHECK(ecu_abi_size(0U) == (uint32_t)sizeof(aseha_config_t));
    CHECK(ecu_abi_size(1U) == (uint32_t)sizeof(ecu_t));
    CHECK(ecu_abi_size(99U) == 0U);
    CHECK(aseha_config_default.version == ASEHA_CONFIG_VERSION);
}

int main(void)
{
    test_rsr_and_sat();
    test_mul64x32();
    test_sqrt();
    test_cos2();
    test_tanh();
    test_atan();
    test_out_of_range_is_bridged_and_flagged();
    test_extreme_valid_inputs();
    test_gamma_zero_and_barrier();
    test_tick_gap();
    test_random_soak();
    test_wrong_config_version_faults();
    test_abi_sizes();
    return check_summary("ecu");
}
