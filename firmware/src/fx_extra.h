/**
 * @file    fx_extra.h
 * @brief   Lean fixed-point primitives for the ECU task's hot path (complements fixmath.h).
 *
 * fixmath.h gives correctly rounded, fully general functions; their cost (measured with
 * callgrind on the host: fx_cos2_q30 ~1300, fx_tanh_q16 ~930, fx_div_q ~360, fx_sqrt_qq ~270
 * instructions per call) does not fit the ECU step budget of 1,500 instructions.  The
 * functions here do only what the task needs, on the domains it needs, with the error bounds
 * stated per function (proved in firmware/README.md and checked densely by
 * firmware/tests/test_ecu.c against the C library in double precision).
 *
 * Conventions: Qn means raw / 2^n; rounding is to nearest (fxe_rsr64 and the helpers built on
 * it round ties up, fxe_mul64x32 and fxe_div_round ties away from zero: |error| <= 0.5 LSB in
 * every case); "saturates" means the exact result is clamped to the output type, never
 * wrapped.  No function has undefined behaviour for any argument
 * value unless a precondition is stated ("Requires:"), and every caller in firmware/src
 * meets the precondition by construction (the comment at the call names why).
 * Signed values are never shifted: magnitudes are shifted as unsigned, and scaling up is
 * done by multiplication with a power of two (fxe_scale64).
 *
 * Division: 64-bit integer division is one instruction on the host and a libgcc call
 * (__aeabi_ldivmod / __aeabi_uldivmod, integer only) on the Cortex-M4.
 */
#ifndef FX_EXTRA_H
#define FX_EXTRA_H

#include <stdint.h>

/** pi/2 in Q30: round(pi/2 * 2^30). */
#define FXE_HALF_PI_Q30 ((int32_t)1686629713)
/** 1.0 in Q30. */
#define FXE_ONE_Q30 ((int32_t)0x40000000)

/* ---------------------------------------------------------------------------------------
 * Saturation, magnitudes, shifts
 * ------------------------------------------------------------------------------------- */

/** |v| as uint64 (exact for every int64, |INT64_MIN| = 2^63). */
static inline uint64_t fxe_mag64(int64_t v)
{
    return (v < 0) ? ((uint64_t)0U - (uint64_t)v) : (uint64_t)v;
}

/** Apply a sign to a magnitude m <= 2^63 - 1 (exact). */
static inline int64_t fxe_signed64(int neg, uint64_t m)
{
    const int64_t s = (int64_t)m;
    return (neg != 0) ? -s : s;
}

/**
 * @brief Saturate int64 to int32.
 * <b>Scaling and overflow behaviour:</b> Q format unchanged; values outside
 * [INT32_MIN, INT32_MAX] are clamped.  Exact.
 */
static inline int32_t fxe_sat32(int64_t v)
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
 * @brief Saturate int64 to int32 and OR @p bit into @p *flags when clamping happened.
 * <b>Scaling and overflow behaviour:</b> as fxe_sat32(); the flag records the saturation.
 */
static inline int32_t fxe_sat32_f(int64_t v, uint32_t *flags, uint32_t bit)
{
    const int32_t r = fxe_sat32(v);
    if ((int64_t)r != v)
    {
        *flags |= bit;
    }
    return r;
}

