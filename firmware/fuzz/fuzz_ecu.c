/*
 * fuzz_ecu.c - libFuzzer harness on the ECU's receive path and task (clang
 * -fsanitize=fuzzer,address,undefined; `make -C firmware fuzz FUZZ_SECONDS=N`).
 *
 * Input layout (little-endian; README.md):
 *   bytes 0..15   reference words x_d (Q31 m), v_d (Q29 m/s), a_d (Q22), j_d (Q20)
 *   then records of 14 bytes, one frame each:
 *     [0]     kind: bits 0-1  0 raw frame (id 0x110, data as given: mostly CRC errors)
 *                             1 well-formed PlantSensors: x_L int20 from data[0..2], P_p
 *                               data[3..4], P_r data[5..6], alive counter advanced by 1 + [12] % 4
 *                               (or repeated when [12] & 0x80), E2E-protected like the plant
 *                             2 id from [12..13] (11 bits), data as given
 *                             3 like 1, but the DLC from [1]
 *                   bit 2     run a task release after the frame
 *                   bit 3     advance the time by 2^16 us more (staleness, wrap-around)
 *                   bit 4     the release skips 3 x (DLC byte >> 4) slots (gaps, ECU_GAP_MAX)
 *     [1]     DLC (low nibble: 0..15)
 *     [2..3]  time delta to the previous frame, us
 *     [4..11] data
 *     [12..13] id bits / counter step; kinds 1 and 3: [13] is the command echo (CmdCounter low
 *             nibble, CmdAge high nibble)
 * The task release does what the bench's ECU node does: ecu_can_note_release, ecu_can_sensors;
 * the slot k from a running counter (+1 per release, plus the gaps), r_us = the fuzzed time;
 * have_sample when the mailbox holds a sample not used yet (its seq changed), then x_L nm =
 * raw * 200, P Pa = raw * 6400 and the echo from the mailbox's CmdCounter / CmdAge (resolved to
 * the slot < k with that counter; 15 with counter 0 = none; age 15 = unknown), else bridged; the
 * first sample resets the observer to z0 = (x_L, v_d, a_d, 0); then the ValveCommand with the
 * task's mode (SensorCounter = (k + 1) mod 16 set for bridged slots) and, every 10th,
 * EcuStatus1/2.
 *
 * Invariants checked (abort() on violation, so that libFuzzer reports the input):
 *   rx status: other id -> UNKNOWN_ID, 0x110 with DLC != 8 -> WRONG_DLC, accepted -> the
 *              mailbox holds exactly that frame's values, echo and time;
 *   sensors:   a valid sample is within the configured plausibility limits; no sample ->
 *              stale, age UINT32_MAX;
 *   counters:  never decrease;
 *   task:      |u| <= u_max (the configured current limit), u = clamp(u_raw); u = u_safe in
 *              FAULT and INIT; only the documented mode transitions (INIT->RUN, RUN<->DEGRADED,
 *              DEGRADED->FAULT, FAULT->RUN); RUN only on a used sample, DEGRADED only bridged;
 *              0 <= horizon_us <= h_max_us, 0 before the first sample; every pack returns
 *              DLC 8; the ValveCommand carries the mode and the slot's SensorCounter.
 */
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "aseha.h"
#include "aseha_e2e.h"
#include "e2e_p02.h"
#include "ecu.h"
#include "ecu_can.h"

#define REC 14U
#define REF_BYTES 16U
/* The current limit the invariant checks (tests/test_fuzz.py builds the harness once with
 * -DFUZZ_U_LIMIT_NA=1 to show that a violated invariant is reported). */
#ifndef FUZZ_U_LIMIT_NA
#define FUZZ_U_LIMIT_NA (cfg->ctl.u_max_nA)
#endif

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static uint32_t le32(const uint8_t *b)
{
    return (uint32_t)b[0] | ((uint32_t)b[1] << 8) | ((uint32_t)b[2] << 16) | ((uint32_t)b[3] << 24);
}

