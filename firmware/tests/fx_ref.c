/**
 * @file    fx_ref.c
 * @brief   Exact, general fixed-point functions: test references, not part of the firmware
 *          (contracts in fx_ref.h; the firmware's own library is src/fixmath.h).
 *
 * Implementation notes
 * - All internal arithmetic is on unsigned magnitudes with an explicit sign, so that no
 *   signed value is ever shifted, no signed operation can overflow, and rounding is
 *   symmetric (ties away from zero).
 * - Every shift count is checked to lie in [0, 63] before the shift is performed.
 * - Transcendental functions are evaluated in Q61/Q62 with exact 128-bit products and
 *   rounded once to the output format, so their error is the final rounding (0.5 LSB) plus
 *   an approximation error far below 0.01 LSB.
 * - The constants were computed with 80-digit decimal arithmetic (Python decimal) and
 *   rounded to nearest; each comment gives the exact definition.
 */
#include "fx_ref.h"

#include "fixmath.h"

#include <stdbool.h>
#include <stddef.h>

/* ---------------------------------------------------------------------------------------
 * Constants
 * ------------------------------------------------------------------------------------- */

#define FXR_U32_CAP   ((uint64_t)0x100000000U) /* 2^32 > any int32 magnitude */
#define FXR_INT32_MAG ((uint64_t)0x80000000U)  /* 2^31 = |INT32_MIN| */
#define FXR_ONE_Q62   ((uint64_t)0x4000000000000000U)
#define FXR_ONE_Q63   ((uint64_t)0x8000000000000000U)
#define FXR_I32_MIN   ((int32_t)INT32_MIN)
#define FXR_I32_MAX   ((int32_t)INT32_MAX)

#define FXR_TANH_SAT_X_Q16 ((uint64_t)786432U) /* 12.0 in Q16 */

/* ---------------------------------------------------------------------------------------
 * Internal types
 * ------------------------------------------------------------------------------------- */

/** sin and cos of the core, signed Q62 (|value| <= 2^62). */
typedef struct
{
    int64_t s;
    int64_t c;
} fxr_sc_t;

/* ---------------------------------------------------------------------------------------
 * Internal helpers (magnitudes, shifts, 128-bit product, long division)
 * ------------------------------------------------------------------------------------- */

/* Apply a sign to a magnitude and saturate to int32.  Exact or saturated. */
static int32_t fxr_sat_mag(bool neg, uint64_t mag)
{
    int32_t r;
    if (neg)
    {
        r = (mag >= FXR_INT32_MAG) ? FXR_I32_MIN : -(int32_t)mag;
    }
    else
    {
        r = (mag > (uint64_t)FXR_I32_MAX) ? FXR_I32_MAX : (int32_t)mag;
    }
    return r;
}

/* Clamp an int to [lo, hi] as int32_t.  Exact. */
static int32_t fxr_clamp_int(int v, int32_t lo, int32_t hi)
{
    int32_t r;
    if (v < (int)lo)
    {
        r = lo;
    }
    else if (v > (int)hi)
    {
        r = hi;
    }
    else
    {
        r = (int32_t)v;
    }
    return r;
}

/* round(mag / 2^s) for s >= 1 (ties up on the magnitude).  Exact rounding. */
static uint64_t fxr_urshift_round(uint64_t mag, int32_t s)
{
    uint64_t r;
    if (s > 64)
    {
        r = 0U;
    }
    else if (s == 64)
    {
        r = mag >> 63U;
    }
    else
    {
        const uint32_t us = (uint32_t)s;
        const uint32_t us1 = us - 1U;
        r = (mag >> us) + ((mag >> us1) & 1U); /* + first bit shifted out */
    }
    return r;
}

/* min(mag * 2^n, cap) for n >= 0 and cap <= 2^63.  Exact or saturated to cap. */
static uint64_t fxr_ulshift_sat(uint64_t mag, int32_t n, uint64_t cap)
{
    uint64_t r;
    if (mag == 0U)
    {
        r = 0U;
    }
    else if (n >= 63)
    {
        r = cap;
    }
    else if (mag > (cap >> (uint32_t)n))
    {
        r = cap;
    }
    else
    {
        r = mag << (uint32_t)n;
    }
    return r;
}

