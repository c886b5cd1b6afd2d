/*
 * test_fixmath.c - plain-C tests of firmware/src/fixmath.c.
 *
 * Edge cases (INT32_MIN/MAX, zero, negative values, saturation and status flags, shift
 * counts far outside the nominal range) with exact expected values, plus coarse sweeps
 * against the C library in double precision (only this test uses floating point; the
 * firmware sources never do).  The dense proofs of the error bounds over the whole domains
 * are in tests/test_fixmath_c.py.  Built and run under -fsanitize=undefined,address by
 * `make -C firmware test`; exits non-zero on any failure.
 */
#include <limits.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

#include "fx_ref.h"

#include "test_check.h"

#define CHECK_EQ(got, want)                                                        \
    check((long long)(got) == (long long)(want), #got, __LINE__, (long long)(got), \
          (long long)(want))

/* Error of a fixed-point result against a double reference, in LSB of 2^-frac. */
static double err_lsb(int32_t got, double ref, int frac)
{
    return fabs((double)got - ldexp(ref, frac));
}

#define CHECK_ERR(got, ref, frac, bound)                                                       \
    check(err_lsb((got), (ref), (frac)) <= (bound), #got " error", __LINE__, (long long)(got), \
          (long long)llround(ldexp((ref), (frac))))

static void test_saturation(void)
{
    CHECK_EQ(fxr_sat32(INT64_MAX), INT32_MAX);
    CHECK_EQ(fxr_sat32(INT64_MIN), INT32_MIN);
    CHECK_EQ(fxr_sat32((int64_t)INT32_MAX + 1), INT32_MAX);
    CHECK_EQ(fxr_sat32((int64_t)INT32_MIN - 1), INT32_MIN);
    CHECK_EQ(fxr_sat32(INT32_MIN), INT32_MIN);
    CHECK_EQ(fxr_sat32(-5), -5);
    CHECK_EQ(fxr_add_sat(INT32_MAX, 1), INT32_MAX);
    CHECK_EQ(fxr_add_sat(INT32_MIN, -1), INT32_MIN);
    CHECK_EQ(fxr_add_sat(INT32_MIN, INT32_MIN), INT32_MIN);
    CHECK_EQ(fxr_add_sat(INT32_MAX, INT32_MIN), -1);
    CHECK_EQ(fxr_sub_sat(INT32_MIN, 1), INT32_MIN);
    CHECK_EQ(fxr_sub_sat(0, INT32_MIN), INT32_MAX);
    CHECK_EQ(fxr_sub_sat(INT32_MAX, -1), INT32_MAX);
    CHECK_EQ(fxr_sub_sat(-7, 5), -12);
    CHECK_EQ(fxr_neg_sat(INT32_MIN), INT32_MAX);
    CHECK_EQ(fxr_neg_sat(INT32_MAX), -INT32_MAX);
    CHECK_EQ(fxr_neg_sat(0), 0);
    CHECK_EQ(fxr_abs_sat(INT32_MIN), INT32_MAX);
    CHECK_EQ(fxr_abs_sat(-3), 3);
}

static void test_shift_round(void)
{
    CHECK_EQ(fxr_shift_round(3, 1), 2);   /* 1.5 -> 2 */
    CHECK_EQ(fxr_shift_round(-3, 1), -2); /* ties away from zero */
    CHECK_EQ(fxr_shift_round(1, 1), 1);
    CHECK_EQ(fxr_shift_round(-1, 1), -1);
    CHECK_EQ(fxr_shift_round(5, 2), 1); /* 1.25 -> 1 */
    CHECK_EQ(fxr_shift_round(-5, 2), -1);
    CHECK_EQ(fxr_shift_round(INT64_MIN, 64), -1); /* -0.5 -> -1 */
    CHECK_EQ(fxr_shift_round(INT64_MAX, 64), 0);  /* (2^63 - 1) / 2^64 < 0.5 */
    CHECK_EQ(fxr_shift_round(INT64_MIN, 65), 0);
    CHECK_EQ(fxr_shift_round(INT64_MIN, INT_MAX), 0);
    CHECK_EQ(fxr_shift_round(INT64_MIN, 32), INT32_MIN);
    CHECK_EQ(fxr_shift_round(INT64_MAX, 32), INT32_MAX);
    CHECK_EQ(fxr_shift_round(INT64_MIN, 0), INT32_MIN);
    CHECK_EQ(fxr_shift_round(1, -30), 1 << 30);
    CHECK_EQ(fxr_shift_round(1, -31), INT32_MAX);  /* 2^31 saturates */
    CHECK_EQ(fxr_shift_round(-1, -31), INT32_MIN); /* -2^31 is exact */
    CHECK_EQ(fxr_shift_round(-1, -32), INT32_MIN);
    CHECK_EQ(fxr_shift_round(0, INT_MIN), 0);
    CHECK_EQ(fxr_shift_round(-1, INT_MIN), INT32_MIN);
    CHECK_EQ(fxr_shift_round(7, INT_MIN), INT32_MAX);
    CHECK_EQ(fxr_shift_round(-12345, 0), -12345);
}