static int32_t s32(uint32_t w)
{
    return (w <= 0x7FFFFFFFU) ? (int32_t)w : (int32_t)(w - 0x80000000U) - 0x7FFFFFFF - 1;
}

#define CHECK(c)        \
    do {                \
        if (!(c)) {     \
            abort();    \
        }               \
    } while (0)

static void check_counters(const ecu_can_counters_t *prev, const ecu_can_counters_t *now)
{
    CHECK(now->unknown_id >= prev->unknown_id);
    CHECK(now->wrong_dlc >= prev->wrong_dlc);
    CHECK(now->crc_error >= prev->crc_error);
    CHECK(now->repeated >= prev->repeated);
    CHECK(now->wrong_sequence >= prev->wrong_sequence);
    CHECK(now->range >= prev->range);
    CHECK(now->stale >= prev->stale);
    CHECK(now->lost >= prev->lost);
}

/* Build a well-formed PlantSensors frame from the fuzzed bytes. */
static void make_sensors(const uint8_t *r, uint8_t *counter, uint8_t out[8])
{
    static const e2e_p02_config_t CFG = ASEHA_PLANT_SENSORS_E2E_P02_CONFIG;
    struct aseha_plant_sensors_t m;
    const uint32_t x20 = (uint32_t)r[4] | ((uint32_t)r[5] << 8) | (((uint32_t)r[6] & 0x0FU) << 16);
    m.crc = 0U;
    m.counter = 0U;
    m.x_l = (x20 >= 0x80000U) ? ((int32_t)x20 - 0x100000) : (int32_t)x20;
    m.p_p = (uint16_t)((uint32_t)r[7] | ((uint32_t)r[8] << 8));
    m.p_r = (uint16_t)((uint32_t)r[9] | ((uint32_t)r[10] << 8));
    m.cmd_counter = (uint8_t)(r[13] & 0x0FU);
    m.cmd_age = (uint8_t)(r[13] >> 4);
    (void)memset(out, 0, 8U);
    CHECK(aseha_plant_sensors_pack(out, &m, 8U) == 8);
    if ((r[12] & 0x80U) == 0U) {
        *counter = (uint8_t)((*counter + 1U + (r[12] % 4U)) & 0x0FU);
    }
    e2e_p02_protect_counter(&CFG, *counter, out);
}

typedef struct {
    ecu_t ecu;
    ecu_can_t can;
    int32_t ref[4];
    uint32_t releases;
    uint32_t k;        /* slot of the next release */
    uint32_t seq_used; /* mailbox seq of the last sample used */
    uint32_t mode;     /* mode of the last release */
    uint8_t started;
} harness_t;

/* The slot <= latest whose alive counter ((slot + 1) mod 16) is counter. */
static uint32_t slot_of(uint32_t counter, uint32_t latest)
{
    return latest - ((latest - (counter - 1U)) & 0xFU);
}

static int transition_ok(uint32_t from, uint32_t to)
{
    return (from == to) || ((from == ECU_MODE_INIT) && (to == ECU_MODE_RUN)) ||
           ((from == ECU_MODE_RUN) && (to == ECU_MODE_DEGRADED)) ||
           ((from == ECU_MODE_DEGRADED) && (to == ECU_MODE_RUN)) ||
           ((from == ECU_MODE_DEGRADED) && (to == ECU_MODE_FAULT)) ||
           ((from == ECU_MODE_FAULT) && (to == ECU_MODE_RUN));
}