/*
 * min(round(n * 2^s / d), 2^32) for d in [1, 2^63], s >= 0 (ties up).  Restoring long
 * division: q0 = n / d, then one quotient bit per step (at most 96 steps; beyond 96 the
 * result always reaches the cap for n >= 1), with early exit at the cap.  Exact rounding
 * below the cap.
 */
static uint64_t fxr_udiv_shl_round(uint64_t n, uint64_t d, int32_t s)
{
    uint64_t q = n / d;
    uint64_t r = n % d;
    const int32_t steps = (s > 96) ? 96 : s;
    int32_t i = 0;
    bool capped = (q >= FXR_U32_CAP);
    while ((!capped) && (i < steps))
    {
        q <<= 1U;
        r <<= 1U;
        if (r >= d)
        {
            r -= d;
            q += 1U;
        }
        capped = (q >= FXR_U32_CAP);
        i++;
    }
    if ((!capped) && (r >= (d - r)))
    {
        q += 1U;
    }
    return capped ? FXR_U32_CAP : q;
}

/* Signed quotient round(nm * 2^shift / dm), dm in [1, 2^31], nm <= 2^31, saturated. */
static int32_t fxr_div_mag(bool neg, uint64_t nm, uint64_t dm, int32_t shift)
{
    uint64_t q;
    if (shift >= 0)
    {
        q = fxr_udiv_shl_round(nm, dm, shift);
    }
    else if (shift >= -32)
    {
        q = fxr_udiv_shl_round(nm, dm << (uint32_t)(-shift), 0);
    }
    else
    {
        q = 0U; /* nm <= 2^31 and dm * 2^33 >= 2^33: the exact quotient is < 1/4 */
    }
    return fxr_sat_mag(neg, q);
}

/* round(sqrt(n) / 2^m) for m >= 0 (ties up); n < 2^63 if m == 0, n < 2^33 if m >= 1. */
static uint64_t fxr_sqrt_round_shr(uint64_t n, int32_t m)
{
    uint64_t t;
    if (m == 0)
    {
        t = fxr_isqrt64(n);
        if ((n - (t * t)) > t)
        {
            t += 1U; /* n >= t^2 + t + 1 > (t + 1/2)^2; ties cannot occur */
        }
    }
    else
    {
        const uint32_t two_m = 2U * (uint32_t)m;
        uint64_t thr;
        t = (m >= 32) ? 0U : (uint64_t)fxr_isqrt64(n >> two_m);
        /* sqrt(n) / 2^m >= t + 1/2  <=>  n >= (2t + 1)^2 * 4^(m - 1); n < 2^33 here, so
         * t < 2^17 and a threshold saturated at 2^63 correctly means "no rounding up". */
        thr = (2U * t) + 1U;
        thr = fxr_ulshift_sat(thr * thr, (2 * m) - 2, FXR_ONE_Q63);
        if (n >= thr)
        {
            t += 1U;
        }
    }
    return t;
}

/* round(sqrt(x / 2^q_in) * 2^q_out) for x > 0, q_in, q_out in [-64, 64]; saturated. */
static int32_t fxr_sqrt_impl(int32_t x, int32_t q_in, int32_t q_out)
{
    const int32_t e = (2 * q_out) - q_in; /* result = round(sqrt(x * 2^e)) */
    const uint64_t xm = (x > 0) ? (uint64_t)x : 0U;
    uint64_t r;
    if (xm == 0U)
    {
        r = 0U;
    }
    else if (e >= 0)
    {
        /* x * 2^e >= 2^62 means sqrt >= 2^31: saturate (checked without overflow). */
        if ((e >= 62) || (xm >= (FXR_ONE_Q62 >> (uint32_t)e)))
        {
            r = FXR_INT32_MAG;
        }
        else
        {
            r = fxr_sqrt_round_shr(xm << (uint32_t)e, 0);
        }
    }
    else if ((e % 2) == 0)
    {
        r = fxr_sqrt_round_shr(xm, -e / 2); /* sqrt(x) / 2^(-e/2) */
    }
    else
    {
        r = fxr_sqrt_round_shr(2U * xm, (1 - e) / 2); /* sqrt(2x) / 2^((1-e)/2) */
    }
    return fxr_sat_mag(false, r);
}

