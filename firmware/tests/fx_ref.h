/**
 * @file    fx_ref.h
 * @brief   Exact, correctly rounded fixed-point functions at any Q format: test references.
 *
 * Not part of the firmware (built only into the C tests and the test library of
 * tests/test_fixmath_c.py: `make -C firmware ref`).  The firmware's library is
 * src/fixmath.h, whose hot-path functions are cheaper (fx_cos2_q30 ~60 instructions against
 * ~1300 for fxr_cos2_q30, fx_tanh_q30 against ~930 for fxr_tanh_q16) with larger, proven
 * error bounds.  fxr_exp_neg_q30 is the firmware's fx_exp_neg_q30 exported for the tests.
 *
 * Conventions used by every function below
 * ----------------------------------------
 * - A value in format Qn (ARM notation Qm.n, m integer bits plus sign) is stored in an
 *   int32_t @c raw and means raw / 2^n.  Q2.29 spans [-4, 4), Q1.30 [-2, 2), Q8.23
 *   [-256, 256), Q15.16 [-32768, 32768).  Intermediates are int64_t / uint64_t and, where
 *   64 bits are not enough, an exact 128-bit product built from 32-bit limbs.
 * - "Rounding" always means round to nearest, ties away from zero, so that every function
 *   is exactly odd/even where the mathematical function is: f(-x) = -f(x) bit for bit.
 * - "Saturates" means the exact result is clamped to [INT32_MIN, INT32_MAX]; no function
 *   ever wraps around.
 * - An error bound "e LSB" is the largest |raw - exact(x) * 2^n| over the stated domain,
 *   where exact(x) is the mathematical function of the exact input value.  The bounds are
 *   checked by firmware/tests/test_fx_ref.c and tests/test_fixmath_c.py.
 * - The library is C99, uses no heap, no recursion, no floating point, and has no
 *   undefined behaviour for any argument value (also for out-of-range shift counts).
 */
#ifndef FX_REF_H
#define FX_REF_H

#include <stdint.h>

/** 1.0 in Q1.30. */
#define FXR_Q30_ONE ((int32_t)0x40000000)

/** theta_max = 1.5 rad in Q2.29: the guard of fxr_tan_q23() and fxr_sec2_q23(). */
#define FXR_THETA_MAX_Q29 ((int32_t)805306368)

/** Status returned by the guarded functions. */
typedef enum
{
    FXR_OK = 0,       /**< Input inside the documented domain, result not clamped. */
    FXR_SATURATED = 1 /**< Input was clamped to the domain bound, result is the bound's. */
} fxr_status_t;

/* ---------------------------------------------------------------------------------------
 * Saturation and basic arithmetic
 * ------------------------------------------------------------------------------------- */

/**
 * @brief  Saturate a 64-bit value to int32.
 * @param[in] v  any int64 value.
 * @return v clamped to [INT32_MIN, INT32_MAX].
 *
 * <b>Scaling and overflow behaviour:</b>
 * The Q format is unchanged.  Values above INT32_MAX return INT32_MAX, values below
 * INT32_MIN return INT32_MIN.  Exact (0 LSB error).
 */
int32_t fxr_sat32(int64_t v);

/**
 * @brief  Saturating addition a + b.
 * @param[in] a, b  int32 values in the same Q format.
 * @return a + b in that Q format.
 *
 * <b>Scaling and overflow behaviour:</b>
 * The sum is formed in int64 and saturated to [INT32_MIN, INT32_MAX].  Exact.
 */
int32_t fxr_add_sat(int32_t a, int32_t b);

/**
 * @brief  Saturating subtraction a - b.
 * @param[in] a, b  int32 values in the same Q format.
 * @return a - b in that Q format.
 *
 * <b>Scaling and overflow behaviour:</b>
 * The difference is formed in int64 and saturated to [INT32_MIN, INT32_MAX].  Exact.
 */
int32_t fxr_sub_sat(int32_t a, int32_t b);

/**
 * @brief  Saturating negation -a.
 * @param[in] a  int32 value in any Q format.
 * @return -a; -INT32_MIN saturates to INT32_MAX.  Exact otherwise.
 *
 * <b>Scaling and overflow behaviour:</b> Q format unchanged; only INT32_MIN saturates.
 */
int32_t fxr_neg_sat(int32_t a);

/**
 * @brief  Saturating absolute value |a|.
 * @param[in] a  int32 value in any Q format.
 * @return |a|; |INT32_MIN| saturates to INT32_MAX.  Exact otherwise.
 *
 * <b>Scaling and overflow behaviour:</b> Q format unchanged; only INT32_MIN saturates.
 */