static void test_mul(void)
{
    CHECK_EQ(fxr_mul_q31(INT32_MIN, INT32_MIN), INT32_MAX); /* (-1)(-1) = +1 */
    CHECK_EQ(fxr_mul_q31(INT32_MIN, INT32_MAX), -INT32_MAX);
    CHECK_EQ(fxr_mul_q31(1 << 30, 1 << 30), 1 << 29); /* 0.5 * 0.5 */
    CHECK_EQ(fxr_mul_q31(-(1 << 30), 1 << 30), -(1 << 29));
    CHECK_EQ(fxr_mul_q31(1, 1), 0); /* 2^-31 -> 0 */
    CHECK_EQ(fxr_mul_q30(FXR_Q30_ONE, FXR_Q30_ONE), FXR_Q30_ONE);
    CHECK_EQ(fxr_mul_q30(INT32_MIN, INT32_MIN), INT32_MAX); /* 4.0 saturates */
    CHECK_EQ(fxr_mul_q30(INT32_MIN, FXR_Q30_ONE), INT32_MIN);
    CHECK_EQ(fxr_mul_q16(3 << 16, -(5 << 15)), -(15 << 15)); /* 3 * -2.5 */
    CHECK_EQ(fxr_mul_q16(INT32_MAX, INT32_MAX), INT32_MAX);
    CHECK_EQ(fxr_mul_q16(INT32_MAX, INT32_MIN), INT32_MIN);
    CHECK_EQ(fxr_mul_q15(3, 16384), 2); /* 1.5 -> 2 */
    CHECK_EQ(fxr_mul_q15(-3, 16384), -2);
    CHECK_EQ(fxr_mul_q(INT32_MIN, INT32_MIN, 62), 1);
    CHECK_EQ(fxr_mul_q(INT32_MIN, INT32_MIN, 0), INT32_MAX);
    CHECK_EQ(fxr_mul_q(INT32_MIN, INT32_MAX, 0), INT32_MIN);
    CHECK_EQ(fxr_mul_q(-1, 1, 1), -1); /* -0.5 -> -1 */
    CHECK_EQ(fxr_mul_q(7, 9, -2), 252);
    CHECK_EQ(fxr_mul_q(0, INT32_MIN, INT_MIN), 0);
}

