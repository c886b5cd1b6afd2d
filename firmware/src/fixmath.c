/**
 * @file    fixmath.c
 * @brief   Fixed-point math library of the ASEHA ECU firmware (see fixmath.h for the
 *          contract of every public function: Q formats, rounding, saturation, error).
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
#include "fixmath.h"

#include <stdbool.h>
#include <stddef.h>

/* ---------------------------------------------------------------------------------------
 * Constants
 * ------------------------------------------------------------------------------------- */

#define FX_U32_CAP     ((uint64_t)0x100000000U)        /* 2^32 > any int32 magnitude */
#define FX_INT32_MAG   ((uint64_t)0x80000000U)         /* 2^31 = |INT32_MIN| */
#define FX_LO32_MASK   ((uint64_t)0xFFFFFFFFU)
#define FX_ONE_Q62     ((uint64_t)0x4000000000000000U)
#define FX_ONE_Q63     ((uint64_t)0x8000000000000000U)
#define FX_I32_MIN     ((int32_t)INT32_MIN)
#define FX_I32_MAX     ((int32_t)INT32_MAX)

#define FX_EXP_MAX_X_Q16    ((int32_t)1441792)          /* 22.0 in Q16: exp(-22) 2^30 < 0.5 */
#define FX_TANH_SAT_X_Q16   ((uint64_t)786432U)         /* 12.0 in Q16 */

/* ---------------------------------------------------------------------------------------
 * Internal types
 * ------------------------------------------------------------------------------------- */

/** 128-bit unsigned value. */
typedef struct
{
    uint64_t hi;
    uint64_t lo;
} fx_u128_t;

/** sin and cos of the core, signed Q62 (|value| <= 2^62). */
typedef struct
{
    int64_t s;
    int64_t c;
} fx_sc_t;

/* ---------------------------------------------------------------------------------------
 * Internal helpers (magnitudes, shifts, 128-bit product, long division)
 * ------------------------------------------------------------------------------------- */

/* |v| as uint64 (well defined for INT64_MIN).  Exact. */
static uint64_t fx_mag64(int64_t v)
{
    uint64_t m = (uint64_t)v;
    if (v < 0)
    {
        m = (uint64_t)0U - m;
    }
    return m;
}

/* Apply a sign to a magnitude and saturate to int32.  Exact or saturated. */
static int32_t fx_sat_mag(bool neg, uint64_t mag)
{
    int32_t r;
    if (neg)
    {
        r = (mag >= FX_INT32_MAG) ? FX_I32_MIN : -(int32_t)mag;
    }
    else
    {
        r = (mag > (uint64_t)FX_I32_MAX) ? FX_I32_MAX : (int32_t)mag;
    }
    return r;
}

/* Clamp an int to [lo, hi] as int32_t.  Exact. */
static int32_t fx_clamp_int(int v, int32_t lo, int32_t hi)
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
static uint64_t fx_urshift_round(uint64_t mag, int32_t s)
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
        r = (mag >> us) + ((mag >> us1) & 1U);   /* + first bit shifted out */
    }
    return r;
}

/* min(mag * 2^n, cap) for n >= 0 and cap <= 2^63.  Exact or saturated to cap. */
static uint64_t fx_ulshift_sat(uint64_t mag, int32_t n, uint64_t cap)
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

/* Exact 64 x 64 -> 128-bit unsigned product from four 32 x 32 -> 64 products. */
static fx_u128_t fx_umul128(uint64_t a, uint64_t b)
{
    const uint64_t al = a & FX_LO32_MASK;
    const uint64_t ah = a >> 32U;
    const uint64_t bl = b & FX_LO32_MASK;
    const uint64_t bh = b >> 32U;
    const uint64_t p0 = al * bl;
    const uint64_t p1 = al * bh;
    const uint64_t p2 = ah * bl;
    const uint64_t mid = (p0 >> 32U) + (p1 & FX_LO32_MASK) + (p2 & FX_LO32_MASK);
    fx_u128_t r;
    r.lo = ((mid & FX_LO32_MASK) << 32U) | (p0 & FX_LO32_MASK);
    r.hi = (ah * bh) + (p1 >> 32U) + (p2 >> 32U) + (mid >> 32U);
    return r;
}

