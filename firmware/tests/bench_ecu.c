/*
 * bench_ecu.c - instruction count of one ECU step on the host (benchmarks/bench_sil.py).
 *
 *     bench_ecu [deadzone|adapting|delay500|delay4500]
 *
 * Runs N_WARM steps of the default configuration on a synthetic trajectory (x_d = 0.05 sin(pi t),
 * the measured position a few um off it, fixed pressures), then N_MEAS steps inside
 * bench_window(), and the same input generation without ecu_step inside bench_harness(), so that
 *     valgrind --tool=callgrind --toggle-collect=bench_window --toggle-collect=bench_harness
 * gives (window - harness) / N_MEAS instructions per ecu_step, split by function.
 *   deadzone: P_L inside PABESO's deadzone (w = w_min, as in the default scenarios);
 *   adapting: P_L outside it (the tanh branch and a new bandwidth, so new gains, every step);
 *   delay500, delay4500: the deadzone case with a constant sampling-to-actuation delay of 0.5 ms
 *   and 4.5 ms echoed by the plant (horizon H = 500 / 4500 us: 1 / 5 prediction sub-steps).
 * Without a delay the echo names the previous slot's command, in effect for one period.
 * Not a unit test (no test_ prefix: the Makefile does not run it).  Uses double only to build
 * the synthetic inputs (never under firmware/src).
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "ecu.h"

#define N_WARM 200U
#define N_MEAS 1000U

static volatile int32_t g_sink;

static uint32_t g_delay_us; /* sampling-to-actuation delay of the case */

static void make_input(uint32_t k, int32_t p_p, ecu_in_t *in)
{
    const uint32_t back = (g_delay_us <= 1000U) ? 1U : ((g_delay_us + 999U) / 1000U);
    const double t = (double)k * 1e-3;
    const double w = 3.14159265358979;
    const double x = 0.05 * sin(w * t);
    in->x_L_nm = (int32_t)lround(x * 1e9 + 3.0e3 * sin(7.0 * t)); /* a few um off the reference */
    in->p_p_pa = p_p;
    in->p_r_pa = 12000000;
    in->x_d = (int32_t)lround(ldexp(x, 31));
    in->v_d = (int32_t)lround(ldexp(0.05 * w * cos(w * t), 29));
    in->a_d = (int32_t)lround(ldexp(-0.05 * w * w * sin(w * t), 22));
    in->j_d = 0;
    in->k = k;
    in->r_us = k * 1000U;
    in->have_sample = 1U;
    in->echo_valid = (k >= back) ? 1U : 0U;
    in->echo_src = k - back;
    in->echo_age_valid = in->echo_valid;
    in->echo_age_us = (back * 1000U) - g_delay_us;
}

__attribute__((noinline)) void bench_window(ecu_t *e, uint32_t k0, int32_t p_p);
__attribute__((noinline)) void bench_harness(uint32_t k0, int32_t p_p);

void bench_window(ecu_t *e, uint32_t k0, int32_t p_p)
{
    ecu_in_t in;
    ecu_out_t out;
    uint32_t k;
    for (k = k0; k < (k0 + N_MEAS); k++)
    {
        make_input(k, p_p, &in);
        ecu_step(e, &in, &out);
        g_sink = out.u_nA;
    }
}

void bench_harness(uint32_t k0, int32_t p_p)
{
    ecu_in_t in;
    uint32_t k;
    for (k = k0; k < (k0 + N_MEAS); k++)
    {
        make_input(k, p_p, &in);
        g_sink = in.x_L_nm;
    }
}

int main(int argc, char **argv)
{
    static ecu_t e;
    ecu_in_t in;
    ecu_out_t out;
    const int32_t z0[4] = {0, (int32_t)lround(ldexp(0.05 * 3.14159265358979, 29)), 0, 0};
    /* deadzone: P_L = 5.6 - 0.2205 * 12 = 2.95 MPa, within 1 MPa of P_nom = 2.82 MPa;
     * adapting: P_p = 8 MPa gives P_L = 5.35 MPa, outside it */
    const char *cs = (argc > 1) ? argv[1] : "deadzone";
    const int adapting = strcmp(cs, "adapting") == 0;
    const int32_t p_p = adapting ? 8000000 : 5600000;
    uint32_t k;
    g_delay_us = (strcmp(cs, "delay500") == 0) ? 500U
                                               : ((strcmp(cs, "delay4500") == 0) ? 4500U : 0U);
    ecu_init(&e, &aseha_config_default);
    ecu_reset(&e, z0);
    for (k = 0U; k < N_WARM; k++)
    {
        make_input(k, p_p, &in);
        ecu_step(&e, &in, &out);
    }
    bench_window(&e, N_WARM, p_p);
    bench_harness(N_WARM, p_p);
    printf("bench_ecu %s: %u measured steps, w = %.4f rad/s, u = %ld nA, H = %lu us, flags 0x%lx\n",
           cs, (unsigned)N_MEAS, ldexp((double)e.est.w, -23), (long)e.ctl_out.u_nA,
           (unsigned long)out.horizon_us, (unsigned long)e.ctl_out.flags);
    return 0;
}
