/*
 * bench.c - instructions per call of the ECU task and the CAN layer on the Cortex-M4, measured
 * under QEMU with -icount (benchmarks/bench_m4_insns.py runs it and converts).
 *
 * Method.  With `-icount shift=S` QEMU advances its virtual clock by 2^S ns per executed
 * instruction and derives every timer from that clock; SysTick counts the 25 MHz system clock,
 * i.e. one tick per 40 / 2^S instructions (S = 3: 5 instructions).  Every measured call is
 * bracketed by two reads of SYST_CVR (free-running 24-bit down counter, no interrupt); the
 * ticks of all calls of a kind are summed.  The same bracket around nothing ("empty") is the
 * measurement overhead, subtracted by the host; a loop of a known instruction count
 * ("calib_loop": 2 instructions per iteration) checks the conversion factor.  Each bracket is
 * quantised to one tick (the error of one bracket is in (-1, +1) tick), so a mean over many
 * calls is within one tick of the truth; a dither of 2..10 instructions before each bracket
 * (outside it) spreads the phase of the bracket over the five tick phases.
 *
 * Input: a PIL vector file (pil_vec.h); its ECU ops run on one ECU task instance through the
 * public API (ecu_step(), and the CAN ops on one ecu_can_t), one bracket per call.
 * Steps are split into "dz" (P_L inside PABESO's deadzone and w = w_min: no tanh, no new gains)
 * and "ad" (adapting: |P_L - P_nom| >= delta_P, the tanh branch, or w != w_min, w_opt still
 * moving: new gains), and by the prediction's sub-steps n = ceil(H / T) ("h0" .. "h6", 6 = six
 * or more; n = 0: no prediction, the controller acts on PABESO's estimate).
 * Output: text lines "name value" (sums of ticks and call counts).
 */
#include <stdint.h>

#include "ecu.h"
#include "ecu_can.h"
#include "pil_io.h"
#include "pil_vec.h"
#include "systick.h"

/* 2 instructions per iteration (subs, bne) + the call; n >= 1 */
__attribute__((naked, noinline)) static void calib_loop(uint32_t n)
{
    __asm__ volatile("1: subs r0, r0, #1\n\t"
                     "bne 1b\n\t"
                     "bx lr\n\t");
    (void)n;
}

enum {
    M_EMPTY,
    M_CAL1,
    M_CAL2,
    M_STEP_DZ,
    M_STEP_AD,
    M_H0,
    M_H1,
    M_H2,
    M_H3,
    M_H4,
    M_H5,
    M_H6,
    M_RX,
    M_RELEASE,
    M_SENSORS,
    M_SET_COUNTER,
    M_PACK_VALVE,
    M_PACK_STATUS1,
    M_PACK_STATUS2,
    M_N
};

static const char *const NAMES[M_N] = {
    "empty", "calib_1000", "calib_3000", "step_dz", "step_ad", "step_h0", "step_h1",
    "step_h2", "step_h3", "step_h4", "step_h5", "step_h6", "can_rx", "can_note_release",
    "can_sensors", "can_set_sensor_counter", "can_pack_valve", "can_pack_status1",
    "can_pack_status2"};

static uint64_t g_ticks[M_N];
static uint32_t g_count[M_N];

static ecu_t g_a;
static ecu_can_t g_can;

/* Phase dither: 2..10 extra instructions before each bracket, cycling through the five
 * residues mod 5, so that a code path of constant length is not always quantised the same way. */
static uint32_t g_dither;
static void dither(void)
{
    g_dither = (g_dither >= 5U) ? 1U : (g_dither + 1U);
    calib_loop(g_dither);
}

#define T_START(t0) (dither(), (t0) = SYST_CVR)
#define T_STOP(t0, m)                                                        \
    do {                                                                     \
        const uint32_t t1_ = SYST_CVR;                                       \
        g_ticks[(m)] += (uint64_t)(((t0) - t1_) & SYST_MASK);                \
        g_count[(m)]++;                                                      \
    } while (0)

static int32_t s32(uint32_t w)
{
    return (w <= 0x7FFFFFFFU) ? (int32_t)w : (int32_t)(w - 0x80000000U) - 0x7FFFFFFF - 1;
}

static void do_step(const uint32_t *w)
{
    ecu_in_t in;
    ecu_out_t out;
    uint32_t t0;
    uint32_t d;
    uint32_t n;
    int adapting;
    int64_t dev;
    in.x_L_nm = s32(w[0]);
    in.p_p_pa = s32(w[1]);
    in.p_r_pa = s32(w[2]);
    in.x_d = s32(w[3]);
    in.v_d = s32(w[4]);
    in.a_d = s32(w[5]);
    in.j_d = s32(w[6]);
    in.k = w[7];
    in.r_us = w[8];
    in.have_sample = w[9];
    in.echo_valid = w[10];
    in.echo_src = w[11];
    in.echo_age_valid = w[12];
    in.echo_age_us = w[13];
    T_START(t0);
    ecu_step(&g_a, &in, &out);
    d = (t0 - SYST_CVR) & SYST_MASK;
    /* classify by the state after the step (P_L of this release) */
    dev = (int64_t)out.P_L - (int64_t)g_a.cfg->obs.P_nom;
    dev = (dev < 0) ? -dev : dev;
    adapting = ((dev >= (int64_t)g_a.cfg->obs.delta_P) || (out.w != g_a.cfg->obs.w_min)) ? 1 : 0;
    g_ticks[M_STEP_DZ + (uint32_t)adapting] += d;
    g_count[M_STEP_DZ + (uint32_t)adapting]++;
    n = (out.horizon_us + 999U) / 1000U;
    n = (n > 6U) ? 6U : n;
    g_ticks[M_H0 + n] += d;
    g_count[M_H0 + n]++;
}