/* round(a * b / 2^s) for s >= 1, ties up; saturates to UINT64_MAX.  Exact rounding. */
static uint64_t fx_umul_shr(uint64_t a, uint64_t b, int32_t s)
{
    const fx_u128_t p = fx_umul128(a, b);
    const uint32_t us = (s > 0) ? (uint32_t)s : 1U;
    uint64_t q = 0U;
    uint64_t rb = 0U;
    bool ovf = false;
    if (us >= 129U)
    {
        /* a * b < 2^128 <= 2^(s - 1): rounds to 0 */
    }
    else if (us == 128U)
    {
        rb = p.hi >> 63U;
    }
    else if (us > 64U)
    {
        q = p.hi >> (us - 64U);
        rb = (p.hi >> (us - 65U)) & 1U;
    }
    else if (us == 64U)
    {
        q = p.hi;
        rb = p.lo >> 63U;
    }
    else
    {
        ovf = (p.hi >> us) != 0U;
        q = (p.hi << (64U - us)) | (p.lo >> us);
        rb = (p.lo >> (us - 1U)) & 1U;
    }
    if (ovf || ((q == UINT64_MAX) && (rb != 0U)))
    {
        q = UINT64_MAX;
    }
    else
    {
        q += rb;
    }
    return q;
}

/*
 * min(round(n * 2^s / d), 2^32) for d in [1, 2^63], s >= 0 (ties up).  Restoring long
 * division: q0 = n / d, then one quotient bit per step (at most 96 steps; beyond 96 the
 * result always reaches the cap for n >= 1), with early exit at the cap.  Exact rounding
 * below the cap.
 */
static uint64_t fx_udiv_shl_round(uint64_t n, uint64_t d, int32_t s)
{
    uint64_t q = n / d;
    uint64_t r = n % d;
    const int32_t steps = (s > 96) ? 96 : s;
    int32_t i = 0;
    bool capped = (q >= FX_U32_CAP);
    while ((!capped) && (i < steps))
    {
        q <<= 1U;
        r <<= 1U;
        if (r >= d)
        {
            r -= d;
            q += 1U;
        }
        capped = (q >= FX_U32_CAP);
        i++;
    }
    if ((!capped) && (r >= (d - r)))
    {
        q += 1U;
    }
    return capped ? FX_U32_CAP : q;
}

/* Signed quotient round(nm * 2^shift / dm), dm in [1, 2^31], nm <= 2^31, saturated. */
static int32_t fx_div_mag(bool neg, uint64_t nm, uint64_t dm, int32_t shift)
{
    uint64_t q;
    if (shift >= 0)
    {
        q = fx_udiv_shl_round(nm, dm, shift);
    }
    else if (shift >= -32)
    {
        q = fx_udiv_shl_round(nm, dm << (uint32_t)(-shift), 0);
    }
    else
    {
        q = 0U; /* nm <= 2^31 and dm * 2^33 >= 2^33: the exact quotient is < 1/4 */
    }
    return fx_sat_mag(neg, q);
}

/* round(sqrt(n) / 2^m) for m >= 0 (ties up); n < 2^63 if m == 0, n < 2^33 if m >= 1. */
static uint64_t fx_sqrt_round_shr(uint64_t n, int32_t m)
{
    uint64_t t;
    if (m == 0)
    {
        t = fx_isqrt64(n);
        if ((n - (t * t)) > t)
        {
            t += 1U; /* n >= t^2 + t + 1 > (t + 1/2)^2; ties cannot occur */
        }
    }
    else
    {
        const uint32_t two_m = 2U * (uint32_t)m;
        uint64_t thr;
        t = (m >= 32) ? 0U : (uint64_t)fx_isqrt64(n >> two_m);
        /* sqrt(n) / 2^m >= t + 1/2  <=>  n >= (2t + 1)^2 * 4^(m - 1); n < 2^33 here, so
         * t < 2^17 and a threshold saturated at 2^63 correctly means "no rounding up". */
        thr = (2U * t) + 1U;
        thr = fx_ulshift_sat(thr * thr, (2 * m) - 2, FX_ONE_Q63);
        if (n >= thr)
        {
            t += 1U;
        }
    }
    return t;
}

