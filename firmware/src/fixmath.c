/**
 * @file    fixmath.c
 * @brief   The out-of-line functions of the fixed-point library (contracts in fixmath.h).
 *
 * Every constant is round(value * 2^q) computed with 60-digit decimal arithmetic; the
 * comment beside it gives the definition.  All polynomial evaluations are Horner schemes in
 * which the variable lies in [0, 1) (Q31) and every partial sum in (-2, 2) (Q30), so no
 * rounding error is amplified (README, "Error bounds of the approximated functions").
 */
#include "fixmath.h"

/* theta^2/4 in Q31 below which cos uses the degree-2 series: theta < 2^-7 (u < 2^-16). */
#define FX_COS2_SHORT_U_Q31 ((int32_t)32768)

/* Largest argument of fx_sqrt_round (its Newton iteration needs x^2 <= 2^62). */
/* 1.0 in Q63. */
#define FX_ONE_Q63 ((uint64_t)0x8000000000000000U)

#define FX_SQRT_N_MAX (~(uint64_t)0U >> 2U) /* 2^62 - 1 */

/* floor(log2(n)) for n >= 1 (binary search, 6 steps). */
static uint32_t fx_log2_floor(uint64_t n)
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
static uint64_t fx_isqrt_newton(uint64_t n, uint64_t x0)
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
static uint32_t fx_sqrt_fix(uint64_t n, uint64_t x)
{
    uint64_t r = x;
    if ((n - (x * x)) > x)
    {
        r = x + 1U;
    }
    return (uint32_t)r;
}

uint32_t fx_sqrt_round(uint64_t n_in)
{
    const uint64_t n = (n_in > FX_SQRT_N_MAX) ? FX_SQRT_N_MAX : n_in;
    uint32_t r = 0U;
    if (n != 0U)
    {
        /* seed 2^floor(k/2), k = floor(log2 n): after the first step within 1.25 sqrt(n) */
        r = fx_sqrt_fix(n, fx_isqrt_newton(n, (uint64_t)1U << (fx_log2_floor(n) >> 1U)));
    }
    return r;
}

uint32_t fx_sqrt_round_seeded(uint64_t n_in, uint32_t *seed)
{
    const uint64_t n = (n_in > FX_SQRT_N_MAX) ? FX_SQRT_N_MAX : n_in;
    uint32_t r = 0U;
    uint64_t x = 0U;
    if (n != 0U)
    {
        const uint64_t sd = (uint64_t)*seed; /* < 2^31: sd^2 < 2^62 */
        const uint64_t sd2 = sd * sd;
        /* a seed within a factor 2 of the root converges in ~2 steps; otherwise use 2^(k/2) */
        const uint64_t x0 = ((sd != 0U) && (sd2 <= (n << 2U)) && ((sd2 << 2U) >= n))
                                ? sd
                                : ((uint64_t)1U << (fx_log2_floor(n) >> 1U));
        x = fx_isqrt_newton(n, x0);
        r = fx_sqrt_fix(n, x);
    }
    *seed = (uint32_t)x; /* floor(sqrt(n)) < 2^31 */
    return r;
}

int32_t fx_cos2_q30(int32_t theta_q29)
{
    /* (-4)^j / (2j)! in Q30, j = 0..7: cos(theta) = sum_j c_j u^j with u = theta^2 / 4. */
    static const int32_t cos_c[8] = {1073741824, -2147483648, 715827883, -95443718,
                                     6817408,    -302996,     9182,      -202};
    const int32_t th = fx_clamp32(theta_q29, 0, FX_THETA_MAX_Q29); /* [0, 1.5] in Q29 */
    const uint64_t th2 = ((uint64_t)th * (uint64_t)th) >> 29U;     /* theta^2/4 in Q31 */
    const int32_t u = (int32_t)th2;                                /* <= 0.5625: fits */
    int64_t h;
    uint32_t j;
    int32_t c;
    if (u < FX_COS2_SHORT_U_Q31)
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
        h = (int64_t)cos_c[j - 1U] + fx_mul_rs((int32_t)h, u, 31U);
    }
    c = fx_sat32(h);                       /* cos, Q30 */
    return fx_sat32(fx_mul_rs(c, c, 30U)); /* cos^2, Q30 */
}