int32_t fxr_abs_sat(int32_t a);

/**
 * @brief  Requantize: round(v / 2^shift), saturated to int32.
 * @param[in] v      int64 value in Q(n).
 * @param[in] shift  any int.  shift > 0 divides by 2^shift (result in Q(n - shift)),
 *                   shift < 0 multiplies by 2^-shift (result in Q(n - shift)),
 *                   shift = 0 only saturates.
 * @return the requantized value.
 *
 * <b>Scaling and overflow behaviour:</b>
 * Right shifts round to nearest, ties away from zero (so the function is odd).  Left
 * shifts are exact.  The exact result is saturated to [INT32_MIN, INT32_MAX].  Defined for
 * every shift value (|shift| >= 64 gives 0 or saturation as the exact result dictates).
 * Error <= 0.5 LSB of the output format, exactly the correctly rounded value.
 */
int32_t fxr_shift_round(int64_t v, int shift);

/* ---------------------------------------------------------------------------------------
 * Multiplication
 * ------------------------------------------------------------------------------------- */

/**
 * @brief  Multiply with arbitrary Q formats: round(a * b / 2^shift), saturated.
 * @param[in] a      int32 in Q(na).
 * @param[in] b      int32 in Q(nb).
 * @param[in] shift  intended 0..62; the result is in Q(na + nb - shift).  Any other int
 *                   value is handled as in fxr_shift_round() (negative = left shift).
 * @return the product.
 *
 * <b>Scaling and overflow behaviour:</b>
 * The 2x32-bit product is exact in int64 (|a*b| <= 2^62), then rounded to nearest, ties
 * away from zero, and saturated to int32.  Error <= 0.5 LSB (correctly rounded).
 * Example: INT32_MIN * INT32_MIN in Q31 (+1.0) saturates to INT32_MAX.
 */
int32_t fxr_mul_q(int32_t a, int32_t b, int shift);

/**
 * @brief  Q1.31 x Q1.31 -> Q1.31 multiply, fxr_mul_q(a, b, 31).
 * <b>Scaling and overflow behaviour:</b> as fxr_mul_q(); only (-1)*(-1) saturates.
 * Error <= 0.5 LSB.
 */
int32_t fxr_mul_q31(int32_t a, int32_t b);

/**
 * @brief  Q1.30 x Q1.30 -> Q1.30 multiply, fxr_mul_q(a, b, 30).
 * <b>Scaling and overflow behaviour:</b> as fxr_mul_q(); results outside [-2, 2) saturate.
 * Error <= 0.5 LSB.
 */
int32_t fxr_mul_q30(int32_t a, int32_t b);

/**
 * @brief  Q15.16 x Q15.16 -> Q15.16 multiply, fxr_mul_q(a, b, 16).
 * <b>Scaling and overflow behaviour:</b> as fxr_mul_q(); results outside [-32768, 32768)
 * saturate.  Error <= 0.5 LSB.
 */
int32_t fxr_mul_q16(int32_t a, int32_t b);

/**
 * @brief  Q15 x Q15 -> Q15 multiply (int32 containers, Q16.15), fxr_mul_q(a, b, 15).
 * <b>Scaling and overflow behaviour:</b> as fxr_mul_q(); results outside [-65536, 65536)
 * saturate.  Error <= 0.5 LSB.
 */
int32_t fxr_mul_q15(int32_t a, int32_t b);

/* ---------------------------------------------------------------------------------------
 * Division and reciprocal
 * ------------------------------------------------------------------------------------- */

/**
 * @brief  Division with scaling: round(num * 2^shift / den), saturated.
 * @param[in] num    int32 in Q(nn).
 * @param[in] den    int32 in Q(nd).
 * @param[in] shift  any int; the result is in Q(nn - nd + shift).  Negative shift divides
 *                   by an extra 2^-shift.
 * @return the quotient.
 *
 * <b>Scaling and overflow behaviour:</b>
 * Computed on 64-bit magnitudes with an exact shift-and-subtract long division (no UB for
 * INT32_MIN, no overflow for any shift).  Rounded to nearest, ties away from zero, then
 * saturated to int32.  Error <= 0.5 LSB (correctly rounded) whenever den != 0.
 * <b>den == 0</b> returns INT32_MAX if num > 0, -INT32_MAX if num < 0 and 0 if num == 0
 * (sign(num) * INT32_MAX, symmetric on purpose).
 */
int32_t fxr_div_q(int32_t num, int32_t den, int shift);