/** Clamp int32 to [lo, hi] (lo <= hi).  Exact. */
static inline int32_t fxe_clamp32(int32_t v, int32_t lo, int32_t hi)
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
 * @brief round(v / 2^sh) = floor(v / 2^sh + 1/2) (ties rounded up).
 * @param sh  1..62.
 * Requires: |v| < 2^62 (every caller's operand is bounded by 2^62, see the call sites).
 * <b>Scaling and overflow behaviour:</b> Q(n) in, Q(n - sh) out.  Computed on the offset-
 * binary value v + 2^63 (unsigned, no signed shift): floor((v + 2^63 + 2^(sh-1)) / 2^sh)
 * - 2^(63 - sh), which cannot wrap under the precondition.  Error <= 0.5 LSB of the output
 * (the hot-path helpers round ties up rather than away from zero: 3 instructions instead
 * of 8; the bound is the same).
 */
static inline int64_t fxe_rsr64(int64_t v, uint32_t sh)
{
    const uint32_t sh_half = sh - 1U;
    const uint32_t sh_off = 63U - sh;
    const uint64_t half = (uint64_t)1U << sh_half;
    const uint64_t off = (uint64_t)1U << sh_off;             /* 2^63 / 2^sh */
    const uint64_t u = ((uint64_t)v + 0x8000000000000000U) + half;
    const uint64_t q = u >> sh;                              /* < 2^63 */
    return (int64_t)q - (int64_t)off;
}

/**
 * @brief round(a * b / 2^sh) of two int32, as int64 (no saturation needed: |a b| <= 2^62).
 * @param sh  1..62.
 * Requires: (a, b) != (INT32_MIN, INT32_MIN) (|a b| < 2^62 for fxe_rsr64).
 * <b>Scaling and overflow behaviour:</b> Q(na) x Q(nb) -> Q(na + nb - sh); the product is
 * exact in int64, then rounded once.  Error <= 0.5 LSB of the output.
 */
static inline int64_t fxe_mul_rs(int32_t a, int32_t b, uint32_t sh)
{
    return fxe_rsr64((int64_t)a * (int64_t)b, sh);
}

/**
 * @brief v * 2^k without shifting a signed value.
 * Requires: |v| * 2^k <= INT64_MAX (every caller states the range it relies on).
 * <b>Scaling and overflow behaviour:</b> Q(n) -> Q(n + k), exact.
 */
/** 2^k as int64, k in 0..62. */
static inline int64_t fxe_pow2(uint32_t k)
{
    const uint64_t p = (uint64_t)1U << k;
    return (int64_t)p;
}

static inline int64_t fxe_scale64(int64_t v, uint32_t k)
{
    const int64_t p = fxe_pow2(k);
    return v * p;
}

/**
 * @brief round(a * b / 2^sh) with a 64-bit and a 32-bit factor (exact 96-bit product).
 * @param a   any int64.
 * @param b   any int32.
 * @param sh  0..63.
 * @return the rounded value (ties away from zero), saturated to +-(2^63 - 1).
 *
 * <b>Scaling and overflow behaviour:</b> Q(na) x Q(nb) -> Q(na + nb - sh).  The product of
 * the magnitudes is formed exactly as H 2^32 + L from two 32 x 32 -> 64-bit products
 * (H < 2^62 + 2^31, L < 2^32), rounded once, and saturated to +-(2^63 - 1) if it does not
 * fit.  Error <= 0.5 LSB of the output.
 */
static inline int64_t fxe_mul64x32(int64_t a, int32_t b, uint32_t sh)
{
    const uint64_t mask32 = (uint64_t)0xFFFFFFFFU;
    const uint64_t sat = (uint64_t)INT64_MAX;
    const uint64_t ua = fxe_mag64(a);             /* <= 2^63 */
    const uint64_t ub = fxe_mag64((int64_t)b);    /* <= 2^31 */
    const uint64_t lo = (ua & mask32) * ub;       /* < 2^63 */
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
        lw += (uint64_t)1U << s_half;             /* < 2^33 */
        hw += lw >> 32U;
        lw &= mask32;
        /* floor((hw 2^32 + lw) / 2^sh) = hw 2^(32 - sh) + floor(lw / 2^sh) */
        if (hw >= ((uint64_t)1U << s_lim))
        {
            m = sat;
        }
        else
        {
            m = (hw << s_up) + (lw >> sh);        /* <= 2^63 - 1 */
        }
    }
    else
    {
        const uint32_t s_half = sh - 33U;
        const uint32_t s_dn = sh - 32U;
        hw += (uint64_t)1U << s_half;             /* the rounding half lies in the high word */
        m = hw >> s_dn;                           /* <= 2^62 */
    }
    return fxe_signed64((a < 0) != (b < 0), m);
}

/**
 * @brief Error-feedback requantization: round((acc + *res) / 2^sh), keeping the remainder.
 * @param acc  value in Q(n + sh).
 * @param res  residue in Q(n + sh), -2^(sh-1) <= *res < 2^(sh-1); updated to the new remainder.
 * @param sh   1..31.
 * @return the value in Q(n), as int64 (the caller saturates).
 *
 * <b>Scaling and overflow behaviour:</b> the remainder of every rounding is carried into the
 * next one, so a state updated as x += fxe_q_ef(dx, &res, sh) accumulates the exact sum of
 * the increments dx (in Q(n + sh)) with a total error of at most 0.5 LSB of Q(n), instead of
 * 0.5 LSB per update (first-order error feedback).  Requires |acc| <= 2^62.
 */
