/**
 * @file    fixmath.h
 * @brief   The fixed-point library of the ECU firmware: one type family, one set of
 *          primitives, named constants (every function of firmware/src uses this header).
 *
 * Types: a value in format Qn is an int32_t (or, for intermediates, int64_t) raw and means
 * raw / 2^n; the LSB is 2^-n.  Q formats are given per parameter ("Q30", "Q(na + nb - sh)").
 *
 * Rounding: every function rounds to nearest, |error| <= 0.5 LSB of its output for the
 * rounding step.  The rule is floor(x + 1/2) (ties toward +infinity) for every function that
 * rounds a signed value by a shift (fx_rsr64 and everything built on it); it costs 3
 * instructions, and on non-negative values it is the same as ties away from zero.  Two
 * functions round the magnitude and restore the sign (ties away from zero, so they are
 * exactly odd): fx_mul64x32() and fx_div_round().  They keep that rule because the ECU
 * task's outputs depend on it: the RK4 update (x / 6) and u = num / gamma_u of negative
 * values change with the tie rule (measured: ties up in fx_div_round changes the SIL bus
 * logs of the step and compound scenarios).
 *
 * Saturation: "saturates" means the exact result is clamped to the output type, never
 * wrapped.  No function has undefined behaviour for any argument value unless a
 * precondition is stated ("Requires:"), and every caller in firmware/src meets the
 * precondition by construction (the comment at the call names why).  Signed values are never
 * shifted: magnitudes are shifted as unsigned, and scaling up is a multiplication by a power
 * of two (fx_scale64).
 *
 * Cost: the functions do only what the ECU task needs, on the domains it needs (measured
 * with callgrind on the host, firmware/README.md).  Exact, general versions (correctly
 * rounded sin, cos, cos^2, tan, sec^2, tanh, division and square root at any Q format) are
 * kept as test references in firmware/tests/fx_ref.{c,h}; they are not part of the firmware.
 * Error bounds are proved in firmware/README.md and checked by firmware/tests/test_ecu.c and
 * tests/test_fixmath_c.py.
 *
 * Division: 64-bit integer division is one instruction on the host and a libgcc call
 * (__aeabi_ldivmod / __aeabi_uldivmod, integer only) on the Cortex-M4.
 */
#ifndef FIXMATH_H
#define FIXMATH_H

#include <stdint.h>

/* ---------------------------------------------------------------------------------------
 * Named constants
 * ------------------------------------------------------------------------------------- */

/** 1.0 in Q30. */
#define FX_ONE_Q30 ((int32_t)0x40000000)
/** pi/2 in Q30: round(pi/2 * 2^30). */
#define FX_HALF_PI_Q30 ((int32_t)1686629713)
/** 1.5 rad in Q29: the largest argument of fx_cos2_q30() (the barrier's theta_max bound). */
#define FX_THETA_MAX_Q29 ((int32_t)805306368)
/** 22.0 in Q16: fx_exp_neg_q30() returns 0 from here on (exp(-22) 2^30 < 0.5). */
#define FX_EXP_ZERO_Q16 ((int32_t)1441792)

/* ---------------------------------------------------------------------------------------
 * Saturation, magnitudes, shifts
 * ------------------------------------------------------------------------------------- */

/**
 * @brief  Magnitude of a 64-bit value.
 * @param[in] v  any int64 (any Q format).
 * @return |v| as uint64, same Q format.
 *
 * <b>Scaling and overflow behaviour:</b> exact for every int64 (|INT64_MIN| = 2^63 fits).
 */
static inline uint64_t fx_mag64(int64_t v)
{
    return (v < 0) ? ((uint64_t)0U - (uint64_t)v) : (uint64_t)v;
}

/**
 * @brief  Apply a sign to a magnitude.
 * @param[in] neg  non-zero for a negative result.
 * @param[in] m    magnitude, m <= 2^63 - 1 (Requires).
 * @return -m if neg, else m, as int64 in the Q format of m.
 *
 * <b>Scaling and overflow behaviour:</b> exact under the precondition.
 */
