/**
 * @file bench_ecu.c
 *
 * @brief Host-only SIL boundary conversion (see bench_ecu.h).
 */

#include "bench_ecu.h"

#include <math.h>

/* 2^f as a double, exact for f in 0..62 */
static double pow2(uint32_t f)
{
    return (double)((uint64_t)1U << f);
}

int32_t bench_ecu_q(double value, uint32_t frac)
{
    const double s = value * pow2(frac);
    if ((s > -2147483648.5) && (s < 2147483647.5)) /* false for NaN */
    {
        return (s >= 0.0) ? (int32_t)(s + 0.5) : (int32_t)(-(int64_t)(0.5 - s));
    }
    if (!isfinite(value))
    {
        return (value > 0.0) ? INT32_MAX : ((value < 0.0) ? INT32_MIN : 0);
    }
    return (s > 0.0) ? INT32_MAX : INT32_MIN;
}

void bench_ecu_step_si(ecu_t *e, ecu_in_t *in, ecu_out_t *out, double x_l, double p_p, double p_r,
                       uint32_t have_sample, double x_d, double v_d, double a_d, double j_d,
                       uint32_t k, uint32_t r_us, uint32_t echo_valid, uint32_t echo_src,
                       uint32_t echo_age_valid, uint32_t echo_age_us, double *o)
{
    if (have_sample != 0U)
    {
        in->x_L_nm = bench_ecu_q(x_l * 1e9, 0U);
        in->p_p_pa = bench_ecu_q(p_p, 0U);
        in->p_r_pa = bench_ecu_q(p_r, 0U);
        in->have_sample = 1U;
    }
    else
    {
        in->x_L_nm = 0;
        in->p_p_pa = 0;
        in->p_r_pa = 0;
        in->have_sample = 0U;
    }
    in->x_d = bench_ecu_q(x_d, 31U);
    in->v_d = bench_ecu_q(v_d, 29U);
    in->a_d = bench_ecu_q(a_d, 22U);
    in->j_d = bench_ecu_q(j_d, 20U);
    in->k = k;
    in->r_us = r_us;
    in->echo_valid = echo_valid;
    in->echo_src = echo_src;
    in->echo_age_valid = echo_age_valid;
    in->echo_age_us = echo_age_us;
    ecu_step(e, in, out);
    o[BENCH_ECU_O_U] = (double)out->u_nA * 1e-9;
    o[BENCH_ECU_O_K] = (out->mode == ECU_MODE_FAULT) ? (double)NAN : (double)out->k / pow2(31U);
    o[BENCH_ECU_O_XI1] = (double)out->xi1 / pow2(31U);
    o[BENCH_ECU_O_Z] = (double)out->z[0] / pow2(31U);
    o[BENCH_ECU_O_Z + 1] = (double)out->z[1] / pow2(29U);
    o[BENCH_ECU_O_Z + 2] = (double)out->z[2] / pow2(22U);
    o[BENCH_ECU_O_Z + 3] = (double)out->z[3] / pow2(20U);
    o[BENCH_ECU_O_W] = (double)out->w / pow2(23U);
    o[BENCH_ECU_O_WD] = (double)out->w_d / pow2(23U);
    o[BENCH_ECU_O_PL] = (double)out->P_L / pow2(4U);
}