static void do_op(const pil_rec_t *r)
{
    uint32_t t0;
    uint8_t d[8];
    ecu_can_sensors_t s;
    int32_t z0[4];
    uint32_t i;
    switch (r->op) {
    case PIL_OP_ECU_INIT:
        ecu_init(&g_a, &aseha_config_default);
        break;
    case PIL_OP_ECU_RESET:
        for (i = 0U; i < 4U; i++) {
            z0[i] = s32(r->w[i]);
        }
        ecu_reset(&g_a, z0);
        break;
    case PIL_OP_ECU_STEP:
        do_step(r->w);
        break;
    case PIL_OP_CAN_INIT:
        (void)ecu_can_init(&g_can, NULL);
        g_can.cfg.stale_timeout_us = r->w[0];
        break;
    case PIL_OP_CAN_RX:
        pil_put_le32(&d[0], r->w[2]);
        pil_put_le32(&d[4], r->w[3]);
        T_START(t0);
        (void)ecu_can_rx(&g_can, r->w[0], (uint8_t)(r->w[1] & 0xFFU), d, r->w[4]);
        T_STOP(t0, M_RX);
        break;
    case PIL_OP_CAN_NOTE_RELEASE:
        T_START(t0);
        ecu_can_note_release(&g_can, r->w[0]);
        T_STOP(t0, M_RELEASE);
        break;
    case PIL_OP_CAN_SENSORS:
        T_START(t0);
        ecu_can_sensors(&g_can, r->w[0], &s);
        T_STOP(t0, M_SENSORS);
        break;
    case PIL_OP_CAN_SET_SENSOR_COUNTER:
        T_START(t0);
        ecu_can_set_sensor_counter(&g_can, (uint8_t)(r->w[0] & 0xFFU));
        T_STOP(t0, M_SET_COUNTER);
        break;
    case PIL_OP_CAN_PACK_VALVE:
        T_START(t0);
        (void)ecu_can_pack_valve_command(&g_can, s32(r->w[0]), (uint8_t)(r->w[1] & 0xFFU), d);
        T_STOP(t0, M_PACK_VALVE);
        break;
    case PIL_OP_CAN_PACK_STATUS1:
        T_START(t0);
        (void)ecu_can_pack_status1(&g_can, (uint8_t)(r->w[0] & 0xFFU), s32(r->w[1]), s32(r->w[2]), d);
        T_STOP(t0, M_PACK_STATUS1);
        break;
    case PIL_OP_CAN_PACK_STATUS2:
        T_START(t0);
        (void)ecu_can_pack_status2(&g_can, s32(r->w[0]), s32(r->w[1]), d);
        T_STOP(t0, M_PACK_STATUS2);
        break;
    default:
        break;
    }
}

static void put_str(const char *s)
{
    uint32_t n = 0U;
    while (s[n] != '\0') {
        n++;
    }
    (void)pil_out(s, n);
}

static void put_u64(uint64_t v)
{
    char b[21];
    uint32_t i = 20U;
    b[20] = '\0';
    do {
        i--;
        b[i] = (char)('0' + (int)(v % 10U));
        v /= 10U;
    } while ((v != 0U) && (i > 0U));
    put_str(&b[i]);
}

static void put_line(const char *name, const char *suffix, uint64_t v)
{
    put_str(name);
    put_str(suffix);
    put_str(" ");
    put_u64(v);
    put_str("\n");
}

int pil_main(void)
{
    static pil_rec_t rec;
    uint32_t t0;
    uint32_t i;
    int rc;
    SYST_RVR = SYST_MASK;
    SYST_CVR = 0U;
    SYST_CSR = SYST_CSR_ENABLE | SYST_CSR_CLKSOURCE;
    for (i = 0U; i < 10000U; i++) {
        T_START(t0);
        T_STOP(t0, M_EMPTY);
    }
    for (i = 0U; i < 100U; i++) {
        T_START(t0);
        calib_loop(1000U);
        T_STOP(t0, M_CAL1);
        T_START(t0);
        calib_loop(3000U);
        T_STOP(t0, M_CAL2);
    }
    rc = pil_vec_read_header();
    if (rc != 0) {
        return rc;
    }
    for (;;) {
        rc = pil_vec_next(&rec);
        if (rc <= 0) {
            break;
        }
        do_op(&rec);
    }
    for (i = 0U; i < (uint32_t)M_N; i++) {
        put_line(NAMES[i], "_ticks", g_ticks[i]);
        put_line(NAMES[i], "_calls", g_count[i]);
    }
    put_line("sizeof_ecu_t", "", sizeof(ecu_t));
    put_line("sizeof_ecu_can_t", "", sizeof(ecu_can_t));
    return -rc;
}