static inline int64_t fx_signed64(int neg, uint64_t m)
{
    const int64_t s = (int64_t)m;
    return (neg != 0) ? -s : s;
}

/**
 * @brief  Saturate int64 to int32.
 * @param[in] v  any int64 in Q(n).
 * @return v clamped to [INT32_MIN, INT32_MAX], Q(n).
 *
 * <b>Scaling and overflow behaviour:</b> Q format unchanged; values outside the int32 range
 * are clamped.  Exact.
 */
static inline int32_t fx_sat32(int64_t v)
{
    int32_t r;
    /* in range <=> v + 2^31 in [0, 2^32) (computed unsigned: no overflow, no signed shift) */
    const uint64_t b = (uint64_t)v + 0x80000000U;
    if ((b >> 32U) == 0U)
    {
        r = (int32_t)v;
    }
    else if (v < 0)
    {
        r = (int32_t)INT32_MIN;
    }
    else
    {
        r = (int32_t)INT32_MAX;
    }
    return r;
}

/**
 * @brief  Saturate int64 to int32 and record the saturation.
 * @param[in]     v      any int64 in Q(n).
 * @param[in,out] flags  @p bit is ORed in when v was clamped; otherwise unchanged.
 * @param[in]     bit    the flag bit (ASEHA_F_*).
 * @return fx_sat32(v), Q(n).
 *
 * <b>Scaling and overflow behaviour:</b> as fx_sat32().
 */
static inline int32_t fx_sat32_f(int64_t v, uint32_t *flags, uint32_t bit)
{
    const int32_t r = fx_sat32(v);
    if ((int64_t)r != v)
    {
        *flags |= bit;
    }
    return r;
}

/**
 * @brief  Clamp an int32 to [lo, hi].
 * @param[in] v   value in Q(n).
 * @param[in] lo  lower bound in Q(n).
 * @param[in] hi  upper bound in Q(n), lo <= hi (Requires).
 * @return v clamped, Q(n).
 *
 * <b>Scaling and overflow behaviour:</b> exact.
 */
static inline int32_t fx_clamp32(int32_t v, int32_t lo, int32_t hi)
{
    int32_t r = v;
    if (r < lo)
    {
        r = lo;
    }
    if (r > hi)
    {
        r = hi;
    }
    return r;
}

/**
 * @brief  Rounding right shift: round(v / 2^sh) = floor(v / 2^sh + 1/2).
 * @param[in] v   value in Q(n), |v| < 2^62 (Requires: every caller's operand is bounded by
 *                2^62, see the call sites).
 * @param[in] sh  1..62.
 * @return the rounded value in Q(n - sh), as int64.
 *
 * <b>Scaling and overflow behaviour:</b> computed on the offset-binary value v + 2^63
 * (unsigned, no signed shift): floor((v + 2^63 + 2^(sh-1)) / 2^sh) - 2^(63 - sh), which
 * cannot wrap under the precondition.  Ties are rounded up (the library's rule).  Error
 * <= 0.5 LSB of the output.
 */
static inline int64_t fx_rsr64(int64_t v, uint32_t sh)
{
    const uint32_t sh_half = sh - 1U;
    const uint32_t sh_off = 63U - sh;
    const uint64_t half = (uint64_t)1U << sh_half;
    const uint64_t off = (uint64_t)1U << sh_off; /* 2^63 / 2^sh */
    const uint64_t u = ((uint64_t)v + 0x8000000000000000U) + half;
    const uint64_t q = u >> sh; /* < 2^63 */
    return (int64_t)q - (int64_t)off;
}

