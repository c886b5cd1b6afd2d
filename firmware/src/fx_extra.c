/**
 * @file    fx_extra.c
 * @brief   Lean fixed-point functions of the ECU task (contracts in fx_extra.h).
 *
 * Every constant is round(value * 2^q) computed with 60-digit decimal arithmetic; the
 * comment beside it gives the definition.  All polynomial evaluations are Horner schemes in
 * which the variable lies in [0, 1) (Q31) and every partial sum in (-2, 2) (Q30), so no
 * rounding error is amplified (README, "Error bounds of the approximated functions").
 */
#include "fx_extra.h"

/* Largest argument of fxe_sqrt_round (its Newton iteration needs x^2 <= 2^62). */
#define FXE_SQRT_N_MAX (~(uint64_t)0U >> 2U) /* 2^62 - 1 */

/* floor(log2(n)) for n >= 1 (binary search, 6 steps). */
static uint32_t fxe_log2_floor(uint64_t n)
{
    uint64_t t = n;
    uint32_t k = 0U;
    if ((t >> 32U) != 0U)
    {
        t >>= 32U;
        k += 32U;
    }
    if ((t >> 16U) != 0U)
    {
        t >>= 16U;
        k += 16U;
    }
    if ((t >> 8U) != 0U)
    {
        t >>= 8U;
        k += 8U;
    }
    if ((t >> 4U) != 0U)
    {
        t >>= 4U;
        k += 4U;
    }
    if ((t >> 2U) != 0U)
    {
        t >>= 2U;
        k += 2U;
    }
    if ((t >> 1U) != 0U)
    {
        k += 1U;
    }
    return k;
}

/* Integer Newton for floor(sqrt(n)), n in [1, 2^62), from any x0 > 0: the first step lands at
 * or above floor(sqrt(n)) (floor((x + floor(n/x))/2) = floor((x + n/x)/2) >= sqrt(n) by
 * AM-GM), then the iteration decreases monotonically and stops at floor(sqrt(n)). */
static uint64_t fxe_isqrt_newton(uint64_t n, uint64_t x0)
{
    uint64_t x = (x0 + (n / x0)) >> 1U;
    if (x == 0U)
    {
        x = 1U; /* unreachable for n >= 1, x0 >= 1; keeps the division visibly defined */
    }
    /* x >= floor(sqrt(n)) now; done as soon as x^2 <= n (x < 2^32: x^2 < 2^64 for the
     * first test, and x <= 1.25 sqrt(n) + 1 < 2^31.4 after one step from a seed in range) */
    while ((x * x) > n)
    {
        x = (x + (n / x)) >> 1U;
    }
    return x;
}

/* round(sqrt(n)) from floor(sqrt(n)) = x: sqrt(n) >= x + 1/2  <=>  n > x^2 + x. */
static uint32_t fxe_sqrt_fix(uint64_t n, uint64_t x)
{
    uint64_t r = x;
    if ((n - (x * x)) > x)
    {
        r = x + 1U;
    }
    return (uint32_t)r;
}

uint32_t fxe_sqrt_round(uint64_t n_in)
{
    const uint64_t n = (n_in > FXE_SQRT_N_MAX) ? FXE_SQRT_N_MAX : n_in;
    uint32_t r = 0U;
    if (n != 0U)
    {
        /* seed 2^floor(k/2), k = floor(log2 n): after the first step within 1.25 sqrt(n) */
        r = fxe_sqrt_fix(n, fxe_isqrt_newton(n, (uint64_t)1U << (fxe_log2_floor(n) >> 1U)));
    }
    return r;
}

uint32_t fxe_sqrt_round_seeded(uint64_t n_in, uint32_t *seed)
{
    const uint64_t n = (n_in > FXE_SQRT_N_MAX) ? FXE_SQRT_N_MAX : n_in;
    uint32_t r = 0U;
    uint64_t x = 0U;
    if (n != 0U)
    {
        const uint64_t sd = (uint64_t)*seed;                 /* < 2^31: sd^2 < 2^62 */
        const uint64_t sd2 = sd * sd;
        /* a seed within a factor 2 of the root converges in ~2 steps; otherwise use 2^(k/2) */
        const uint64_t x0 = ((sd != 0U) && (sd2 <= (n << 2U)) && ((sd2 << 2U) >= n))
                                ? sd
                                : ((uint64_t)1U << (fxe_log2_floor(n) >> 1U));
        x = fxe_isqrt_newton(n, x0);
        r = fxe_sqrt_fix(n, x);
    }
    *seed = (uint32_t)x; /* floor(sqrt(n)) < 2^31 */
    return r;
}

int32_t fxe_cos2_q30(int32_t theta_q29)
{
    /* (-4)^j / (2j)! in Q30, j = 0..7: cos(theta) = sum_j c_j u^j with u = theta^2 / 4. */
    static const int32_t cos_c[8] = {
        1073741824, -2147483648, 715827883, -95443718, 6817408, -302996, 9182, -202
    };
    const int32_t th = fxe_clamp32(theta_q29, 0, 805306368);          /* [0, 1.5] in Q29 */
    const uint64_t th2 = ((uint64_t)th * (uint64_t)th) >> 29U;        /* theta^2/4 in Q31 */
    const int32_t u = (int32_t)th2;                                     /* <= 0.5625: fits */
    int64_t h;
    uint32_t j;
    int32_t c;
    if (u < (int32_t)32768)
    {
        /* theta < 2^-7 (the normal case): the terms from u^3 on are < 0.09 u^3 < 2^-48 */
        h = (int64_t)cos_c[2];
        j = 2U;
    }
    else
    {
        h = (int64_t)cos_c[7];
        j = 7U;
    }
    for (; j > 0U; j--)
    {
        /* |h| <= 2 in Q30 for every partial sum (README), u < 1: no overflow */
        h = (int64_t)cos_c[j - 1U] + fxe_mul_rs((int32_t)h, u, 31U);
    }
    c = fxe_sat32(h);                                                   /* cos, Q30 */
    return fxe_sat32(fxe_mul_rs(c, c, 30U));                            /* cos^2, Q30 */
}