/* cos t and |sin t| in Q62 for |t| <= pi/4 given as a Q61 magnitude. */
static void fxr_sincos_reduced(uint64_t tm, uint64_t *sm, uint64_t *cm)
{
    /* cos t = sum_k (-1)^k z^k / (2k)!, z = t^2; 1/(2k)! in Q62.  Truncation < 1e-15. */
    static const uint64_t cos_coef_q62[8] = {
        4611686018427387904U, 2305843009213693952U, 192153584101141163U, 6405119470038039U,
        114377133393536U,     1270857037706U,       9627704831U,         52899477U};
    /* sin(t) / t = sum_k (-1)^k z^k / (2k+1)!; 1/(2k+1)! in Q62.  Truncation < 1e-16. */
    static const uint64_t sinc_coef_q62[8] = {
        4611686018427387904U, 768614336404564651U, 38430716820228233U, 915017067148291U,
        12708570377060U,      115532457973U,       740592679U,         3526632U};
    const uint64_t z = fx_umul_shr(tm, tm, 60); /* t^2, Q62 */
    *cm = fx_alt_poly_q62(cos_coef_q62, 8U, z);
    *sm = fx_umul_shr(tm, fx_alt_poly_q62(sinc_coef_q62, 8U, z), 61); /* Q61 x Q62 -> Q62 */
}

/* Core: sin and cos of theta (Q29, any value) in Q62, error < 2^-60. */
static fxr_sc_t fxr_sincos_q62(int32_t theta_q29)
{
    /* k * pi/2 in Q61, k = 0..3: round(k * pi/2 * 2^61). */
    static const uint64_t kpi2_q61[4] = {0U, 3622009729038561421U, 7244019458077122842U,
                                         10866029187115684264U};
    /* Quadrant thresholds (2j + 1) * pi/4 in Q61, j = 0..2. */
    static const uint64_t qtr_q61[3] = {1811004864519280711U, 5433014593557842132U,
                                        9055024322596403553U};
    const uint64_t a = fx_mag64((int64_t)theta_q29) << 32U; /* |theta| in Q61, <= 2^63 */
    uint32_t k = 0U;
    bool tneg;
    uint64_t sm = 0U;
    uint64_t cm = 0U;
    int64_t st;
    int64_t ct;
    fxr_sc_t r;
    while ((k < 3U) && (a > qtr_q61[k]))
    {
        k++;
    }
    /* t = |theta| - k pi/2, exact up to the 2^-62 rounding of the constant */
    tneg = (a < kpi2_q61[k]);
    fxr_sincos_reduced(tneg ? (kpi2_q61[k] - a) : (a - kpi2_q61[k]), &sm, &cm);
    st = tneg ? -(int64_t)sm : (int64_t)sm;
    ct = (int64_t)cm;
    switch (k)
    {
        case 0U:
            r.s = st;
            r.c = ct;
            break;
        case 1U:
            r.s = ct;
            r.c = -st;
            break;
        case 2U:
            r.s = -st;
            r.c = -ct;
            break;
        default:
            r.s = -ct;
            r.c = st;
            break;
    }
    if (theta_q29 < 0)
    {
        r.s = -r.s;
    }
    return r;
}

/* Clamp theta to [-theta_max, theta_max]; reports whether it was clamped. */
static fxr_status_t fxr_guard_theta(int32_t theta_q29, int32_t *clamped)
{
    fxr_status_t st = FXR_OK;
    *clamped = theta_q29;
    if (theta_q29 > FXR_THETA_MAX_Q29)
    {
        *clamped = FXR_THETA_MAX_Q29;
        st = FXR_SATURATED;
    }
    else if (theta_q29 < -FXR_THETA_MAX_Q29)
    {
        *clamped = -FXR_THETA_MAX_Q29;
        st = FXR_SATURATED;
    }
    else
    {
        /* inside the domain */
    }
    return st;
}