/* round(sqrt(x / 2^q_in) * 2^q_out) for x > 0, q_in, q_out in [-64, 64]; saturated. */
static int32_t fx_sqrt_impl(int32_t x, int32_t q_in, int32_t q_out)
{
    const int32_t e = (2 * q_out) - q_in;  /* result = round(sqrt(x * 2^e)) */
    const uint64_t xm = (x > 0) ? (uint64_t)x : 0U;
    uint64_t r;
    if (xm == 0U)
    {
        r = 0U;
    }
    else if (e >= 0)
    {
        /* x * 2^e >= 2^62 means sqrt >= 2^31: saturate (checked without overflow). */
        if ((e >= 62) || (xm >= (FX_ONE_Q62 >> (uint32_t)e)))
        {
            r = FX_INT32_MAG;
        }
        else
        {
            r = fx_sqrt_round_shr(xm << (uint32_t)e, 0);
        }
    }
    else if ((e % 2) == 0)
    {
        r = fx_sqrt_round_shr(xm, -e / 2);             /* sqrt(x) / 2^(-e/2) */
    }
    else
    {
        r = fx_sqrt_round_shr(2U * xm, (1 - e) / 2);   /* sqrt(2x) / 2^((1-e)/2) */
    }
    return fx_sat_mag(false, r);
}

/* Alternating Horner sum_k (-1)^k c[k] z^k in Q62, z in Q62, 0 <= z < 1.  All partial
 * sums are in [0, c[k]] because c[k] > z * c[k + 1] for the Taylor coefficients used. */
static uint64_t fx_alt_poly_q62(const uint64_t c[], uint32_t n, uint64_t z)
{
    uint64_t h = c[n - 1U];
    uint32_t k;
    for (k = n - 1U; k > 0U; k--)
    {
        const uint64_t p = fx_umul_shr(h, z, 62);
        h = (c[k - 1U] > p) ? (c[k - 1U] - p) : 0U;
    }
    return h;
}

/* cos t and |sin t| in Q62 for |t| <= pi/4 given as a Q61 magnitude. */
static void fx_sincos_reduced(uint64_t tm, uint64_t *sm, uint64_t *cm)
{
    /* cos t = sum_k (-1)^k z^k / (2k)!, z = t^2; 1/(2k)! in Q62.  Truncation < 1e-15. */
    static const uint64_t cos_coef_q62[8] = {
        4611686018427387904U, 2305843009213693952U, 192153584101141163U,
        6405119470038039U, 114377133393536U, 1270857037706U, 9627704831U, 52899477U
    };
    /* sin(t) / t = sum_k (-1)^k z^k / (2k+1)!; 1/(2k+1)! in Q62.  Truncation < 1e-16. */
    static const uint64_t sinc_coef_q62[8] = {
        4611686018427387904U, 768614336404564651U, 38430716820228233U,
        915017067148291U, 12708570377060U, 115532457973U, 740592679U, 3526632U
    };
    const uint64_t z = fx_umul_shr(tm, tm, 60);                         /* t^2, Q62 */
    *cm = fx_alt_poly_q62(cos_coef_q62, 8U, z);
    *sm = fx_umul_shr(tm, fx_alt_poly_q62(sinc_coef_q62, 8U, z), 61);  /* Q61 x Q62 -> Q62 */
}