int32_t fxe_tanh_q30(int32_t x_q27)
{
    /* 2^(-j/8) in Q30, j = 0..7. */
    static const int32_t exp2_tab[8] = {
        1073741824, 984625594, 902905651, 827968132, 759250125, 696235434, 638450708, 585461881
    };
    /* 1/k! in Q30, k = 0..6: exp(-r) = sum_k (-r)^k / k!. */
    static const int32_t exp_c[7] = {
        1073741824, 1073741824, 536870912, 178956971, 44739243, 8947849, 1491308
    };
    const int32_t log2e_q30 = 1549082005;   /* log2(e) */
    const int32_t ln2_q31 = 1488522236;     /* ln(2) */
    int32_t r;
    if (x_q27 <= 0)
    {
        r = 0;
    }
    else if (x_q27 >= (int32_t)1476395008)  /* 11 in Q27 */
    {
        r = FXE_ONE_Q30;                    /* 1 - tanh(11) < 2^-31 */
    }
    else
    {
        /* y = 2x: the Q27 raw value of x is the Q26 raw value of y.  t = y log2(e), Q56. */
        const uint64_t t = (uint64_t)x_q27 * (uint64_t)log2e_q30;
        const uint32_t n = (uint32_t)(t >> 56U);                        /* <= 31 */
        const uint64_t f = t & 0xFFFFFFFFFFFFFFU;                      /* [0, 1), Q56 */
        const uint32_t jj = (uint32_t)(f >> 53U);                       /* 0..7 */
        const uint64_t g64 = (f & 0x1FFFFFFFFFFFFFU) >> 25U;                 /* < 1/8, Q31 */
        const int32_t g = (int32_t)g64;
        const int32_t rr = (int32_t)fxe_mul_rs(g, ln2_q31, 31U);       /* g ln2 < 0.087, Q31 */
        int64_t h = (int64_t)exp_c[6];
        uint32_t k;
        int64_t e;
        for (k = 6U; k > 0U; k--)
        {
            h = (int64_t)exp_c[k - 1U] - fxe_mul_rs((int32_t)h, rr, 31U); /* in (0, 1], Q30 */
        }
        /* E = 2^-n 2^(-j/8) exp(-r), Q30 */
        e = fxe_rsr64((int64_t)exp2_tab[jj] * h, 30U + n);
        /* tanh = (1 - E) / (1 + E) in Q30 */
        r = (int32_t)fxe_div_round(fxe_scale64((int64_t)FXE_ONE_Q30 - e, 30U),
                                   (int64_t)FXE_ONE_Q30 + e);
    }
    return r;
}

int32_t fxe_atan_q30(int64_t t_q40)
{
    /* (-1)^k / (2k + 1) in Q30, k = 0..6. */
    static const int32_t atan_c[7] = {
        1073741824, -357913941, 214748365, -153391689, 119304647, -97612893, 82595525
    };
    const int32_t pi6_q30 = 562209904;      /* pi/6 */
    const int32_t inv_sqrt3_q30 = 619925131; /* 1/sqrt(3) */
    const int32_t tan_pi12_q30 = 287708255; /* tan(pi/12) = 2 - sqrt(3) */
    int32_t s;                              /* reduced argument, Q30 */
    int32_t base = 0;                       /* Q30 */
    int inverted = 0;
    int32_t z;
    int64_t h;
    uint32_t k;
    int32_t a;
    const int64_t t = (t_q40 < 0) ? 0 : t_q40;
    if (t > (int64_t)1099511627776)         /* 1.0 in Q40 */
    {
        /* t > 1: atan t = pi/2 - atan(1/t); 1/t = 2^62 / t_Q32 in Q30 (t_Q32 >= 2^32). */
        const int64_t t32 = fxe_rsr64(t, 8U);
        s = (int32_t)fxe_div_round((int64_t)4611686018427387904, t32);   /* 2^62 */
        inverted = 1;
    }
    else
    {
        s = (int32_t)fxe_rsr64(t, 10U);
    }
    if (s > tan_pi12_q30)
    {
        /* atan s = pi/6 + atan((s - 1/sqrt3) / (1 + s/sqrt3)); the new |s| <= tan(pi/12) */
        const int64_t num = (int64_t)s - (int64_t)inv_sqrt3_q30;
        const int64_t den = (int64_t)FXE_ONE_Q30 + fxe_mul_rs(s, inv_sqrt3_q30, 30U);
        s = (int32_t)fxe_div_round(fxe_scale64(num, 30U), den);
        base = pi6_q30;
    }
    /* atan s = s (1 - z/3 + z^2/5 - ... + z^6/13), z = s^2 < 0.072 (Q31) */
    z = (int32_t)fxe_mul_rs(s, s, 29U);
    h = (int64_t)atan_c[6];
    for (k = 6U; k > 0U; k--)
    {
        h = (int64_t)atan_c[k - 1U] + fxe_mul_rs((int32_t)h, z, 31U);
    }
    a = (int32_t)((int64_t)base + fxe_mul_rs(s, (int32_t)h, 30U));
    if (inverted != 0)
    {
        a = FXE_HALF_PI_Q30 - a;
    }
    return a;
}