static void test_div(void)
{
    CHECK_EQ(fxr_div_q(1, 0, 30), INT32_MAX);
    CHECK_EQ(fxr_div_q(-1, 0, 30), -INT32_MAX);
    CHECK_EQ(fxr_div_q(INT32_MIN, 0, 0), -INT32_MAX);
    CHECK_EQ(fxr_div_q(0, 0, 0), 0);
    CHECK_EQ(fxr_div_q(INT32_MIN, -1, 0), INT32_MAX); /* 2^31 saturates */
    CHECK_EQ(fxr_div_q(INT32_MIN, 1, 0), INT32_MIN);
    CHECK_EQ(fxr_div_q(INT32_MIN, INT32_MIN, 30), FXR_Q30_ONE);
    CHECK_EQ(fxr_div_q(INT32_MAX, INT32_MIN, 31), -INT32_MAX); /* -(1 - 2^-31) */
    CHECK_EQ(fxr_div_q(1, 3, 30), 357913941);
    CHECK_EQ(fxr_div_q(-1, 3, 30), -357913941);
    CHECK_EQ(fxr_div_q(1, -3, 30), -357913941);
    CHECK_EQ(fxr_div_q(-1, -3, 30), 357913941);
    CHECK_EQ(fxr_div_q(7, 2, 0), 4); /* 3.5 -> 4 */
    CHECK_EQ(fxr_div_q(-7, 2, 0), -4);
    CHECK_EQ(fxr_div_q(5, 4, 0), 1);            /* 1.25 -> 1 */
    CHECK_EQ(fxr_div_q(3, 2, -1), 1);           /* 0.75 -> 1 */
    CHECK_EQ(fxr_div_q(1, 1, -1), 1);           /* 0.5 -> 1 */
    CHECK_EQ(fxr_div_q(1, 1, -2), 0);           /* 0.25 -> 0 */
    CHECK_EQ(fxr_div_q(INT32_MIN, 1, -32), -1); /* -0.5 -> -1 */
    CHECK_EQ(fxr_div_q(INT32_MIN, 1, -33), 0);
    CHECK_EQ(fxr_div_q(INT32_MIN, 1, INT_MIN), 0);
    CHECK_EQ(fxr_div_q(1, INT32_MAX, 62), INT32_MAX);  /* 2^62/(2^31-1) */
    CHECK_EQ(fxr_div_q(1, INT32_MIN, 61), -(1 << 30)); /* 2^61 / -2^31 */
    CHECK_EQ(fxr_div_q(1, INT32_MIN, 62), INT32_MIN);  /* -2^31 exact */
    CHECK_EQ(fxr_div_q(1, INT32_MIN, 63), INT32_MIN);  /* saturates */
    CHECK_EQ(fxr_div_q(-1, 1, INT_MAX), INT32_MIN);
    CHECK_EQ(fxr_div_q(0, 5, INT_MAX), 0);
    CHECK_EQ(fxr_recip_q(0, 16, 16), INT32_MAX);
    CHECK_EQ(fxr_recip_q(FXR_Q30_ONE, 30, 30), FXR_Q30_ONE);
    CHECK_EQ(fxr_recip_q(-FXR_Q30_ONE, 30, 30), -FXR_Q30_ONE);
    CHECK_EQ(fxr_recip_q(3, 0, 30), 357913941);
    CHECK_EQ(fxr_recip_q(-1, 0, 0), -1);
    CHECK_EQ(fxr_recip_q(1, 0, 31), INT32_MAX);
    CHECK_EQ(fxr_recip_q(-1, 0, 31), INT32_MIN);
    CHECK_EQ(fxr_recip_q(2, -1, 0), 0); /* 2 in Q-1 is 4: 0.25 */
    CHECK_EQ(fxr_recip_q(1, -1, 0), 1); /* 1/2: tie -> 1 */
    CHECK_EQ(fxr_recip_q(INT32_MIN, 0, 0), 0);
    CHECK_EQ(fxr_recip_q(5, INT_MAX, INT_MAX), INT32_MAX);
    CHECK_EQ(fxr_recip_q(5, INT_MIN, INT_MIN), 0);
}

static void test_sqrt(void)
{
    uint64_t x;
    uint32_t r;
    int ok = 1;
    CHECK_EQ(fxr_isqrt64(0U), 0);
    CHECK_EQ(fxr_isqrt64(1U), 1);
    CHECK_EQ(fxr_isqrt64(3U), 1);
    CHECK_EQ(fxr_isqrt64(4U), 2);
    CHECK_EQ(fxr_isqrt64(UINT64_MAX), UINT32_MAX);
    CHECK_EQ(fxr_isqrt64(UINT64_C(0xFFFFFFFE00000001)), UINT32_MAX); /* (2^32-1)^2 */
    CHECK_EQ(fxr_isqrt64(UINT64_C(0xFFFFFFFE00000000)), UINT32_MAX - 1U);
    CHECK_EQ(fxr_isqrt64(UINT64_C(1) << 62), UINT32_C(1) << 31);
    for (x = 0U; x < 200000U; x++)
    {
        r = fxr_isqrt64(x);
        ok &= ((uint64_t)r * r <= x) && (((uint64_t)r + 1U) * ((uint64_t)r + 1U) > x);
    }
    check(ok, "isqrt64 exhaustive 0..2e5", __LINE__, 0, 0);
    CHECK_EQ(fxr_sqrt_q(0, 16), 0);
    CHECK_EQ(fxr_sqrt_q(-1, 16), 0);
    CHECK_EQ(fxr_sqrt_q(INT32_MIN, 30), 0);
    CHECK_EQ(fxr_sqrt_q(1 << 16, 16), 1 << 16);
    CHECK_EQ(fxr_sqrt_q(4 << 16, 16), 2 << 16);
    CHECK_EQ(fxr_sqrt_q(INT32_MIN + 1, 16), 0);
    CHECK_EQ(fxr_sqrt_q(INT32_MAX, 31), INT32_MAX); /* 2147483647.49999 */
    CHECK_EQ(fxr_sqrt_q(INT32_MAX, 0), 46341);      /* 46340.95 */
    CHECK_EQ(fxr_sqrt_q(1, 30), 32768);             /* sqrt(2^-30) = 2^-15 */
    CHECK_EQ(fxr_sqrt_q(INT32_MAX, 32), INT32_MAX); /* saturates */
    CHECK_EQ(fxr_sqrt_qq(2, 0, 30), 1518500250);    /* sqrt(2) in Q30 */
    CHECK_EQ(fxr_sqrt_qq(2, 0, 31), INT32_MAX);     /* sqrt(2) >= 1: sat */
    CHECK_EQ(fxr_sqrt_qq(4, 0, -1), 1);             /* 2 in Q-1 */
    CHECK_EQ(fxr_sqrt_qq(2, 0, -1), 1);             /* 1.41/2 -> 1 */
    CHECK_EQ(fxr_sqrt_qq(1, 0, -1), 1);             /* 0.5 tie -> 1 */
    CHECK_EQ(fxr_sqrt_qq(INT32_MAX, 0, -16), 1);    /* 46341/65536 -> 1 */
    CHECK_EQ(fxr_sqrt_qq(INT32_MAX, 64, 0), 0);
    CHECK_EQ(fxr_sqrt_qq(INT32_MAX, INT_MIN, INT_MAX), INT32_MAX);
    CHECK_EQ(fxr_sqrt_qq(INT32_MAX, INT_MAX, INT_MIN), 0);
}