/* ---------------------------------------------------------------------------------------
 * Saturation and basic arithmetic
 * ------------------------------------------------------------------------------------- */

int32_t fxr_sat32(int64_t v)
{
    int32_t r;
    if (v > (int64_t)FXR_I32_MAX)
    {
        r = FXR_I32_MAX;
    }
    else if (v < (int64_t)FXR_I32_MIN)
    {
        r = FXR_I32_MIN;
    }
    else
    {
        r = (int32_t)v;
    }
    return r;
}

int32_t fxr_add_sat(int32_t a, int32_t b)
{
    return fxr_sat32((int64_t)a + (int64_t)b);
}

int32_t fxr_sub_sat(int32_t a, int32_t b)
{
    return fxr_sat32((int64_t)a - (int64_t)b);
}

int32_t fxr_neg_sat(int32_t a)
{
    return fxr_sat32(-(int64_t)a);
}

int32_t fxr_abs_sat(int32_t a)
{
    return fxr_sat_mag(false, fx_mag64((int64_t)a));
}

int32_t fxr_shift_round(int64_t v, int shift)
{
    const int32_t s = fxr_clamp_int(shift, -64, 65);
    uint64_t m = fx_mag64(v);
    if (s > 0)
    {
        m = fxr_urshift_round(m, s);
    }
    else if (s < 0)
    {
        m = fxr_ulshift_sat(m, -s, FXR_INT32_MAG);
    }
    else
    {
        /* saturate only */
    }
    return fxr_sat_mag(v < 0, m);
}

/* ---------------------------------------------------------------------------------------
 * Multiplication
 * ------------------------------------------------------------------------------------- */

int32_t fxr_mul_q(int32_t a, int32_t b, int shift)
{
    return fxr_shift_round((int64_t)a * (int64_t)b, shift);
}

int32_t fxr_mul_q31(int32_t a, int32_t b)
{
    return fxr_mul_q(a, b, 31);
}

int32_t fxr_mul_q30(int32_t a, int32_t b)
{
    return fxr_mul_q(a, b, 30);
}

int32_t fxr_mul_q16(int32_t a, int32_t b)
{
    return fxr_mul_q(a, b, 16);
}

int32_t fxr_mul_q15(int32_t a, int32_t b)
{
    return fxr_mul_q(a, b, 15);
}

/* ---------------------------------------------------------------------------------------
 * Division and reciprocal
 * ------------------------------------------------------------------------------------- */

int32_t fxr_div_q(int32_t num, int32_t den, int shift)
{
    int32_t r;
    if (den == 0)
    {
        if (num > 0)
        {
            r = FXR_I32_MAX;
        }
        else if (num < 0)
        {
            r = -FXR_I32_MAX;
        }
        else
        {
            r = 0;
        }
    }
    else
    {
        r = fxr_div_mag((num < 0) != (den < 0), fx_mag64((int64_t)num), fx_mag64((int64_t)den),
                        fxr_clamp_int(shift, -64, 96));
    }
    return r;
}

int32_t fxr_recip_q(int32_t x, int q_in, int q_out)
{
    const int32_t s = fxr_clamp_int(q_in, -64, 64) + fxr_clamp_int(q_out, -64, 64);
    int32_t r;
    if (x == 0)
    {
        r = FXR_I32_MAX;
    }
    else
    {
        r = fxr_div_mag(x < 0, 1U, fx_mag64((int64_t)x), s);
    }
    return r;
}

/* ---------------------------------------------------------------------------------------
 * Square root
 * ------------------------------------------------------------------------------------- */

uint32_t fxr_isqrt64(uint64_t x)
{
    uint64_t rem = x;
    uint64_t root = 0U;
    uint64_t bit = FXR_ONE_Q62;
    while (bit > rem)
    {
        bit >>= 2U;
    }
    while (bit != 0U)
    {
        if (rem >= (root + bit))
        {
            rem -= root + bit;
            root = (root >> 1U) + bit;
        }
        else
        {
            root >>= 1U;
        }
        bit >>= 2U;
    }
    return (uint32_t)root;
}