/**
 * @brief  Rounded product of two int32: round(a * b / 2^sh).
 * @param[in] a   int32 in Q(na).
 * @param[in] b   int32 in Q(nb); (a, b) != (INT32_MIN, INT32_MIN) (Requires: |a b| < 2^62).
 * @param[in] sh  1..62.
 * @return the product in Q(na + nb - sh), as int64 (no saturation needed).
 *
 * <b>Scaling and overflow behaviour:</b> the product is exact in int64, then rounded once
 * by fx_rsr64() (ties up).  Error <= 0.5 LSB of the output.
 */
static inline int64_t fx_mul_rs(int32_t a, int32_t b, uint32_t sh)
{
    return fx_rsr64((int64_t)a * (int64_t)b, sh);
}

/**
 * @brief  2^k as int64.
 * @param[in] k  0..62.
 * @return 2^k (Q0; used as a Q(n) constant 2^(k - n) by the callers).
 *
 * <b>Scaling and overflow behaviour:</b> exact.
 */
static inline int64_t fx_pow2(uint32_t k)
{
    const uint64_t p = (uint64_t)1U << k;
    return (int64_t)p;
}

/**
 * @brief  v * 2^k without shifting a signed value.
 * @param[in] v  int64 in Q(n); |v| * 2^k <= INT64_MAX (Requires: every caller states the
 *               range it relies on).
 * @param[in] k  0..62.
 * @return v in Q(n + k).
 *
 * <b>Scaling and overflow behaviour:</b> exact under the precondition.
 */
static inline int64_t fx_scale64(int64_t v, uint32_t k)
{
    const int64_t p = fx_pow2(k);
    return v * p;
}

/**
 * @brief  Rounded product of a 64-bit and a 32-bit factor: round(a * b / 2^sh).
 * @param[in] a   any int64 in Q(na).
 * @param[in] b   any int32 in Q(nb).
 * @param[in] sh  0..63.
 * @return the product in Q(na + nb - sh), saturated to +-(2^63 - 1).
 *
 * <b>Scaling and overflow behaviour:</b> the product of the magnitudes is formed exactly as
 * H 2^32 + L from two 32 x 32 -> 64-bit products (H < 2^62 + 2^31, L < 2^32), rounded once
 * (the magnitude half up, then the sign applied: ties away from zero, odd in a and b),
 * and saturated to +-(2^63 - 1) if it does not fit.  Error <= 0.5 LSB of the output.
 */
static inline int64_t fx_mul64x32(int64_t a, int32_t b, uint32_t sh)
{
    const uint64_t mask32 = (uint64_t)0xFFFFFFFFU;
    const uint64_t sat = (uint64_t)INT64_MAX;
    const uint64_t ua = fx_mag64(a);                /* <= 2^63 */
    const uint64_t ub = fx_mag64((int64_t)b);       /* <= 2^31 */
    const uint64_t lo = (ua & mask32) * ub;         /* < 2^63 */
    uint64_t hw = ((ua >> 32U) * ub) + (lo >> 32U); /* <= 2^62 + 2^31 */
    uint64_t lw = lo & mask32;
    uint64_t m;
    if (sh == 0U)
    {
        m = (hw >= 0x80000000U) ? sat : ((hw << 32U) | lw);
    }
    else if (sh <= 32U)
    {
        const uint32_t s_half = sh - 1U;
        const uint32_t s_lim = 31U + sh;
        const uint32_t s_up = 32U - sh;
        lw += (uint64_t)1U << s_half; /* < 2^33 */
        hw += lw >> 32U;
        lw &= mask32;
        /* floor((hw 2^32 + lw) / 2^sh) = hw 2^(32 - sh) + floor(lw / 2^sh) */
        if (hw >= ((uint64_t)1U << s_lim))
        {
            m = sat;
        }
        else
        {
            m = (hw << s_up) + (lw >> sh); /* <= 2^63 - 1 */
        }
    }
    else
    {
        const uint32_t s_half = sh - 33U;
        const uint32_t s_dn = sh - 32U;
        hw += (uint64_t)1U << s_half; /* the rounding half lies in the high word */
        m = hw >> s_dn;               /* <= 2^62 */
    }
    return fx_signed64((a < 0) != (b < 0), m);
}