int32_t fx_tanh_q30(int32_t x_q27)
{
    /* 2^(-j/8) in Q30, j = 0..7. */
    static const int32_t exp2_tab[8] = {1073741824, 984625594, 902905651, 827968132,
                                        759250125,  696235434, 638450708, 585461881};
    /* 1/k! in Q30, k = 0..6: exp(-r) = sum_k (-r)^k / k!. */
    static const int32_t exp_c[7] = {1073741824, 1073741824, 536870912, 178956971,
                                     44739243,   8947849,    1491308};
    const int32_t log2e_q30 = 1549082005; /* log2(e) */
    const int32_t ln2_q31 = 1488522236;   /* ln(2) */
    int32_t r;
    if (x_q27 <= 0)
    {
        r = 0;
    }
    else if (x_q27 >= (int32_t)1476395008) /* 11 in Q27 */
    {
        r = FX_ONE_Q30; /* 1 - tanh(11) < 2^-31 */
    }
    else
    {
        /* y = 2x: the Q27 raw value of x is the Q26 raw value of y.  t = y log2(e), Q56. */
        const uint64_t t = (uint64_t)x_q27 * (uint64_t)log2e_q30;
        const uint32_t n = (uint32_t)(t >> 56U);             /* <= 31 */
        const uint64_t f = t & 0xFFFFFFFFFFFFFFU;            /* [0, 1), Q56 */
        const uint32_t jj = (uint32_t)(f >> 53U);            /* 0..7 */
        const uint64_t g64 = (f & 0x1FFFFFFFFFFFFFU) >> 25U; /* < 1/8, Q31 */
        const int32_t g = (int32_t)g64;
        const int32_t rr = (int32_t)fx_mul_rs(g, ln2_q31, 31U); /* g ln2 < 0.087, Q31 */
        int64_t h = (int64_t)exp_c[6];
        uint32_t k;
        int64_t e;
        for (k = 6U; k > 0U; k--)
        {
            h = (int64_t)exp_c[k - 1U] - fx_mul_rs((int32_t)h, rr, 31U); /* in (0, 1], Q30 */
        }
        /* E = 2^-n 2^(-j/8) exp(-r), Q30 */
        e = fx_rsr64((int64_t)exp2_tab[jj] * h, 30U + n);
        /* tanh = (1 - E) / (1 + E) in Q30 */
        r = (int32_t)fx_div_round(fx_scale64((int64_t)FX_ONE_Q30 - e, 30U),
                                  (int64_t)FX_ONE_Q30 + e);
    }
    return r;
}

int32_t fx_atan_q30(int64_t t_q40)
{
    /* (-1)^k / (2k + 1) in Q30, k = 0..6. */
    static const int32_t atan_c[7] = {1073741824, -357913941, 214748365, -153391689,
                                      119304647,  -97612893,  82595525};
    const int32_t pi6_q30 = 562209904;       /* pi/6 */
    const int32_t inv_sqrt3_q30 = 619925131; /* 1/sqrt(3) */
    const int32_t tan_pi12_q30 = 287708255;  /* tan(pi/12) = 2 - sqrt(3) */
    int32_t s;                               /* reduced argument, Q30 */
    int32_t base = 0;                        /* Q30 */
    int inverted = 0;
    int32_t z;
    int64_t h;
    uint32_t k;
    int32_t a;
    const int64_t t = (t_q40 < 0) ? 0 : t_q40;
    if (t > (int64_t)1099511627776) /* 1.0 in Q40 */
    {
        /* t > 1: atan t = pi/2 - atan(1/t); 1/t = 2^62 / t_Q32 in Q30 (t_Q32 >= 2^32). */
        const int64_t t32 = fx_rsr64(t, 8U);
        s = (int32_t)fx_div_round((int64_t)4611686018427387904, t32); /* 2^62 */
        inverted = 1;
    }
    else
    {
        s = (int32_t)fx_rsr64(t, 10U);
    }
    if (s > tan_pi12_q30)
    {
        /* atan s = pi/6 + atan((s - 1/sqrt3) / (1 + s/sqrt3)); the new |s| <= tan(pi/12) */
        const int64_t num = (int64_t)s - (int64_t)inv_sqrt3_q30;
        const int64_t den = (int64_t)FX_ONE_Q30 + fx_mul_rs(s, inv_sqrt3_q30, 30U);
        s = (int32_t)fx_div_round(fx_scale64(num, 30U), den);
        base = pi6_q30;
    }
    /* atan s = s (1 - z/3 + z^2/5 - ... + z^6/13), z = s^2 < 0.072 (Q31) */
    z = (int32_t)fx_mul_rs(s, s, 29U);
    h = (int64_t)atan_c[6];
    for (k = 6U; k > 0U; k--)
    {
        h = (int64_t)atan_c[k - 1U] + fx_mul_rs((int32_t)h, z, 31U);
    }
    a = (int32_t)((int64_t)base + fx_mul_rs(s, (int32_t)h, 30U));
    if (inverted != 0)
    {
        a = FX_HALF_PI_Q30 - a;
    }
    return a;
}