int32_t fxr_sqrt_qq(int32_t x, int q_in, int q_out)
{
    return fxr_sqrt_impl(x, fxr_clamp_int(q_in, -64, 64), fxr_clamp_int(q_out, -64, 64));
}

int32_t fxr_sqrt_q(int32_t x, int q)
{
    const int32_t qc = fxr_clamp_int(q, -64, 64);
    return fxr_sqrt_impl(x, qc, qc);
}

/* ---------------------------------------------------------------------------------------
 * Exponential and hyperbolic tangent
 * ------------------------------------------------------------------------------------- */

int32_t fxr_exp_neg_q30(int32_t x_q16)
{
    return fx_exp_neg_q30(x_q16);
}

int32_t fxr_tanh_q16(int32_t x_q16)
{
    const uint64_t ax = fx_mag64((int64_t)x_q16);
    uint64_t t;
    if (ax >= FXR_TANH_SAT_X_Q16)
    {
        t = (uint64_t)FXR_Q30_ONE;
    }
    else
    {
        const uint32_t y = 2U * (uint32_t)ax;    /* 2|x| in Q16, < 2^21 */
        const uint64_t e = fx_exp_neg_u(y, 62U); /* exp(-2|x|), Q62 */
        t = fxr_udiv_shl_round(FXR_ONE_Q62 - e, FXR_ONE_Q62 + e, 30);
    }
    return fxr_sat_mag(x_q16 < 0, t);
}

/* ---------------------------------------------------------------------------------------
 * Trigonometry
 * ------------------------------------------------------------------------------------- */

int32_t fxr_sin_q30(int32_t theta_q29)
{
    return fxr_shift_round(fxr_sincos_q62(theta_q29).s, 32);
}

int32_t fxr_cos_q30(int32_t theta_q29)
{
    return fxr_shift_round(fxr_sincos_q62(theta_q29).c, 32);
}

void fxr_sincos_q30(int32_t theta_q29, int32_t *sin_q30, int32_t *cos_q30)
{
    const fxr_sc_t sc = fxr_sincos_q62(theta_q29);
    if (sin_q30 != NULL)
    {
        *sin_q30 = fxr_shift_round(sc.s, 32);
    }
    if (cos_q30 != NULL)
    {
        *cos_q30 = fxr_shift_round(sc.c, 32);
    }
}

int32_t fxr_cos2_q30(int32_t theta_q29)
{
    const uint64_t cm = fx_mag64(fxr_sincos_q62(theta_q29).c);
    return fxr_sat_mag(false, fx_umul_shr(cm, cm, 94)); /* Q124 -> Q30 */
}

fxr_status_t fxr_tan_q23(int32_t theta_q29, int32_t *tan_q23)
{
    int32_t th = 0;
    const fxr_status_t st = fxr_guard_theta(theta_q29, &th);
    const fxr_sc_t sc = fxr_sincos_q62(th);
    /* |sin| / cos (cos >= cos(1.5) > 0.07) with 23 fraction bits, exact long division */
    const uint64_t q = fxr_udiv_shl_round(fx_mag64(sc.s), fx_mag64(sc.c), 23);
    *tan_q23 = fxr_sat_mag(sc.s < 0, q);
    return st;
}

fxr_status_t fxr_sec2_q23(int32_t theta_q29, int32_t *sec2_q23)
{
    int32_t th = 0;
    const fxr_status_t st = fxr_guard_theta(theta_q29, &th);
    const uint64_t cm = fx_mag64(fxr_sincos_q62(th).c);
    const uint64_t c2 = fx_umul_shr(cm, cm, 62); /* cos^2 >= 0.005, Q62 */
    /* 1.0 / cos^2 (both Q62) with 23 fraction bits, exact long division */
    *sec2_q23 = fxr_sat_mag(false, fxr_udiv_shl_round(FXR_ONE_Q62, c2, 23));
    return st;
}