/**
 * @brief  Error-feedback requantization: round((acc + *res) / 2^sh), keeping the remainder.
 * @param[in]     acc  value in Q(n + sh), |acc| <= 2^62 (Requires).
 * @param[in,out] res  residue in Q(n + sh), -2^(sh-1) <= *res < 2^(sh-1); updated to the
 *                     new remainder.
 * @param[in]     sh   1..31.
 * @return the value in Q(n), as int64 (the caller saturates).
 *
 * <b>Scaling and overflow behaviour:</b> the remainder of every rounding (fx_rsr64, ties
 * up) is carried into the next one, so a state updated as x += fx_q_ef(dx, &res, sh)
 * accumulates the exact sum of the increments dx (in Q(n + sh)) with a total error of at
 * most 0.5 LSB of Q(n), instead of 0.5 LSB per update (first-order error feedback).
 */
static inline int64_t fx_q_ef(int64_t acc, int32_t *res, uint32_t sh)
{
    const int64_t a = acc + (int64_t)*res;
    const int64_t q = fx_rsr64(a, sh);
    *res = (int32_t)(a - fx_scale64(q, sh)); /* in [-2^(sh-1), 2^(sh-1)), sh <= 31 */
    return q;
}

/**
 * @brief  Rounded quotient round(num / den).
 * @param[in] num  int64 in Q(nn), |num| <= 2^62 (Requires: then |num| + den/2 cannot
 *                 overflow).
 * @param[in] den  int64 in Q(nd), den > 0 (Requires).
 * @return the quotient in Q(nn - nd), as int64.
 *
 * <b>Scaling and overflow behaviour:</b> the magnitude is rounded half up and the sign
 * applied (ties away from zero, odd in num).  Error <= 0.5 LSB.
 */
static inline int64_t fx_div_round(int64_t num, int64_t den)
{
    const uint64_t d = (uint64_t)den;
    const uint64_t q = (fx_mag64(num) + (d >> 1U)) / d;
    return fx_signed64(num < 0, q);
}

/* ---------------------------------------------------------------------------------------
 * Exact 128-bit products (unsigned magnitudes)
 * ------------------------------------------------------------------------------------- */

/** 128-bit unsigned value hi 2^64 + lo. */
typedef struct
{
    uint64_t hi;
    uint64_t lo;
} fx_u128_t;

/**
 * @brief  Exact 64 x 64 -> 128-bit unsigned product.
 * @param[in] a  any uint64 in Q(na).
 * @param[in] b  any uint64 in Q(nb).
 * @return a * b in Q(na + nb), exact (four 32 x 32 -> 64-bit products).
 *
 * <b>Scaling and overflow behaviour:</b> exact, never overflows.
 */
static inline fx_u128_t fx_umul128(uint64_t a, uint64_t b)
{
    const uint64_t mask32 = (uint64_t)0xFFFFFFFFU;
    const uint64_t al = a & mask32;
    const uint64_t ah = a >> 32U;
    const uint64_t bl = b & mask32;
    const uint64_t bh = b >> 32U;
    const uint64_t p0 = al * bl;
    const uint64_t p1 = al * bh;
    const uint64_t p2 = ah * bl;
    const uint64_t mid = (p0 >> 32U) + (p1 & mask32) + (p2 & mask32);
    fx_u128_t r;
    r.lo = ((mid & mask32) << 32U) | (p0 & mask32);
    r.hi = (ah * bh) + (p1 >> 32U) + (p2 >> 32U) + (mid >> 32U);
    return r;
}