/**
 * @brief  Reciprocal: 1 / x with x in Q(q_in) and the result in Q(q_out).
 * @param[in] x      int32 in Q(q_in).
 * @param[in] q_in   Q format of x (any int, clamped to [-64, 64]).
 * @param[in] q_out  Q format of the result (any int, clamped to [-64, 64]).
 * @return round(2^(q_in + q_out) / x), saturated.
 *
 * <b>Scaling and overflow behaviour:</b>
 * Same long division as fxr_div_q(), rounded to nearest (ties away from zero) and
 * saturated; error <= 0.5 LSB.  x == 0 returns INT32_MAX.  Typical use: 1/gamma_u.
 */
int32_t fxr_recip_q(int32_t x, int q_in, int q_out);

/* ---------------------------------------------------------------------------------------
 * Square root
 * ------------------------------------------------------------------------------------- */

/**
 * @brief  Integer square root floor(sqrt(x)).
 * @param[in] x  any uint64.
 * @return floor(sqrt(x)), in [0, 2^32 - 1].
 *
 * <b>Scaling and overflow behaviour:</b>
 * Q format: a Q(2n) input gives a Q(n) output.  Exact for every x (bitwise restoring
 * method, 32 iterations, no division); never overflows.
 */
uint32_t fxr_isqrt64(uint64_t x);

/**
 * @brief  Square root with independent input and output formats.
 * @param[in] x      int32 in Q(q_in); x <= 0 returns 0.
 * @param[in] q_in   Q format of x (any int, clamped to [-64, 64]).
 * @param[in] q_out  Q format of the result (any int, clamped to [-64, 64]).
 * @return round(sqrt(x / 2^q_in) * 2^q_out), saturated to INT32_MAX.
 *
 * <b>Scaling and overflow behaviour:</b>
 * Computed exactly on integers as round(sqrt(x * 2^(2 q_out - q_in))), ties away from
 * zero; error <= 0.5 LSB whenever the rounded root is < 2^31.  Otherwise the result
 * saturates to INT32_MAX.  Typical use: valve flow Psi = sqrt(delta P).
 */
int32_t fxr_sqrt_qq(int32_t x, int q_in, int q_out);

/**
 * @brief  Square root in one format: sqrt of a Qq value, returned in Qq.
 * @param[in] x  int32 in Q(q); x <= 0 returns 0.
 * @param[in] q  Q format of input and output (any int, clamped to [-64, 64]).
 * @return round(sqrt(x * 2^q)), i.e. fxr_sqrt_qq(x, q, q).
 *
 * <b>Scaling and overflow behaviour:</b>
 * Error <= 0.5 LSB (correctly rounded).  For q <= 31 the result never saturates
 * (sqrt((2^31 - 1) * 2^31) < 2^31 - 0.5); for q >= 32 roots >= 2^31 saturate to
 * INT32_MAX as in fxr_sqrt_qq().
 */
int32_t fxr_sqrt_q(int32_t x, int q);

/* ---------------------------------------------------------------------------------------
 * Exponential and hyperbolic tangent
 * ------------------------------------------------------------------------------------- */

/**
 * @brief  exp(-x) for x >= 0: the firmware's fx_exp_neg_q30() (fixmath.h), exported so
 *         that the tests can call it through cffi.
 * @param[in] x_q16  x in Q16; x <= 0 returns 1.0.
 * @return exp(-x) in Q30, in [0, 2^30].
 *
 * <b>Scaling and overflow behaviour:</b> as fx_exp_neg_q30(): max error 0.51 LSB over the
 * whole int32 domain; 0 for x >= 22.
 */
int32_t fxr_exp_neg_q30(int32_t x_q16);

/**
 * @brief  Hyperbolic tangent.
 * @param[in] x_q16  x in Q15.16, any value.
 * @return tanh(x) in Q1.30, in [-2^30, 2^30].
 *
 * <b>Scaling and overflow behaviour:</b>
 * tanh(|x|) = (1 - E) / (1 + E), E = exp(-2|x|) in Q62 (see fxr_exp_neg_q30()), quotient
 * by exact long division, rounded to nearest (ties away from zero); odd symmetry exact.
 * Max error 0.51 LSB of Q1.30 (4.8e-10) over the whole int32 input range.
 * Saturation: for |x| >= 12 the result is exactly +-2^30 (+-1.0), which is also the
 * correctly rounded value (1 - tanh(12) < 2^-33).
 */
int32_t fxr_tanh_q16(int32_t x_q16);

/* ---------------------------------------------------------------------------------------
 * Trigonometry (barrier Lyapunov function: theta = pi xi^2 / (2 k^2) in [0, pi/2))
 * ------------------------------------------------------------------------------------- */

