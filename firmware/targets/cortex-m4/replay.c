/*
 * replay.c - the generic vector replayer: reads a PIL vector file (pil_vec.h, README.md),
 * performs each operation on the firmware's public C API and writes every result word.
 *
 * The same file is built for the host (pil_io_host.c) and for the Cortex-M4 under QEMU
 * (pil_io_sh.c); ecu_emulator/pil.py compares both output files byte for byte, and the host
 * one with the results the SIL (cffi) run produced for the recorded calls.
 *
 * One ECU task instance and one CAN layer instance; PIL_OP_ECU_INIT / PIL_OP_CAN_INIT
 * re-initialise them, so a file can hold several runs one after the other.
 * Extending the op set: a PIL_OP_* code in pil_vec.h, a function below, a row of OPS, and
 * the same in ecu_emulator/pil.py (OPS) and README.md.
 */
#include <stddef.h>
#include <stdint.h>

#include "ecu.h"
#include "ecu_can.h"
#include "pil_io.h"
#include "pil_vec.h"

static ecu_t g_ecu;
static ecu_can_t g_can;

static int32_t s32(uint32_t w)
{
    /* two's complement word -> int32 without implementation-defined conversion */
    return (w <= 0x7FFFFFFFU) ? (int32_t)w : (int32_t)(w - 0x80000000U) - 0x7FFFFFFF - 1;
}

static uint32_t u32(int32_t v)
{
    return (uint32_t)v;
}

static void frame_words(uint8_t dlc, const uint8_t d[8], uint32_t *out)
{
    out[0] = dlc;
    out[1] = pil_le32(&d[0]);
    out[2] = pil_le32(&d[4]);
}

/* in: - ; out: mode, cfg_ok */
static void op_ecu_init(const uint32_t *in, uint32_t *out)
{
    (void)in;
    ecu_init(&g_ecu, &aseha_config_default);
    out[0] = g_ecu.mode;
    out[1] = g_ecu.cfg_ok;
}

/* in: z0[4] ; out: mode */
static void op_ecu_reset(const uint32_t *in, uint32_t *out)
{
    int32_t z0[4];
    uint32_t i;
    for (i = 0U; i < 4U; i++) {
        z0[i] = s32(in[i]);
    }
    ecu_reset(&g_ecu, z0);
    out[0] = g_ecu.mode;
}

/* in: ecu_in_t (x_L_nm, p_p_pa, p_r_pa, x_d, v_d, a_d, j_d, k, r_us, have_sample, echo_valid,
 *     echo_src, echo_age_valid, echo_age_us: 14 words, field order) ;
 * out: ecu_out_t (u_nA, u_raw_nA, k, xi1, z[4], w, w_d, P_L, gamma, mode, horizon_us, flags) */
static void op_ecu_step(const uint32_t *in, uint32_t *out)
{
    ecu_in_t x;
    ecu_out_t y;
    uint32_t i;
    x.x_L_nm = s32(in[0]);
    x.p_p_pa = s32(in[1]);
    x.p_r_pa = s32(in[2]);
    x.x_d = s32(in[3]);
    x.v_d = s32(in[4]);
    x.a_d = s32(in[5]);
    x.j_d = s32(in[6]);
    x.k = in[7];
    x.r_us = in[8];
    x.have_sample = in[9];
    x.echo_valid = in[10];
    x.echo_src = in[11];
    x.echo_age_valid = in[12];
    x.echo_age_us = in[13];
    ecu_step(&g_ecu, &x, &y);
    out[0] = u32(y.u_nA);
    out[1] = u32(y.u_raw_nA);
    out[2] = u32(y.k);
    out[3] = u32(y.xi1);
    for (i = 0U; i < 4U; i++) {
        out[4U + i] = u32(y.z[i]);
    }
    out[8] = u32(y.w);
    out[9] = u32(y.w_d);
    out[10] = u32(y.P_L);
    out[11] = u32(y.gamma);
    out[12] = y.mode;
    out[13] = y.horizon_us;
    out[14] = y.flags;
}

/* in: stale_timeout_us, x_l_abs_max_raw, p_min_raw, p_max_raw ; out: return value */
static void op_can_init(const uint32_t *in, uint32_t *out)
{
    ecu_can_config_t c;
    c.stale_timeout_us = in[0];
    c.x_l_abs_max_raw = s32(in[1]);
    c.p_min_raw = (uint16_t)(in[2] & 0xFFFFU);
    c.p_max_raw = (uint16_t)(in[3] & 0xFFFFU);
    out[0] = u32((int32_t)ecu_can_init(&g_can, &c));
}

/* in: id, dlc, data[0..3], data[4..7], now_us ; out: ecu_can_rx_status_t */
static void op_can_rx(const uint32_t *in, uint32_t *out)
{
    uint8_t d[8];
    pil_put_le32(&d[0], in[2]);
    pil_put_le32(&d[4], in[3]);
    out[0] = (uint32_t)ecu_can_rx(&g_can, in[0], (uint8_t)(in[1] & 0xFFU), d, in[4]);
}

/* in: now_us ; out: cnt.stale, release_counter, stale_latched */
static void op_can_note_release(const uint32_t *in, uint32_t *out)
{
    ecu_can_note_release(&g_can, in[0]);
    out[0] = g_can.cnt.stale;
    out[1] = g_can.release_counter;
    out[2] = g_can.stale_latched;
}