static inline int64_t fxe_q_ef(int64_t acc, int32_t *res, uint32_t sh)
{
    const int64_t a = acc + (int64_t)*res;
    const int64_t q = fxe_rsr64(a, sh);
    *res = (int32_t)(a - fxe_scale64(q, sh)); /* in [-2^(sh-1), 2^(sh-1)), sh <= 31 */
    return q;
}

/**
 * @brief round(num / den) for den > 0, ties away from zero.
 * Requires: den > 0 and |num| <= 2^62 (then |num| + den/2 cannot overflow).
 * <b>Scaling and overflow behaviour:</b> Q(nn) / Q(nd) -> Q(nn - nd); error <= 0.5 LSB.
 */
static inline int64_t fxe_div_round(int64_t num, int64_t den)
{
    const uint64_t d = (uint64_t)den;
    const uint64_t q = (fxe_mag64(num) + (d >> 1U)) / d;
    return fxe_signed64(num < 0, q);
}

/* ---------------------------------------------------------------------------------------
 * Functions (fx_extra.c)
 * ------------------------------------------------------------------------------------- */

/**
 * @brief round(sqrt(n)) of a uint64 (Newton's method from above on 64-bit integers).
 * <b>Scaling and overflow behaviour:</b> a Q(2m) input gives a Q(m) output; exact rounding
 * (error <= 0.5 LSB) for every n < 2^62; larger n are clamped to 2^62 - 1 first.  Typical
 * use: valve flow sqrt(dP) with dP in Pa, n = dP * 2^36 -> Q18.
 */
uint32_t fxe_sqrt_round(uint64_t n);

/**
 * @brief fxe_sqrt_round() with Newton's method started from *seed (e.g. the previous root).
 * @param seed  in: any value (0 = no seed); out: floor(sqrt(n)).
 * <b>Scaling and overflow behaviour:</b> identical result to fxe_sqrt_round() for every
 * seed (one Newton step from any x > 0 lands at or above floor(sqrt(n)), from where the
 * iteration decreases monotonically to it); a seed close to the root needs 2 divisions.
 */
uint32_t fxe_sqrt_round_seeded(uint64_t n, uint32_t *seed);

/**
 * @brief cos^2(theta) for the barrier, theta in [0, 1.5] rad.
 * @param theta_q29  theta in Q29, clamped to [0, 1.5] first (callers clamp at theta_max).
 * @return cos^2(theta) in Q30, in [0, 2^30].
 * <b>Scaling and overflow behaviour:</b> cos by a degree-7 polynomial in u = theta^2/4
 * (Taylor, truncation < 3.2e-11; for theta < 2^-7 degree 2, truncation < 2^-48) evaluated by
 * Horner in Q30 with u in Q31 (every partial sum lies in [-2, 2)), then squared.
 * Max error <= 7 LSB of Q30 (6.5e-9) (firmware/README.md, "Error bounds of the approximated
 * functions"; measured 3.4 LSB by firmware/tests/test_ecu.c).
 */
int32_t fxe_cos2_q30(int32_t theta_q29);

/**
 * @brief tanh(x) for the PABESO bandwidth law, x >= 0.
 * @param x_q27  x in Q27 (x in [0, 16)); x < 0 returns 0.
 * @return tanh(x) in Q30, in [0, 2^30].
 * <b>Scaling and overflow behaviour:</b> tanh x = (1 - E) / (1 + E), E = exp(-2x) =
 * 2^-n 2^-(j/8) exp(-r) (table of 8 Q30 values, degree-5 Taylor for r < ln2/8), one 64-bit
 * division.  Max error <= 6 LSB of Q30 (5.6e-9; measured 1.5).  For x >= 11, E < 2^-31:
 * returns 2^30.
 */
int32_t fxe_tanh_q30(int32_t x_q27);

/**
 * @brief atan(t) for the VBESO bandwidth law, t >= 0.
 * @param t_q40  t in Q40 (int64, t >= 0; t < 0 returns 0).
 * @return atan(t) in Q30, in [0, pi/2].
 * <b>Scaling and overflow behaviour:</b> t > 1 uses pi/2 - atan(1/t); then
 * atan(s) = pi/6 + atan((s - 1/sqrt3) / (1 + s/sqrt3)) for s > tan(pi/12), and a degree-13
 * odd Taylor polynomial on |s| <= tan(pi/12) (truncation < 2e-10).  Max error <= 6 LSB of
 * Q30 (5.6e-9; measured 1.8).
 */
int32_t fxe_atan_q30(int64_t t_q40);

#endif /* FX_EXTRA_H */