/**
 * @brief  Rounded unsigned product round(a * b / 2^s) of two uint64.
 * @param[in] a  any uint64 in Q(na).
 * @param[in] b  any uint64 in Q(nb).
 * @param[in] s  any int32 (values below 1 are taken as 1).
 * @return the product in Q(na + nb - s), saturated to UINT64_MAX.
 *
 * <b>Scaling and overflow behaviour:</b> exact 128-bit product (fx_umul128), rounded once
 * (half up); a result >= 2^64 saturates to UINT64_MAX.  Error <= 0.5 LSB.
 */
static inline uint64_t fx_umul_shr(uint64_t a, uint64_t b, int32_t s)
{
    const fx_u128_t p = fx_umul128(a, b);
    const uint32_t us = (s > 0) ? (uint32_t)s : 1U;
    uint64_t q = 0U;
    uint64_t rb = 0U;
    uint32_t ovf = 0U;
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
        if ((p.hi >> us) != 0U)
        {
            ovf = 1U;
        }
        q = (p.hi << (64U - us)) | (p.lo >> us);
        rb = (p.lo >> (us - 1U)) & 1U;
    }
    if ((ovf != 0U) || ((q == UINT64_MAX) && (rb != 0U)))
    {
        q = UINT64_MAX;
    }
    else
    {
        q += rb;
    }
    return q;
}

/**
 * @brief  Alternating Horner sum_k (-1)^k c[k] z^k in Q62.
 * @param[in] c  n coefficients in Q62 with c[k] > z c[k + 1] (true for the Taylor
 *               coefficients of exp, cos and sin/t used with z < 1).
 * @param[in] n  number of coefficients, >= 1.
 * @param[in] z  variable in Q62, 0 <= z < 1.
 * @return the sum in Q62, in [0, c[0]].
 *
 * <b>Scaling and overflow behaviour:</b> every partial sum lies in [0, c[k]] (no overflow);
 * each product is rounded once (fx_umul_shr), so the error is < 0.5 n LSB of Q62.
 */
static inline uint64_t fx_alt_poly_q62(const uint64_t c[], uint32_t n, uint64_t z)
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

/* ---------------------------------------------------------------------------------------
 * Functions (fixmath.c)
 * ------------------------------------------------------------------------------------- */

/**
 * @brief  Rounded square root of a uint64 (Newton's method from above on 64-bit integers).
 * @param[in] n  any uint64 in Q(2m); values >= 2^62 are clamped to 2^62 - 1 first.
 * @return round(sqrt(n)) in Q(m).
 *
 * <b>Scaling and overflow behaviour:</b> exact rounding (error <= 0.5 LSB) for every
 * n < 2^62.  Typical use: valve flow sqrt(dP) with dP in Pa, n = dP * 2^36 -> Q18.
 */
uint32_t fx_sqrt_round(uint64_t n);

/**
 * @brief  fx_sqrt_round() with Newton's method started from *seed (e.g. the previous root).
 * @param[in]     n     any uint64 in Q(2m), clamped as in fx_sqrt_round().
 * @param[in,out] seed  in: any value (0 = no seed); out: floor(sqrt(n)), Q(m).
 * @return round(sqrt(n)) in Q(m).
 *
 * <b>Scaling and overflow behaviour:</b> identical result to fx_sqrt_round() for every seed
 * (one Newton step from any x > 0 lands at or above floor(sqrt(n)), from where the iteration
 * decreases monotonically to it); a seed close to the root needs 2 divisions.
 */
uint32_t fx_sqrt_round_seeded(uint64_t n, uint32_t *seed);

/**
 * @brief  cos^2(theta) for the barrier, theta in [0, 1.5] rad.
 * @param[in] theta_q29  theta in Q29, clamped to [0, FX_THETA_MAX_Q29] first (callers
 *                       clamp at theta_max).
 * @return cos^2(theta) in Q30, in [0, 2^30].
 *
 * <b>Scaling and overflow behaviour:</b> cos by a degree-7 polynomial in u = theta^2/4
 * (Taylor, truncation < 3.2e-11; for theta < 2^-7 degree 2, truncation < 2^-48) evaluated by
 * Horner in Q30 with u in Q31 (every partial sum lies in [-2, 2)), then squared.  Max error
 * <= 7 LSB of Q30 (6.5e-9) (firmware/README.md, "Error bounds of the approximated
 * functions"; measured 3.4 LSB by firmware/tests/test_ecu.c).
 */