/* exp(-y) = 2^-k 2^-(i/32) exp(-r ln2) with w = y log2(e) = k + i/32 + r in Q57 (the
 * comment of each step gives its range); y < 2^22 (Q16), out_q <= 62 (fixmath.h). */
uint64_t fx_exp_neg_u(uint32_t y_q16, uint32_t out_q)
{
    /* 2^(-i/32) in Q63, i = 0..31. */
    static const uint64_t exp2_tab_q63[32] = {
        9223372036854775808U, 9025734193507008925U, 8832331321595618838U, 8643072674415606502U,
        8457869449776733335U, 8276634748336579668U, 8099283532826439817U, 7925732588150922155U,
        7755900482342532474U, 7589707528352920109U, 7427075746662858866U, 7267928828693418961U,
        7112192101001162095U, 6959792490240559659U, 6810658488877194079U, 6664720121635655541U,
        6521908912666391106U, 6382157853416100552U, 6245401371186603363U, 6111575298367424380U,
        5980616842327661685U, 5852464555953009676U, 5727058308814112983U, 5604339258952723100U,
        5484249825272419512U, 5366733660520940721U, 5251735624851448219U, 5139201759950318048U,
        5029079263719320435U, 4921316465500308116U, 4815862801830788490U, 4712668792719003884U};
    /* exp(-v) = sum_k (-1)^k v^k / k!, 1/k! in Q62, k = 0..6; v < ln2/32: trunc < 5e-16. */
    static const uint64_t exp_coef_q62[7] = {
        4611686018427387904U, 4611686018427387904U, 2305843009213693952U, 768614336404564651U,
        192153584101141163U,  38430716820228233U,   6405119470038039U};
    const uint64_t log2e_q41 = 3172519945584U;          /* round(log2(e) * 2^41) */
    const uint64_t ln2_q64 = 12786308645202655660U;     /* round(ln(2) * 2^64) */
    const uint64_t w = (uint64_t)y_q16 * log2e_q41;     /* Q57, < 2^63.6 */
    const uint64_t kw = w >> 57U;                       /* integer part, <= 92 */
    const uint64_t f = w & ((FX_ONE_Q63 / 64U) - 1U);   /* fraction, Q57 */
    const uint64_t iw = f >> 52U;                       /* 0..31 */
    const uint64_t r = f & ((FX_ONE_Q63 / 2048U) - 1U); /* Q57, < 1/32 */
    const uint64_t v = fx_umul_shr(r, ln2_q64, 59);     /* r ln2, Q57 x Q64 -> Q62 */
    const uint64_t p = fx_alt_poly_q62(exp_coef_q62, 7U, v);
    const uint32_t sh = (125U - out_q) + (uint32_t)kw; /* Q125 -> Q(out_q), <= 187 */
    return fx_umul_shr(exp2_tab_q63[iw], p, (int32_t)sh);
}