/**
 * @brief  sin(theta).
 * @param[in] theta_q29  theta in Q2.29 (radians), any value, i.e. [-4, 4).
 * @return sin(theta) in Q1.30, in [-2^30, 2^30].
 *
 * <b>Scaling and overflow behaviour:</b>
 * Reduction t = |theta| - k pi/2 (|t| <= pi/4) exact in Q61 against a Q61 constant
 * (error 2^-62), then alternating Taylor series of degree 15 (sin) / 14 (cos) in Q62 with
 * 128-bit products, quadrant rotation, and one final rounding to Q30 (ties away from
 * zero).  Max error 0.51 LSB of Q1.30 over the whole input range.  Never saturates.
 */
int32_t fxr_sin_q30(int32_t theta_q29);

/**
 * @brief  cos(theta).
 * @param[in] theta_q29  theta in Q2.29 (radians), any value.
 * @return cos(theta) in Q1.30, in [-2^30, 2^30].
 *
 * <b>Scaling and overflow behaviour:</b> as fxr_sin_q30(); max error 0.51 LSB of Q1.30.
 */
int32_t fxr_cos_q30(int32_t theta_q29);

/**
 * @brief  sin(theta) and cos(theta) in one call.
 * @param[in]  theta_q29  theta in Q2.29 (radians), any value.
 * @param[out] sin_q30    sin(theta) in Q1.30 (not written if NULL).
 * @param[out] cos_q30    cos(theta) in Q1.30 (not written if NULL).
 *
 * <b>Scaling and overflow behaviour:</b> identical results to fxr_sin_q30() and
 * fxr_cos_q30(); max error 0.51 LSB each.
 */
void fxr_sincos_q30(int32_t theta_q29, int32_t *sin_q30, int32_t *cos_q30);

/**
 * @brief  cos^2(theta), the factor the barrier controller multiplies by.
 * @param[in] theta_q29  theta in Q2.29 (radians), any value.
 * @return cos^2(theta) in Q1.30, in [0, 2^30].
 *
 * <b>Scaling and overflow behaviour:</b>
 * Squares the Q62 cosine with a 128-bit product and rounds once to Q30 (ties away from
 * zero).  Max error 0.51 LSB of Q1.30 over the whole input range.  Never saturates.
 */
int32_t fxr_cos2_q30(int32_t theta_q29);

/**
 * @brief  Guarded tan(theta).
 * @param[in]  theta_q29  theta in Q2.29 (radians).  Domain |theta| <= theta_max =
 *                        FXR_THETA_MAX_Q29 = 1.5 rad.
 * @param[out] tan_q23    tan(theta) in Q8.23 (|tan| <= tan(1.5) = 14.10).  Must not be NULL.
 * @return FXR_OK inside the domain; FXR_SATURATED if |theta| > theta_max: theta is then
 *         clamped to +-theta_max and *tan_q23 = +-tan(theta_max) (continuous saturation).
 *
 * <b>Scaling and overflow behaviour:</b>
 * |sin| / cos of the Q62 core by exact long division (23 fraction bits), rounded to
 * nearest (ties away from zero).  Max error 0.51 LSB of Q8.23 (6.1e-8) over the domain.
 * (Near theta_max one input LSB, 2^-29 rad, moves tan by 3.1 output LSB.)
 */
fxr_status_t fxr_tan_q23(int32_t theta_q29, int32_t *tan_q23);

/**
 * @brief  Guarded sec^2(theta) = 1 / cos^2(theta).
 * @param[in]  theta_q29  theta in Q2.29 (radians).  Domain |theta| <= theta_max = 1.5 rad.
 * @param[out] sec2_q23   sec^2(theta) in Q8.23, in [1, sec^2(1.5) = 199.85].  Must not be
 *                        NULL.
 * @return FXR_OK inside the domain; FXR_SATURATED if |theta| > theta_max: theta is then
 *         clamped and *sec2_q23 = sec^2(theta_max) (the caller decides what to do).
 *
 * <b>Scaling and overflow behaviour:</b>
 * cos^2 is formed in Q62 from the Q62 cosine (128-bit product, relative error < 2^-53) and
 * 1 / cos^2 by exact long division (23 fraction bits), rounded to nearest (ties away from
 * zero).  Max error 0.51 LSB of Q8.23 (6.1e-8) over the domain.  theta_max = 1.5 rad keeps
 * sec^2 < 256, the range of Q8.23.  (Near theta_max one input LSB moves sec^2 by 88 LSB.)
 */
fxr_status_t fxr_sec2_q23(int32_t theta_q29, int32_t *sec2_q23);

#endif /* FX_REF_H */