/* in: now_us ; out: ecu_can_sensors_t (12 words, in field order) */
static void op_can_sensors(const uint32_t *in, uint32_t *out)
{
    ecu_can_sensors_t s;
    ecu_can_sensors(&g_can, in[0], &s);
    out[0] = u32(s.x_l_raw);
    out[1] = s.p_p_raw;
    out[2] = s.p_r_raw;
    out[3] = s.rx_time_us;
    out[4] = s.age_us;
    out[5] = s.seq;
    out[6] = s.counter;
    out[7] = s.lost;
    out[8] = s.valid;
    out[9] = s.stale;
    out[10] = s.cmd_counter;
    out[11] = s.cmd_age_raw;
}

/* in: counter ; out: release_counter */
static void op_can_set_sensor_counter(const uint32_t *in, uint32_t *out)
{
    ecu_can_set_sensor_counter(&g_can, (uint8_t)(in[0] & 0xFFU));
    out[0] = g_can.release_counter;
}

/* in: u_nA, mode ; out: dlc, data[0..3], data[4..7] */
static void op_can_pack_valve(const uint32_t *in, uint32_t *out)
{
    uint8_t d[8] = {0U, 0U, 0U, 0U, 0U, 0U, 0U, 0U};
    const uint8_t dlc = ecu_can_pack_valve_command(&g_can, s32(in[0]), (uint8_t)(in[1] & 0xFFU), d);
    frame_words(dlc, d, out);
}

/* in: mode, xi1_raw, z4_raw ; out: dlc, data[0..3], data[4..7] */
static void op_can_pack_status1(const uint32_t *in, uint32_t *out)
{
    uint8_t d[8] = {0U, 0U, 0U, 0U, 0U, 0U, 0U, 0U};
    const uint8_t dlc =
        ecu_can_pack_status1(&g_can, (uint8_t)(in[0] & 0xFFU), s32(in[1]), s32(in[2]), d);
    frame_words(dlc, d, out);
}

/* in: w_opt_raw, k_raw ; out: dlc, data[0..3], data[4..7] */
static void op_can_pack_status2(const uint32_t *in, uint32_t *out)
{
    uint8_t d[8] = {0U, 0U, 0U, 0U, 0U, 0U, 0U, 0U};
    const uint8_t dlc = ecu_can_pack_status2(&g_can, s32(in[0]), s32(in[1]), d);
    frame_words(dlc, d, out);
}

/* in: - ; out: the 8 counters of ecu_can_counters_t in field order */
static void op_can_counters(const uint32_t *in, uint32_t *out)
{
    const ecu_can_counters_t *c = &g_can.cnt;
    (void)in;
    out[0] = c->unknown_id;
    out[1] = c->wrong_dlc;
    out[2] = c->crc_error;
    out[3] = c->repeated;
    out[4] = c->wrong_sequence;
    out[5] = c->range;
    out[6] = c->stale;
    out[7] = c->lost;
}

typedef struct {
    uint8_t op;
    uint8_t n_in;  /* argument words */
    uint8_t n_out; /* result words */
    void (*fn)(const uint32_t *in, uint32_t *out);
} pil_op_t;

static const pil_op_t OPS[] = {
    {PIL_OP_ECU_INIT, 0U, 2U, op_ecu_init},
    {PIL_OP_ECU_RESET, 4U, 1U, op_ecu_reset},
    {PIL_OP_ECU_STEP, 14U, 15U, op_ecu_step},
    {PIL_OP_CAN_INIT, 4U, 1U, op_can_init},
    {PIL_OP_CAN_RX, 5U, 1U, op_can_rx},
    {PIL_OP_CAN_NOTE_RELEASE, 1U, 3U, op_can_note_release},
    {PIL_OP_CAN_SENSORS, 1U, 12U, op_can_sensors},
    {PIL_OP_CAN_PACK_VALVE, 2U, 3U, op_can_pack_valve},
    {PIL_OP_CAN_PACK_STATUS1, 3U, 3U, op_can_pack_status1},
    {PIL_OP_CAN_PACK_STATUS2, 2U, 3U, op_can_pack_status2},
    {PIL_OP_CAN_COUNTERS, 0U, 8U, op_can_counters},
    {PIL_OP_CAN_SET_SENSOR_COUNTER, 1U, 1U, op_can_set_sensor_counter},
};

static const pil_op_t *find_op(uint8_t op)
{
    size_t i;
    for (i = 0U; i < (sizeof(OPS) / sizeof(OPS[0])); i++) {
        if (OPS[i].op == op) {
            return &OPS[i];
        }
    }
    return NULL;
}

int pil_main(void)
{
    static pil_rec_t rec;
    static uint32_t out[PIL_VEC_MAX_WORDS];
    int rc = pil_vec_begin();
    if (rc != 0) {
        return rc;
    }
    for (;;) {
        const pil_op_t *op;
        rc = pil_vec_next(&rec);
        if (rc <= 0) {
            break;
        }
        op = find_op(rec.op);
        if (op == NULL) {
            return PIL_EXIT_BAD_OP;
        }
        if (rec.n != op->n_in) {
            return PIL_EXIT_BAD_LEN;
        }
        op->fn(rec.w, out);
        if (pil_vec_emit(rec.op, out, op->n_out) != 0) {
            return PIL_EXIT_IO;
        }
    }
    return -rc;
}