static void test_exp_tanh(void)
{
    int32_t x;
    int32_t prev = INT32_MAX;
    int mono = 1;
    int odd = 1;
    int err = 1;
    CHECK_EQ(fxr_exp_neg_q30(0), FXR_Q30_ONE);
    CHECK_EQ(fxr_exp_neg_q30(-1), FXR_Q30_ONE);
    CHECK_EQ(fxr_exp_neg_q30(INT32_MIN), FXR_Q30_ONE);
    CHECK_EQ(fxr_exp_neg_q30(1 << 16), 395007542); /* exp(-1) */
    CHECK_EQ(fxr_exp_neg_q30(22 << 16), 0);
    CHECK_EQ(fxr_exp_neg_q30(INT32_MAX), 0);
    for (x = 0; x < (23 << 16); x += 97)
    {
        const int32_t e = fxr_exp_neg_q30(x);
        mono &= (e <= prev);
        prev = e;
        err &= (err_lsb(e, exp(-ldexp((double)x, -16)), 30) <= 0.51);
    }
    check(mono, "exp_neg monotone", __LINE__, 0, 0);
    check(err, "exp_neg sweep error <= 0.51 LSB", __LINE__, 0, 0);
    CHECK_EQ(fxr_tanh_q16(0), 0);
    CHECK_EQ(fxr_tanh_q16(1 << 16), 817755498); /* tanh(1) */
    CHECK_EQ(fxr_tanh_q16(-(1 << 16)), -817755498);
    CHECK_EQ(fxr_tanh_q16(1 << 15), 496194519); /* tanh(0.5) */
    CHECK_EQ(fxr_tanh_q16(12 << 16), FXR_Q30_ONE);
    CHECK_EQ(fxr_tanh_q16((12 << 16) - 1), FXR_Q30_ONE);
    CHECK_EQ(fxr_tanh_q16(INT32_MAX), FXR_Q30_ONE);
    CHECK_EQ(fxr_tanh_q16(INT32_MIN), -FXR_Q30_ONE);
    CHECK_EQ(fxr_tanh_q16(1), 16384); /* tanh(2^-16) */
    prev = INT32_MIN;
    mono = 1;
    err = 1;
    for (x = -(13 << 16); x < (13 << 16); x += 89)
    {
        const int32_t t = fxr_tanh_q16(x);
        mono &= (t >= prev);
        prev = t;
        odd &= (fxr_tanh_q16(-x) == -t);
        err &= (err_lsb(t, tanh(ldexp((double)x, -16)), 30) <= 0.51);
    }
    check(mono, "tanh monotone", __LINE__, 0, 0);
    check(odd, "tanh odd", __LINE__, 0, 0);
    check(err, "tanh sweep error <= 0.51 LSB", __LINE__, 0, 0);
}

