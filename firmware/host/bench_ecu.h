/**
 * @file bench_ecu.h
 *
 * @brief Host-only helper of the SIL (not firmware: built into the host library only): the
 *        boundary conversion of one release of the ECU task, SI doubles in and out around
 *        ecu_step(), exactly as ecu_emulator/ecu/sil/task.py converts them (SilEcu.
 *        quantize_inputs and SilEcu.output, the Python reference): the same rounding of the
 *        same doubles, so every integer the firmware sees and every double it gives back is
 *        the same. tests/test_sil_boundary.py shows both equal.
 */

#ifndef BENCH_ECU_H
#define BENCH_ECU_H

#include <stdint.h>

#include "ecu.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Outputs of bench_ecu_step_si, in SI (indices into its @p o). */
#define BENCH_ECU_O_U   0 /* A */
#define BENCH_ECU_O_K   1 /* m (NaN in ECU_MODE_FAULT) */
#define BENCH_ECU_O_XI1 2 /* m */
#define BENCH_ECU_O_Z   3 /* 4 values: m, m/s, m/s^2, m/s^3 */
#define BENCH_ECU_O_W   7 /* rad/s */
#define BENCH_ECU_O_WD  8 /* rad/s */
#define BENCH_ECU_O_PL  9 /* Pa */
#define BENCH_ECU_O_N   10

/**
 * @brief  round(value 2^frac) saturated to int32, as the SIL rounds its inputs (task.py q()):
 *         ties away from zero; +inf and values beyond the range saturate, NaN gives 0.
 * @param[in] value  any double.
 * @param[in] frac   0..62.
 * @return the int32.
 * Scaling and overflow behaviour: the product by 2^frac is exact (no overflow below 2^1023);
 * the result saturates to [INT32_MIN, INT32_MAX].
 */
int32_t bench_ecu_q(double value, uint32_t frac);

/**
 * @brief  One release: fill @p in from SI values (SilEcu.quantize_inputs), run ecu_step, and
 *         write the outputs in SI into @p o (SilEcu.output: u nA 1e-9, the Q formats' exact
 *         powers of two).
 * @param[in,out] e     the task (ecu_init done by the caller).
 * @param[out]    in    the integer inputs given to ecu_step (for inspection).
 * @param[out]    out   the integer outputs (mode, flags and horizon are read from here).
 * @param[in]     x_l, p_p, p_r  the sample, m and Pa (ignored, and 0 sent, when !have_sample).
 * @param[in]     x_d, v_d, a_d, j_d  the reference at s_k, SI.
 * @param[in]     k, r_us  slot and release time, already modulo 2^32.
 * @param[in]     echo_valid, echo_src, echo_age_valid, echo_age_us  the echo (ecu_in_t).
 * @param[out]    o     BENCH_ECU_O_N doubles.
 * Scaling and overflow behaviour: inputs as bench_ecu_q (x_L in nm and the pressures in Pa
 * rounded at Q0); outputs are exact conversions of the integers (binary64).
 */
void bench_ecu_step_si(ecu_t *e, ecu_in_t *in, ecu_out_t *out, double x_l, double p_p, double p_r,
                       uint32_t have_sample, double x_d, double v_d, double a_d, double j_d,
                       uint32_t k, uint32_t r_us, uint32_t echo_valid, uint32_t echo_src,
                       uint32_t echo_age_valid, uint32_t echo_age_us, double *o);

#ifdef __cplusplus
}
#endif

#endif /* BENCH_ECU_H */