/* Core: sin and cos of theta (Q29, any value) in Q62, error < 2^-60. */
static fx_sc_t fx_sincos_q62(int32_t theta_q29)
{
    /* k * pi/2 in Q61, k = 0..3: round(k * pi/2 * 2^61). */
    static const uint64_t kpi2_q61[4] = {
        0U, 3622009729038561421U, 7244019458077122842U, 10866029187115684264U
    };
    /* Quadrant thresholds (2j + 1) * pi/4 in Q61, j = 0..2. */
    static const uint64_t qtr_q61[3] = {
        1811004864519280711U, 5433014593557842132U, 9055024322596403553U
    };
    const uint64_t a = fx_mag64((int64_t)theta_q29) << 32U; /* |theta| in Q61, <= 2^63 */
    uint32_t k = 0U;
    bool tneg;
    uint64_t sm = 0U;
    uint64_t cm = 0U;
    int64_t st;
    int64_t ct;
    fx_sc_t r;
    while ((k < 3U) && (a > qtr_q61[k]))
    {
        k++;
    }
    /* t = |theta| - k pi/2, exact up to the 2^-62 rounding of the constant */
    tneg = (a < kpi2_q61[k]);
    fx_sincos_reduced(tneg ? (kpi2_q61[k] - a) : (a - kpi2_q61[k]), &sm, &cm);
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

/* exp(-y) for y in Q16, 0 <= y < 2^22 (y < 64), as round(exp(-y) * 2^out_q), out_q <= 62.
 * exp(-y) = 2^-k * 2^-(i/32) * exp(-r ln2) with w = y log2(e) = k + i/32 + r in Q57. */
static uint64_t fx_exp_neg_core(uint32_t y_q16, int32_t out_q)
{
    /* 2^(-i/32) in Q63, i = 0..31. */
    static const uint64_t exp2_tab_q63[32] = {
        9223372036854775808U, 9025734193507008925U, 8832331321595618838U,
        8643072674415606502U, 8457869449776733335U, 8276634748336579668U,
        8099283532826439817U, 7925732588150922155U, 7755900482342532474U,
        7589707528352920109U, 7427075746662858866U, 7267928828693418961U,
        7112192101001162095U, 6959792490240559659U, 6810658488877194079U,
        6664720121635655541U, 6521908912666391106U, 6382157853416100552U,
        6245401371186603363U, 6111575298367424380U, 5980616842327661685U,
        5852464555953009676U, 5727058308814112983U, 5604339258952723100U,
        5484249825272419512U, 5366733660520940721U, 5251735624851448219U,
        5139201759950318048U, 5029079263719320435U, 4921316465500308116U,
        4815862801830788490U, 4712668792719003884U
    };
    /* exp(-v) = sum_k (-1)^k v^k / k!, 1/k! in Q62, k = 0..6; v < ln2/32: trunc < 5e-16. */
    static const uint64_t exp_coef_q62[7] = {
        4611686018427387904U, 4611686018427387904U, 2305843009213693952U,
        768614336404564651U, 192153584101141163U, 38430716820228233U, 6405119470038039U
    };
    const uint64_t log2e_q41 = 3172519945584U;        /* round(log2(e) * 2^41) */
    const uint64_t ln2_q64 = 12786308645202655660U;   /* round(ln(2) * 2^64) */
    const uint64_t w = (uint64_t)y_q16 * log2e_q41;   /* Q57, < 2^63.6 */
    const uint64_t kw = w >> 57U;                     /* integer part, <= 92 */
    const uint64_t f = w & ((FX_ONE_Q63 / 64U) - 1U); /* fraction, Q57 */
    const uint64_t iw = f >> 52U;                     /* 0..31 */
    const uint64_t r = f & ((FX_ONE_Q63 / 2048U) - 1U); /* Q57, < 1/32 */
    const uint64_t v = fx_umul_shr(r, ln2_q64, 59);   /* r ln2, Q57 x Q64 -> Q62 */
    const uint64_t p = fx_alt_poly_q62(exp_coef_q62, 7U, v);
    return fx_umul_shr(exp2_tab_q63[iw], p, (125 - out_q) + (int32_t)kw);
}

/* Clamp theta to [-theta_max, theta_max]; reports whether it was clamped. */
static fx_status_t fx_guard_theta(int32_t theta_q29, int32_t *clamped)
{
    fx_status_t st = FX_OK;
    *clamped = theta_q29;
    if (theta_q29 > FX_THETA_MAX_Q29)
    {
        *clamped = FX_THETA_MAX_Q29;
        st = FX_SATURATED;
    }
    else if (theta_q29 < -FX_THETA_MAX_Q29)
    {
        *clamped = -FX_THETA_MAX_Q29;
        st = FX_SATURATED;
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

int32_t fx_sat32(int64_t v)
{
    int32_t r;
    if (v > (int64_t)FX_I32_MAX)
    {
        r = FX_I32_MAX;
    }
    else if (v < (int64_t)FX_I32_MIN)
    {
        r = FX_I32_MIN;
    }
    else
    {
        r = (int32_t)v;
    }
    return r;
}

int32_t fx_add_sat(int32_t a, int32_t b)
{
    return fx_sat32((int64_t)a + (int64_t)b);
}

int32_t fx_sub_sat(int32_t a, int32_t b)
{
    return fx_sat32((int64_t)a - (int64_t)b);
}

int32_t fx_neg_sat(int32_t a)
{
    return fx_sat32(-(int64_t)a);
}

int32_t fx_abs_sat(int32_t a)
{
    return fx_sat_mag(false, fx_mag64((int64_t)a));
}

int32_t fx_shift_round(int64_t v, int shift)
{
    const int32_t s = fx_clamp_int(shift, -64, 65);
    uint64_t m = fx_mag64(v);
    if (s > 0)
    {
        m = fx_urshift_round(m, s);
    }
    else if (s < 0)
    {
        m = fx_ulshift_sat(m, -s, FX_INT32_MAG);
    }
    else
    {
        /* saturate only */
    }
    return fx_sat_mag(v < 0, m);
}

/* ---------------------------------------------------------------------------------------
 * Multiplication
 * ------------------------------------------------------------------------------------- */

int32_t fx_mul_q(int32_t a, int32_t b, int shift)
{
    return fx_shift_round((int64_t)a * (int64_t)b, shift);
}

int32_t fx_mul_q31(int32_t a, int32_t b)
{
    return fx_mul_q(a, b, 31);
}

int32_t fx_mul_q30(int32_t a, int32_t b)
{
    return fx_mul_q(a, b, 30);
}

int32_t fx_mul_q16(int32_t a, int32_t b)
{
    return fx_mul_q(a, b, 16);
}

int32_t fx_mul_q15(int32_t a, int32_t b)
{
    return fx_mul_q(a, b, 15);
}

/* ---------------------------------------------------------------------------------------
 * Division and reciprocal
 * ------------------------------------------------------------------------------------- */

int32_t fx_div_q(int32_t num, int32_t den, int shift)
{
    int32_t r;
    if (den == 0)
    {
        if (num > 0)
        {
            r = FX_I32_MAX;
        }
        else if (num < 0)
        {
            r = -FX_I32_MAX;
        }
        else
        {
            r = 0;
        }
    }
    else
    {
        r = fx_div_mag((num < 0) != (den < 0), fx_mag64((int64_t)num), fx_mag64((int64_t)den),
                       fx_clamp_int(shift, -64, 96));
    }
    return r;
}

int32_t fx_recip_q(int32_t x, int q_in, int q_out)
{
    const int32_t s = fx_clamp_int(q_in, -64, 64) + fx_clamp_int(q_out, -64, 64);
    int32_t r;
    if (x == 0)
    {
        r = FX_I32_MAX;
    }
    else
    {
        r = fx_div_mag(x < 0, 1U, fx_mag64((int64_t)x), s);
    }
    return r;
}

/* ---------------------------------------------------------------------------------------
 * Square root
 * ------------------------------------------------------------------------------------- */

uint32_t fx_isqrt64(uint64_t x)
{
    uint64_t rem = x;
    uint64_t root = 0U;
    uint64_t bit = FX_ONE_Q62;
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

int32_t fx_sqrt_qq(int32_t x, int q_in, int q_out)
{
    return fx_sqrt_impl(x, fx_clamp_int(q_in, -64, 64), fx_clamp_int(q_out, -64, 64));
}

int32_t fx_sqrt_q(int32_t x, int q)
{
    const int32_t qc = fx_clamp_int(q, -64, 64);
    return fx_sqrt_impl(x, qc, qc);
}

/* ---------------------------------------------------------------------------------------
 * Exponential and hyperbolic tangent
 * ------------------------------------------------------------------------------------- */

int32_t fx_exp_neg_q30(int32_t x_q16)
{
    int32_t r;
    if (x_q16 <= 0)
    {
        r = FX_Q30_ONE;
    }
    else if (x_q16 >= FX_EXP_MAX_X_Q16)
    {
        r = 0;
    }
    else
    {
        r = fx_sat_mag(false, fx_exp_neg_core((uint32_t)x_q16, 30));
    }
    return r;
}

int32_t fx_tanh_q16(int32_t x_q16)
{
    const uint64_t ax = fx_mag64((int64_t)x_q16);
    uint64_t t;
    if (ax >= FX_TANH_SAT_X_Q16)
    {
        t = (uint64_t)FX_Q30_ONE;
    }
    else
    {
        const uint32_t y = 2U * (uint32_t)ax;                /* 2|x| in Q16, < 2^21 */
        const uint64_t e = fx_exp_neg_core(y, 62);           /* exp(-2|x|), Q62 */
        t = fx_udiv_shl_round(FX_ONE_Q62 - e, FX_ONE_Q62 + e, 30);
    }
    return fx_sat_mag(x_q16 < 0, t);
}

/* ---------------------------------------------------------------------------------------
 * Trigonometry
 * ------------------------------------------------------------------------------------- */

int32_t fx_sin_q30(int32_t theta_q29)
{
    return fx_shift_round(fx_sincos_q62(theta_q29).s, 32);
}

int32_t fx_cos_q30(int32_t theta_q29)
{
    return fx_shift_round(fx_sincos_q62(theta_q29).c, 32);
}

void fx_sincos_q30(int32_t theta_q29, int32_t *sin_q30, int32_t *cos_q30)
{
    const fx_sc_t sc = fx_sincos_q62(theta_q29);
    if (sin_q30 != NULL)
    {
        *sin_q30 = fx_shift_round(sc.s, 32);
    }
    if (cos_q30 != NULL)
    {
        *cos_q30 = fx_shift_round(sc.c, 32);
    }
}

int32_t fx_cos2_q30(int32_t theta_q29)
{
    const uint64_t cm = fx_mag64(fx_sincos_q62(theta_q29).c);
    return fx_sat_mag(false, fx_umul_shr(cm, cm, 94));   /* Q124 -> Q30 */
}

fx_status_t fx_tan_q23(int32_t theta_q29, int32_t *tan_q23)
{
    int32_t th = 0;
    const fx_status_t st = fx_guard_theta(theta_q29, &th);
    const fx_sc_t sc = fx_sincos_q62(th);
    /* |sin| / cos (cos >= cos(1.5) > 0.07) with 23 fraction bits, exact long division */
    const uint64_t q = fx_udiv_shl_round(fx_mag64(sc.s), fx_mag64(sc.c), 23);
    *tan_q23 = fx_sat_mag(sc.s < 0, q);
    return st;
}

fx_status_t fx_sec2_q23(int32_t theta_q29, int32_t *sec2_q23)
{
    int32_t th = 0;
    const fx_status_t st = fx_guard_theta(theta_q29, &th);
    const uint64_t cm = fx_mag64(fx_sincos_q62(th).c);
    const uint64_t c2 = fx_umul_shr(cm, cm, 62);          /* cos^2 >= 0.005, Q62 */
    /* 1.0 / cos^2 (both Q62) with 23 fraction bits, exact long division */
    *sec2_q23 = fx_sat_mag(false, fx_udiv_shl_round(FX_ONE_Q62, c2, 23));
    return st;
}