static void test_trig(void)
{
    int64_t x;
    int32_t s;
    int32_t c;
    int32_t v = 0;
    int32_t w = 0;
    int sym = 1;
    int err = 1;
    int pyth = 1;
    const int32_t half_pi_q29 = 843314857; /* round(pi/2 * 2^29) */
    CHECK_EQ(fxr_cos_q30(0), FXR_Q30_ONE);
    CHECK_EQ(fxr_sin_q30(0), 0);
    CHECK_EQ(fxr_cos2_q30(0), FXR_Q30_ONE);
    CHECK_EQ(fxr_sin_q30(half_pi_q29), FXR_Q30_ONE);
    CHECK_EQ(fxr_cos_q30(half_pi_q29), -1);       /* -0.93 LSB */
    CHECK_EQ(fxr_cos_q30(INT32_MIN), -701844494); /* cos(-4) */
    CHECK_EQ(fxr_cos_q30(INT32_MAX), -701844495); /* cos(4 - 2^-29) */
    CHECK_EQ(fxr_sin_q30(1), 2);                  /* sin(2^-29) */
    CHECK_EQ(fxr_sin_q30(-1), -2);
    fxr_sincos_q30(123456789, &s, &c);
    CHECK_EQ(s, fxr_sin_q30(123456789));
    CHECK_EQ(c, fxr_cos_q30(123456789));
    fxr_sincos_q30(123456789, NULL, NULL);
    for (x = INT32_MIN + 1; x <= INT32_MAX; x += 65537)
    {
        const int32_t t = (int32_t)x;
        const double th = ldexp((double)t, -29);
        s = fxr_sin_q30(t);
        c = fxr_cos_q30(t);
        sym &= (fxr_sin_q30(-t) == -s) && (fxr_cos_q30(-t) == c);
        err &= (err_lsb(s, sin(th), 30) <= 0.51) && (err_lsb(c, cos(th), 30) <= 0.51);
        err &= (err_lsb(fxr_cos2_q30(t), cos(th) * cos(th), 30) <= 0.51);
        /* s^2 + c^2 = 1 within the rounding of the two results */
        pyth &= (llabs((long long)fxr_mul_q30(s, s) + fxr_mul_q30(c, c) - FXR_Q30_ONE) <= 3);
    }
    check(sym, "sin odd / cos even", __LINE__, 0, 0);
    check(err, "sin/cos/cos2 sweep error <= 0.51 LSB", __LINE__, 0, 0);
    check(pyth, "sin^2 + cos^2 = 1", __LINE__, 0, 0);

    CHECK_EQ(fxr_tan_q23(0, &v), FXR_OK);
    CHECK_EQ(v, 0);
    CHECK_EQ(fxr_sec2_q23(0, &v), FXR_OK);
    CHECK_EQ(v, 1 << 23);
    CHECK_EQ(fxr_tan_q23(FXR_THETA_MAX_Q29, &v), FXR_OK);
    CHECK_EQ(v, 118291284); /* tan(1.5) */
    CHECK_EQ(fxr_tan_q23(FXR_THETA_MAX_Q29 + 1, &w), FXR_SATURATED);
    CHECK_EQ(w, v);
    CHECK_EQ(fxr_tan_q23(INT32_MAX, &w), FXR_SATURATED);
    CHECK_EQ(w, v);
    CHECK_EQ(fxr_tan_q23(INT32_MIN, &w), FXR_SATURATED);
    CHECK_EQ(w, -v);
    CHECK_EQ(fxr_tan_q23(-FXR_THETA_MAX_Q29, &w), FXR_OK);
    CHECK_EQ(w, -v);
    CHECK_EQ(fxr_sec2_q23(FXR_THETA_MAX_Q29, &v), FXR_OK);
    CHECK_EQ(v, 1676463682); /* sec^2(1.5) */
    CHECK_EQ(fxr_sec2_q23(FXR_THETA_MAX_Q29 + 1, &w), FXR_SATURATED);
    CHECK_EQ(w, v);
    CHECK_EQ(fxr_sec2_q23(INT32_MIN, &w), FXR_SATURATED);
    CHECK_EQ(w, v);
    CHECK_EQ(fxr_sec2_q23(half_pi_q29, &w), FXR_SATURATED);
    CHECK_EQ(w, v);
    err = 1;
    for (x = -FXR_THETA_MAX_Q29; x <= FXR_THETA_MAX_Q29; x += 40009)
    {
        const double th = ldexp((double)x, -29);
        err &= (fxr_tan_q23((int32_t)x, &v) == FXR_OK) && (err_lsb(v, tan(th), 23) <= 0.51);
        err &= (fxr_sec2_q23((int32_t)x, &v) == FXR_OK);
        err &= (err_lsb(v, 1.0 / (cos(th) * cos(th)), 23) <= 0.51);
    }
    check(err, "tan/sec2 sweep error <= 0.51 LSB and FXR_OK", __LINE__, 0, 0);
}

int main(void)
{
    test_saturation();
    test_shift_round();
    test_mul();
    test_div();
    test_sqrt();
    test_exp_tanh();
    test_trig();
    return check_summary("fx_ref");
}