int32_t fx_cos2_q30(int32_t theta_q29);

/**
 * @brief  tanh(x) for the PABESO bandwidth law, x >= 0.
 * @param[in] x_q27  x in Q27 (x in [0, 16)); x <= 0 returns 0.
 * @return tanh(x) in Q30, in [0, 2^30].
 *
 * <b>Scaling and overflow behaviour:</b> tanh x = (1 - E) / (1 + E), E = exp(-2x) =
 * 2^-n 2^-(j/8) exp(-r) (table of 8 Q30 values, degree-6 Taylor for r < ln2/8), one 64-bit
 * division.  Max error <= 6 LSB of Q30 (5.6e-9; measured 1.5).  For x >= 11, E < 2^-31:
 * returns 2^30.
 */
int32_t fx_tanh_q30(int32_t x_q27);

/**
 * @brief  atan(t) for the VBESO bandwidth law, t >= 0.
 * @param[in] t_q40  t in Q40 (int64; t < 0 is taken as 0).
 * @return atan(t) in Q30, in [0, pi/2].
 *
 * <b>Scaling and overflow behaviour:</b> t > 1 uses pi/2 - atan(1/t); then
 * atan(s) = pi/6 + atan((s - 1/sqrt3) / (1 + s/sqrt3)) for s > tan(pi/12), and a degree-13
 * odd Taylor polynomial on |s| <= tan(pi/12) (truncation < 2e-10).  Max error <= 6 LSB of
 * Q30 (5.6e-9; measured 1.8).
 */
int32_t fx_atan_q30(int64_t t_q40);

/**
 * @brief  exp(-y) in any Q format up to Q62, y >= 0.
 * @param[in] y_q16  y in Q16, y < 64 (y_q16 < 2^22, Requires).
 * @param[in] out_q  Q format of the result, 0..62.
 * @return round(exp(-y) 2^out_q), in [0, 2^out_q].
 *
 * <b>Scaling and overflow behaviour:</b> exp(-y) = 2^-k 2^-(i/32) exp(-r ln2) with the exact
 * integer part k, a 32-entry Q63 table and a degree-6 alternating Taylor series on
 * r in [0, 1/32), all in Q62 with exact 128-bit products, rounded once to Q(out_q) (half
 * up).  Max error 0.51 LSB of Q(out_q) for out_q <= 30 (0.5 rounding + < 0.01
 * approximation; tests/test_fixmath_c.py, exhaustively for Q30).
 */
uint64_t fx_exp_neg_u(uint32_t y_q16, uint32_t out_q);

/**
 * @brief  exp(-x) for x >= 0 (the barrier's decay exp(-lambda_c t) after a tick gap).
 * @param[in] x_q16  x in Q16; x <= 0 returns 1.0.
 * @return exp(-x) in Q30, in [0, 2^30].
 *
 * <b>Scaling and overflow behaviour:</b> fx_exp_neg_u(x, 30); max error 0.51 LSB of Q30 over
 * the whole int32 domain.  For x >= 22 (FX_EXP_ZERO_Q16) the exact value is below 0.5 LSB
 * and 0 is returned.
 */
static inline int32_t fx_exp_neg_q30(int32_t x_q16)
{
    int32_t r;
    if (x_q16 <= 0)
    {
        r = FX_ONE_Q30;
    }
    else if (x_q16 >= FX_EXP_ZERO_Q16)
    {
        r = 0;
    }
    else
    {
        r = (int32_t)fx_exp_neg_u((uint32_t)x_q16, 30U); /* <= 2^30 */
    }
    return r;
}

#endif /* FIXMATH_H */