static void release(harness_t *h, uint32_t now, uint32_t skip)
{
    const aseha_config_t *cfg = &aseha_config_default;
    ecu_can_sensors_t s;
    ecu_in_t in;
    ecu_out_t out;
    uint8_t f[8];
    uint8_t sc;
    ecu_can_note_release(&h->can, now);
    ecu_can_sensors(&h->can, now, &s);
    if (s.valid == 0U) {
        CHECK(s.stale == 1U);
        CHECK(s.age_us == UINT32_MAX);
    } else {
        CHECK((s.x_l_raw <= h->can.cfg.x_l_abs_max_raw) &&
              (s.x_l_raw >= -h->can.cfg.x_l_abs_max_raw));
        CHECK((s.p_p_raw >= h->can.cfg.p_min_raw) && (s.p_p_raw <= h->can.cfg.p_max_raw));
        CHECK((s.p_r_raw >= h->can.cfg.p_min_raw) && (s.p_r_raw <= h->can.cfg.p_max_raw));
    }
    (void)memset(&in, 0, sizeof(in));
    h->k += skip;
    in.k = h->k;
    in.r_us = now;
    in.x_d = h->ref[0];
    in.v_d = h->ref[1];
    in.a_d = h->ref[2];
    in.j_d = h->ref[3];
    if ((s.valid != 0U) && (s.seq != h->seq_used)) {
        h->seq_used = s.seq;
        in.have_sample = 1U;
        in.x_L_nm = s.x_l_raw * 200;
        in.p_p_pa = (int32_t)s.p_p_raw * 6400;
        in.p_r_pa = (int32_t)s.p_r_raw * 6400;
        if (!((s.cmd_age_raw >= 15U) && (s.cmd_counter == 0U)) && (h->releases > 0U)) {
            in.echo_valid = 1U;
            in.echo_src = slot_of(s.cmd_counter, h->k - 1U);
            in.echo_age_valid = (s.cmd_age_raw < 15U) ? 1U : 0U;
            in.echo_age_us = (in.echo_age_valid != 0U) ? ((uint32_t)s.cmd_age_raw * 128U) : 0U;
        }
    } else if (h->started == 0U) {
        return; /* INIT: no sample yet, no release (as the node) */
    } else {
        /* bridged slot */
    }
    if (h->started == 0U) {
        const int32_t z0[4] = {ecu_x_nm_to_q31(in.x_L_nm), in.v_d, in.a_d, 0};
        ecu_reset(&h->ecu, z0);
        h->started = 1U;
    }
    ecu_step(&h->ecu, &in, &out);
    h->releases++;
    {
        const int32_t lim = FUZZ_U_LIMIT_NA;
        const int32_t clamped =
            (out.u_raw_nA > lim) ? lim : ((out.u_raw_nA < -lim) ? -lim : out.u_raw_nA);
        const uint32_t bridged = out.flags & ASEHA_F_BRIDGED;
        CHECK((out.u_nA <= lim) && (out.u_nA >= -lim));
        CHECK(out.u_nA == clamped);
        CHECK(((out.flags & ASEHA_F_GAMMA_ZERO) == 0U) || (out.u_nA == 0) ||
              (out.mode == ECU_MODE_FAULT));
        CHECK(out.mode <= ECU_MODE_FAULT);
        CHECK(transition_ok(h->mode, out.mode));
        CHECK((out.mode != ECU_MODE_FAULT) || (out.u_nA == cfg->tim.u_safe_nA));
        CHECK((out.mode != ECU_MODE_INIT) ||
              ((out.u_nA == cfg->tim.u_safe_nA) && (out.horizon_us == 0U)));
        CHECK((out.mode != ECU_MODE_RUN) || (bridged == 0U));
        CHECK((out.mode != ECU_MODE_DEGRADED) || (bridged != 0U));
        CHECK(out.horizon_us <= (uint32_t)cfg->tim.h_max_us);
        CHECK((cfg->tim.delay_comp != 0U) || (out.horizon_us == 0U));
        h->mode = out.mode;
    }
    if (in.have_sample == 0U) {
        ecu_can_set_sensor_counter(&h->can, (uint8_t)((h->k + 1U) & 0x0FU));
    }
    sc = h->can.release_counter;
    CHECK(ecu_can_pack_valve_command(&h->can, out.u_nA, (uint8_t)out.mode, f) == 8U);
    {
        struct aseha_valve_command_t v;
        CHECK(aseha_valve_command_unpack(&v, f, 8U) == 0);
        CHECK((v.mode == out.mode) && (v.u == out.u_nA) && (v.sensor_counter == sc));
        CHECK((in.have_sample != 0U) || (sc == ((h->k + 1U) & 0x0FU)));
    }
    if ((h->releases % 10U) == 1U) {
        CHECK(ecu_can_pack_status1(&h->can, (uint8_t)out.mode, out.xi1 / 43, out.z[3] / 4194, f) ==
              8U);
        CHECK(ecu_can_pack_status2(&h->can, out.w >> 19, out.k / 429, f) == 8U);
    }
    h->k++;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static harness_t h;
    size_t pos;
    uint32_t now = 0U;
    uint8_t counter = 0U;
    uint32_t i;
    if (size < REF_BYTES) {
        return 0;
    }
    (void)memset(&h, 0, sizeof(h));
    for (i = 0U; i < 4U; i++) {
        h.ref[i] = s32(le32(&data[4U * i]));
    }
    ecu_init(&h.ecu, &aseha_config_default);
    CHECK(ecu_can_init(&h.can, NULL) == 0);
    for (pos = REF_BYTES; (pos + REC) <= size; pos += REC) {
        const uint8_t *r = &data[pos];
        const uint32_t kind = r[0] & 0x3U;
        uint8_t dlc = (uint8_t)(r[1] & 0x0FU);
        uint32_t id = ASEHA_PLANT_SENSORS_FRAME_ID;
        uint8_t f[8];
        ecu_can_counters_t before = h.can.cnt;
        ecu_can_rx_status_t st;
        now += (uint32_t)r[2] | ((uint32_t)r[3] << 8);
        if ((r[0] & 0x8U) != 0U) {
            now += 0x10000U;
        }
        (void)memcpy(f, &r[4], 8U);
        if ((kind == 1U) || (kind == 3U)) {
            make_sensors(r, &counter, f);
            if (kind == 1U) {
                dlc = 8U;
            }
        } else if (kind == 2U) {
            id = ((uint32_t)r[12] | ((uint32_t)r[13] << 8)) & 0x7FFU;
        } else {
            /* raw frame as given */
        }
        st = ecu_can_rx(&h.can, id, dlc, f, now);
        check_counters(&before, &h.can.cnt);
        if (id != ASEHA_PLANT_SENSORS_FRAME_ID) {
            CHECK(st == ECU_CAN_UNKNOWN_ID);
        } else if (dlc != 8U) {
            CHECK(st == ECU_CAN_WRONG_DLC);
        } else if (st == ECU_CAN_ACCEPTED) {
            struct aseha_plant_sensors_t m;
            CHECK(aseha_plant_sensors_unpack(&m, f, 8U) == 0);
            CHECK(h.can.mailbox.x_l_raw == m.x_l);
            CHECK((h.can.mailbox.p_p_raw == m.p_p) && (h.can.mailbox.p_r_raw == m.p_r));
            CHECK(h.can.mailbox.rx_time_us == now);
            CHECK(h.can.mailbox.valid == 1U);
            CHECK((h.can.mailbox.cmd_counter == m.cmd_counter) &&
                  (h.can.mailbox.cmd_age_raw == m.cmd_age));
        } else {
            CHECK(st != ECU_CAN_UNKNOWN_ID);
        }
        if ((r[0] & 0x4U) != 0U) {
            before = h.can.cnt;
            release(&h, now, ((r[0] & 0x10U) != 0U) ? (3U * ((uint32_t)r[1] >> 4)) : 0U);
            check_counters(&before, &h.can.cnt);
        }
    }
    return 0;
}
