/*
 * test_ecu_can.c - plain-C tests of firmware/src/ecu_can.c (with e2e_p02.c and the generated
 * firmware/generated/aseha.c). Built and run under -fsanitize=undefined,address (by
 * tests/test_ecu_can_c.py, and by `make -C firmware test` once the Makefile compiles
 * generated/aseha.c). The last line is "ecu_can: N passed, M failed"; exits non-zero on failure.
 *
 * Frames are built here with the generated pack and e2e_p02_protect_counter(); the cross-check
 * against the independent Python codec (cantools) is tests/test_ecu_can_c.py.
 */
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "aseha.h"
#include "aseha_e2e.h"
#include "e2e_p02.h"
#include "ecu_can.h"

#include "test_check.h"

static void check_eq(long long got, long long want, const char *what, int line)
{
    check((got == want) ? 1 : 0, what, line, got, want);
}

/* Each argument is evaluated exactly once (several have side effects). */
#define CHECK_EQ(got, want) check_eq((long long)(got), (long long)(want), #got, __LINE__)

static const e2e_p02_config_t PS_E2E = ASEHA_PLANT_SENSORS_E2E_P02_CONFIG;
static const e2e_p02_config_t VC_E2E = ASEHA_VALVE_COMMAND_E2E_P02_CONFIG;
static const e2e_p02_config_t S1_E2E = ASEHA_ECU_STATUS1_E2E_P02_CONFIG;
static const e2e_p02_config_t S2_E2E = ASEHA_ECU_STATUS2_E2E_P02_CONFIG;

#define PS_ID ASEHA_PLANT_SENSORS_FRAME_ID

/* A valid PlantSensors frame, as the plant sends it. */
static void ps_frame(uint8_t out[8], int32_t x_l, uint16_t p_p, uint16_t p_r, uint8_t counter)
{
    struct aseha_plant_sensors_t m;
    memset(&m, 0, sizeof m);
    m.x_l = x_l;
    m.p_p = p_p;
    m.p_r = p_r;
    (void)aseha_plant_sensors_pack(out, &m, 8u);
    e2e_p02_protect_counter(&PS_E2E, counter, out);
}

static ecu_can_rx_status_t rx_ps(ecu_can_t *ecu, int32_t x_l, uint16_t p_p, uint16_t p_r,
                                 uint8_t counter, uint32_t now)
{
    uint8_t f[8];
    ps_frame(f, x_l, p_p, p_r, counter);
    return ecu_can_rx(ecu, PS_ID, 8u, f, now);
}

static int mailbox_equal(const ecu_can_mailbox_t *a, const ecu_can_mailbox_t *b)
{
    return (a->x_l_raw == b->x_l_raw) && (a->p_p_raw == b->p_p_raw) && (a->p_r_raw == b->p_r_raw)
           && (a->rx_time_us == b->rx_time_us) && (a->seq == b->seq) && (a->counter == b->counter)
           && (a->lost == b->lost) && (a->valid == b->valid) && (a->cmd_counter == b->cmd_counter)
           && (a->cmd_age_raw == b->cmd_age_raw);
}

static uint32_t total_rejections(const ecu_can_counters_t *c)
{
    return (uint32_t)c->unknown_id + c->wrong_dlc + c->crc_error + c->repeated + c->wrong_sequence
           + c->range;
}

/* A fresh ECU with the default configuration that has accepted one sample (counter c0, t=1000). */
static void started(ecu_can_t *ecu, uint8_t c0)
{
    (void)ecu_can_init(ecu, NULL);
    (void)rx_ps(ecu, 1234, 7000u, 3000u, c0, 1000u);
}

/* ------------------------------------------------------------------------------------------ */

static void test_init_and_config(void)
{
    ecu_can_t ecu;
    ecu_can_config_t cfg;
    ecu_can_sensors_t s;

    ecu_can_default_config(&cfg);
    CHECK_EQ(cfg.stale_timeout_us, 3000);
    CHECK_EQ(cfg.x_l_abs_max_raw, 500000); /* 0.1 m / 0.2 um */
    CHECK_EQ(cfg.p_min_raw, 0);
    CHECK_EQ(cfg.p_max_raw, 4094);
    ecu_can_default_config(NULL); /* no crash */

    CHECK_EQ(ecu_can_init(NULL, NULL), -1);
    CHECK_EQ(ecu_can_init(&ecu, NULL), 0);
    CHECK_EQ(ecu.cfg.stale_timeout_us, 3000);
    CHECK_EQ(ecu.mailbox.valid, 0);
    CHECK_EQ(total_rejections(&ecu.cnt), 0);

    /* invalid configurations leave ecu untouched */
    ecu.cfg.stale_timeout_us = 777u;
    cfg.x_l_abs_max_raw = -1;
    CHECK_EQ(ecu_can_init(&ecu, &cfg), -1);
    cfg.x_l_abs_max_raw = 524289;
    CHECK_EQ(ecu_can_init(&ecu, &cfg), -1);
    cfg.x_l_abs_max_raw = 524288;
    cfg.p_min_raw = 10u;
    cfg.p_max_raw = 9u;
    CHECK_EQ(ecu_can_init(&ecu, &cfg), -1);
    CHECK_EQ(ecu.cfg.stale_timeout_us, 777);
    cfg.p_max_raw = 10u;
    CHECK_EQ(ecu_can_init(&ecu, &cfg), 0);
    CHECK_EQ(ecu.cfg.p_min_raw, 10);

    /* before any sample: not valid, stale, no age */
    ecu_can_sensors(&ecu, 5u, &s);
    CHECK_EQ(s.valid, 0);
    CHECK_EQ(s.stale, 1);
    CHECK_EQ(s.age_us, UINT32_MAX);
    CHECK_EQ(s.counter, 0);
    CHECK_EQ(s.seq, 0);
    ecu_can_sensors(NULL, 5u, &s);   /* no crash */
    ecu_can_sensors(&ecu, 5u, NULL); /* no crash */
    ecu_can_reset(NULL);
    ecu_can_note_release(NULL, 0u);
    CHECK_EQ(ecu_can_rx(NULL, PS_ID, 8u, NULL, 0u), ECU_CAN_UNKNOWN_ID);
}

/* The header's raw ranges are the generated (DBC) ones. */
static void test_raw_ranges_match_generated(void)
{
    CHECK(aseha_plant_sensors_x_l_is_in_range(-ECU_CAN_X_L_ABS_RAW_LIMIT));
    CHECK(aseha_plant_sensors_x_l_is_in_range(ECU_CAN_X_L_ABS_RAW_LIMIT - 1));
    CHECK(!aseha_plant_sensors_x_l_is_in_range(ECU_CAN_X_L_ABS_RAW_LIMIT));
    CHECK(!aseha_plant_sensors_x_l_is_in_range(-ECU_CAN_X_L_ABS_RAW_LIMIT - 1));
    CHECK(aseha_ecu_status1_xi1_is_in_range(ECU_CAN_XI1_RAW_MIN));
    CHECK(aseha_ecu_status1_xi1_is_in_range(ECU_CAN_XI1_RAW_MAX));
    CHECK(!aseha_ecu_status1_xi1_is_in_range(ECU_CAN_XI1_RAW_MIN - 1));
    CHECK(!aseha_ecu_status1_xi1_is_in_range(ECU_CAN_XI1_RAW_MAX + 1));
    CHECK(aseha_ecu_status1_z4_is_in_range(ECU_CAN_Z4_RAW_MIN));
    CHECK(aseha_ecu_status1_z4_is_in_range(ECU_CAN_Z4_RAW_MAX));
    CHECK(!aseha_ecu_status1_z4_is_in_range(ECU_CAN_Z4_RAW_MIN - 1));
    CHECK(!aseha_ecu_status1_z4_is_in_range(ECU_CAN_Z4_RAW_MAX + 1));
    CHECK(aseha_ecu_status1_mode_is_in_range(ECU_CAN_MODE_RAW_MAX));
    CHECK(!aseha_ecu_status1_mode_is_in_range((uint8_t)(ECU_CAN_MODE_RAW_MAX + 1u)));
    CHECK(aseha_valve_command_mode_is_in_range(ECU_CAN_MODE_RAW_MAX));
    CHECK(!aseha_valve_command_mode_is_in_range((uint8_t)(ECU_CAN_MODE_RAW_MAX + 1u)));
    CHECK(aseha_ecu_status2_w_opt_is_in_range((uint16_t)ECU_CAN_W_OPT_RAW_MAX));
    CHECK(!aseha_ecu_status2_w_opt_is_in_range((uint16_t)(ECU_CAN_W_OPT_RAW_MAX + 1)));
    CHECK(aseha_ecu_status2_k_is_in_range((uint32_t)ECU_CAN_K_RAW_MAX));
    CHECK(!aseha_ecu_status2_k_is_in_range((uint32_t)ECU_CAN_K_RAW_MAX + 1u));
    CHECK(aseha_ecu_status2_rx_stale_is_in_range(ECU_CAN_FAULT_COUNT_MAX));
    CHECK(!aseha_ecu_status2_rx_stale_is_in_range((uint8_t)(ECU_CAN_FAULT_COUNT_MAX + 1u)));
    CHECK_EQ(PS_E2E.max_delta_counter, 3);
}

static void test_valid_sequence_with_wrap(void)
{
    ecu_can_t ecu;
    ecu_can_sensors_t s;
    uint32_t i;
    uint8_t counter = 13u; /* any first counter is INITIAL; 13 reaches the wrap soon */

    (void)ecu_can_init(&ecu, NULL);
    for (i = 0u; i < 40u; i++)
    {
        const int32_t x = (int32_t)(i * 12345u) - 250000;
        const uint16_t pp = (uint16_t)(10u + i * 100u);
        const uint16_t pr = (uint16_t)(4094u - i * 100u);
        const uint32_t now = 1000u * (i + 1u);
        CHECK_EQ(rx_ps(&ecu, x, pp, pr, counter, now), ECU_CAN_ACCEPTED);
        ecu_can_sensors(&ecu, now, &s);
        CHECK_EQ(s.x_l_raw, x);
        CHECK_EQ(s.p_p_raw, pp);
        CHECK_EQ(s.p_r_raw, pr);
        CHECK_EQ(s.counter, counter);
        CHECK_EQ(s.rx_time_us, now);
        CHECK_EQ(s.age_us, 0);
        CHECK_EQ(s.valid, 1);
        CHECK_EQ(s.stale, 0);
        CHECK_EQ(s.lost, 0);
        CHECK_EQ(s.seq, i + 1u);
        counter = (uint8_t)((counter + 1u) & 0x0Fu);
    }
    /* the wrap 15 -> 0 happened (13, 14, 15, 0, ...) and was accepted */
    CHECK_EQ(total_rejections(&ecu.cnt), 0);
    CHECK_EQ(ecu.cnt.lost, 0);

    /* explicit wrap check at the boundary */
    (void)ecu_can_init(&ecu, NULL);
    CHECK_EQ(rx_ps(&ecu, 1, 1u, 1u, 15u, 0u), ECU_CAN_ACCEPTED);
    CHECK_EQ(rx_ps(&ecu, 2, 2u, 2u, 0u, 1000u), ECU_CAN_ACCEPTED);
    CHECK_EQ(ecu.mailbox.counter, 0);
    CHECK_EQ(ecu.mailbox.x_l_raw, 2);
    /* the extreme accepted values */
    CHECK_EQ(rx_ps(&ecu, 500000, 4094u, 0u, 1u, 2000u), ECU_CAN_ACCEPTED);
    CHECK_EQ(ecu.mailbox.x_l_raw, 500000);
    CHECK_EQ(rx_ps(&ecu, -500000, 0u, 4094u, 2u, 3000u), ECU_CAN_ACCEPTED);
    CHECK_EQ(ecu.mailbox.x_l_raw, -500000);
    CHECK_EQ(ecu.mailbox.p_r_raw, 4094);
}

static void test_lost_frames_within_max_delta(void)
{
    ecu_can_t ecu;
    started(&ecu, 14u);
    CHECK_EQ(rx_ps(&ecu, 10, 1u, 1u, 0u, 2000u), ECU_CAN_ACCEPTED); /* delta 2 over the wrap */
    CHECK_EQ(ecu.mailbox.lost, 1);
    CHECK_EQ(rx_ps(&ecu, 11, 1u, 1u, 3u, 3000u), ECU_CAN_ACCEPTED); /* delta 3 = max */
    CHECK_EQ(ecu.mailbox.lost, 2);
    CHECK_EQ(rx_ps(&ecu, 12, 1u, 1u, 4u, 4000u), ECU_CAN_ACCEPTED);
    CHECK_EQ(ecu.mailbox.lost, 0);
    CHECK_EQ(ecu.cnt.lost, 3);
    CHECK_EQ(total_rejections(&ecu.cnt), 0);
}

static void test_crc_error(void)
{
    ecu_can_t ecu;
    ecu_can_mailbox_t before;
    uint8_t good[8];
    uint8_t bad[8];
    uint32_t bit;

    started(&ecu, 5u);
    before = ecu.mailbox;
    ps_frame(good, 4321, 100u, 200u, 6u);
    for (bit = 0u; bit < 64u; bit++)
    { /* CRC-8 detects every single-bit error */
        memcpy(bad, good, sizeof bad);
        bad[bit / 8u] = (uint8_t)(bad[bit / 8u] ^ (1u << (bit % 8u)));
        CHECK_EQ(ecu_can_rx(&ecu, PS_ID, 8u, bad, 2000u + bit), ECU_CAN_CRC_ERROR);
    }
    CHECK_EQ(ecu.cnt.crc_error, 64);
    CHECK(mailbox_equal(&ecu.mailbox, &before));
    CHECK_EQ(total_rejections(&ecu.cnt), 64);
    /* a frame of another message (right CRC for its own Data IDs) fails the PlantSensors CRC */
    memcpy(bad, good, sizeof bad);
    e2e_p02_protect_counter(&VC_E2E, 6u, bad);
    CHECK_EQ(ecu_can_rx(&ecu, PS_ID, 8u, bad, 2100u), ECU_CAN_CRC_ERROR);
    /* the E2E state is unchanged: the good frame with delta 1 is plain OK (lost 0) */
    CHECK_EQ(ecu_can_rx(&ecu, PS_ID, 8u, good, 2200u), ECU_CAN_ACCEPTED);
    CHECK_EQ(ecu.mailbox.lost, 0);
    CHECK_EQ(ecu.mailbox.x_l_raw, 4321);
    CHECK_EQ(ecu.cnt.crc_error, 65);
}

static void test_repeated_counter(void)
{
    ecu_can_t ecu;
    ecu_can_mailbox_t before;
    uint8_t f[8];

    started(&ecu, 9u);
    before = ecu.mailbox;
    ps_frame(f, 1234, 7000u, 3000u, 9u);
    CHECK_EQ(ecu_can_rx(&ecu, PS_ID, 8u, f, 2000u), ECU_CAN_REPEATED); /* duplicate */
    CHECK_EQ(rx_ps(&ecu, 999, 1u, 2u, 9u, 3000u), ECU_CAN_REPEATED);   /* frozen counter */
    CHECK_EQ(ecu.cnt.repeated, 2);
    CHECK(mailbox_equal(&ecu.mailbox, &before));
    CHECK_EQ(rx_ps(&ecu, 999, 1u, 2u, 10u, 4000u), ECU_CAN_ACCEPTED);
    CHECK_EQ(ecu.mailbox.lost, 0);
}

static void test_wrong_sequence(void)
{
    ecu_can_t ecu;
    ecu_can_mailbox_t before;
    uint8_t delta;

    for (delta = 4u; delta <= 15u; delta++)
    {
        const uint8_t c0 = 11u;
        const uint8_t c1 = (uint8_t)((c0 + delta) & 0x0Fu);
        started(&ecu, c0);
        before = ecu.mailbox;
        CHECK_EQ(rx_ps(&ecu, -77, 5u, 6u, c1, 2000u), ECU_CAN_WRONG_SEQUENCE);
        CHECK_EQ(ecu.cnt.wrong_sequence, 1);
        CHECK(mailbox_equal(&ecu.mailbox, &before));
        /* re-synchronised on c1: c1 + 1 is accepted, lost 0 */
        CHECK_EQ(rx_ps(&ecu, -78, 5u, 6u, (uint8_t)((c1 + 1u) & 0x0Fu), 3000u), ECU_CAN_ACCEPTED);
        CHECK_EQ(ecu.mailbox.x_l_raw, -78);
        CHECK_EQ(ecu.mailbox.lost, 0);
    }
}

static void test_wrong_dlc(void)
{
    ecu_can_t ecu;
    ecu_can_mailbox_t before;
    uint8_t f[8];
    uint8_t dlc;

    started(&ecu, 2u);
    before = ecu.mailbox;
    ps_frame(f, 55, 66u, 77u, 3u); /* a valid frame, but announced with the wrong length */
    for (dlc = 0u; dlc <= 15u; dlc++)
    {
        if (dlc != 8u)
        {
            CHECK_EQ(ecu_can_rx(&ecu, PS_ID, dlc, f, 2000u), ECU_CAN_WRONG_DLC);
        }
    }
    CHECK_EQ(ecu_can_rx(&ecu, PS_ID, 0u, NULL, 2000u), ECU_CAN_WRONG_DLC);
    CHECK_EQ(ecu_can_rx(&ecu, PS_ID, 8u, NULL, 2000u), ECU_CAN_WRONG_DLC);
    CHECK_EQ(ecu_can_rx(&ecu, PS_ID, 255u, f, 2000u), ECU_CAN_WRONG_DLC);
    CHECK_EQ(ecu.cnt.wrong_dlc, 18);
    CHECK(mailbox_equal(&ecu.mailbox, &before));
    CHECK_EQ(total_rejections(&ecu.cnt), 18);
    CHECK_EQ(ecu_can_rx(&ecu, PS_ID, 8u, f, 3000u), ECU_CAN_ACCEPTED); /* E2E state untouched */
    CHECK_EQ(ecu.mailbox.lost, 0);
}

static void test_unknown_id(void)
{
    static const uint32_t ids[] = {ASEHA_VALVE_COMMAND_FRAME_ID,
                                   ASEHA_ECU_STATUS1_FRAME_ID,
                                   ASEHA_ECU_STATUS2_FRAME_ID,
                                   0x111u,
                                   0x10Fu,
                                   0x000u,
                                   0x7FFu,
                                   0x80000110u,
                                   0x00010110u,
                                   0xFFFFFFFFu};
    ecu_can_t ecu;
    ecu_can_mailbox_t before;
    uint8_t f[8];
    size_t i;

    started(&ecu, 0u);
    before = ecu.mailbox;
    ps_frame(f, 1, 2u, 3u, 1u); /* even a valid PlantSensors payload */
    for (i = 0u; i < sizeof ids / sizeof ids[0]; i++)
    {
        CHECK_EQ(ecu_can_rx(&ecu, ids[i], 8u, f, 2000u), ECU_CAN_UNKNOWN_ID);
        CHECK_EQ(ecu_can_rx(&ecu, ids[i], 3u, NULL, 2000u), ECU_CAN_UNKNOWN_ID); /* id before DLC */
    }
    CHECK_EQ(ecu.cnt.unknown_id, 20);
    CHECK_EQ(total_rejections(&ecu.cnt), 20);
    CHECK(mailbox_equal(&ecu.mailbox, &before));
    CHECK_EQ(ecu_can_rx(&ecu, PS_ID, 8u, f, 3000u), ECU_CAN_ACCEPTED);
    CHECK_EQ(ecu.mailbox.lost, 0);
}

static void test_range(void)
{
    static const int32_t bad_x[] = {500001, -500001, 524287, -524288};
    ecu_can_t ecu;
    ecu_can_config_t cfg;
    ecu_can_mailbox_t before;
    uint8_t c = 4u;
    size_t i;

    started(&ecu, c);
    before = ecu.mailbox;
    for (i = 0u; i < sizeof bad_x / sizeof bad_x[0]; i++)
    {
        c = (uint8_t)((c + 1u) & 0x0Fu);
        CHECK_EQ(rx_ps(&ecu, bad_x[i], 7000u, 3000u, c, 2000u), ECU_CAN_RANGE);
    }
    c = (uint8_t)((c + 1u) & 0x0Fu);
    CHECK_EQ(rx_ps(&ecu, 0, 4095u, 300u, c, 2000u), ECU_CAN_RANGE); /* P_p clipped */
    c = (uint8_t)((c + 1u) & 0x0Fu);
    CHECK_EQ(rx_ps(&ecu, 0, 700u, 4095u, c, 2000u), ECU_CAN_RANGE); /* P_r clipped */
    CHECK_EQ(ecu.cnt.range, 6);
    CHECK_EQ(total_rejections(&ecu.cnt), 6);
    CHECK(mailbox_equal(&ecu.mailbox, &before));
    /* the E2E state advanced with the range-refused frames: c + 1 is OK, lost 0 */
    c = (uint8_t)((c + 1u) & 0x0Fu);
    CHECK_EQ(rx_ps(&ecu, -500000, 4094u, 0u, c, 3000u), ECU_CAN_ACCEPTED);
    CHECK_EQ(ecu.mailbox.lost, 0);
    CHECK_EQ(ecu.mailbox.x_l_raw, -500000);

    /* a configured pressure window and x limit */
    ecu_can_default_config(&cfg);
    cfg.p_min_raw = 100u;
    cfg.p_max_raw = 200u;
    cfg.x_l_abs_max_raw = 0;
    CHECK_EQ(ecu_can_init(&ecu, &cfg), 0);
    CHECK_EQ(rx_ps(&ecu, 0, 100u, 200u, 1u, 0u), ECU_CAN_ACCEPTED);
    CHECK_EQ(rx_ps(&ecu, 0, 99u, 150u, 2u, 0u), ECU_CAN_RANGE);
    CHECK_EQ(rx_ps(&ecu, 0, 150u, 201u, 3u, 0u), ECU_CAN_RANGE);
    CHECK_EQ(rx_ps(&ecu, 1, 150u, 150u, 4u, 0u), ECU_CAN_RANGE);
    CHECK_EQ(rx_ps(&ecu, -1, 150u, 150u, 5u, 0u), ECU_CAN_RANGE);
    CHECK_EQ(rx_ps(&ecu, 0, 150u, 150u, 6u, 0u), ECU_CAN_ACCEPTED);
    CHECK_EQ(ecu.cnt.range, 4);
    /* accept everything */
    cfg.p_min_raw = 0u;
    cfg.p_max_raw = 4095u;
    cfg.x_l_abs_max_raw = 524288;
    CHECK_EQ(ecu_can_init(&ecu, &cfg), 0);
    CHECK_EQ(rx_ps(&ecu, -524288, 4095u, 4095u, 1u, 0u), ECU_CAN_ACCEPTED);
    CHECK_EQ(ecu.mailbox.x_l_raw, -524288);
    CHECK_EQ(rx_ps(&ecu, 524287, 0u, 0u, 2u, 0u), ECU_CAN_ACCEPTED);
    CHECK_EQ(ecu.mailbox.x_l_raw, 524287);
}

static void test_counters_saturate(void)
{
    ecu_can_t ecu;
    uint8_t f[8];
    uint8_t out[8];
    struct aseha_ecu_status2_t st;
    uint32_t i;

    started(&ecu, 1u);
    ps_frame(f, 1, 2u, 3u, 2u);
    f[7] = (uint8_t)(f[7] ^ 0x01u);
    for (i = 0u; i < 70000u; i++)
    {
        (void)ecu_can_rx(&ecu, PS_ID, 8u, f, i);
        (void)ecu_can_rx(&ecu, PS_ID, 7u, f, i);
        (void)ecu_can_rx(&ecu, 0x123u, 8u, f, i);
    }
    CHECK_EQ(ecu.cnt.crc_error, 65535);
    CHECK_EQ(ecu.cnt.wrong_dlc, 65535);
    CHECK_EQ(ecu.cnt.unknown_id, 65535);
    CHECK_EQ(ecu_can_pack_status2(&ecu, 0, 0, out), 8);
    CHECK_EQ(aseha_ecu_status2_unpack(&st, out, 8u), 0);
    CHECK_EQ(st.rx_crc_errors, 15);
    CHECK_EQ(st.rx_dlc_errors, 15);
    CHECK_EQ(st.rx_counter_errors, 0);
    CHECK_EQ(st.rx_stale, 0);
    CHECK_EQ(st.rx_range, 0);
}

static void test_staleness(void)
{
    ecu_can_t ecu;
    ecu_can_config_t cfg;
    ecu_can_sensors_t s;
    uint32_t t0;

    (void)ecu_can_init(&ecu, NULL);
    /* releases before the first sample (INIT) are not counted */
    ecu_can_note_release(&ecu, 0u);
    ecu_can_note_release(&ecu, 100000u);
    CHECK_EQ(ecu.cnt.stale, 0);
    CHECK_EQ(rx_ps(&ecu, 5, 6u, 7u, 1u, 1000u), ECU_CAN_ACCEPTED);
    ecu_can_sensors(&ecu, 1000u, &s);
    CHECK_EQ(s.age_us, 0);
    CHECK_EQ(s.stale, 0);
    ecu_can_sensors(&ecu, 4000u, &s); /* age = timeout: still fresh */
    CHECK_EQ(s.age_us, 3000);
    CHECK_EQ(s.stale, 0);
    ecu_can_note_release(&ecu, 4000u);
    CHECK_EQ(ecu.cnt.stale, 0);
    ecu_can_sensors(&ecu, 4001u, &s);
    CHECK_EQ(s.age_us, 3001);
    CHECK_EQ(s.stale, 1);
    CHECK_EQ(s.valid, 1);   /* the values are still there ... */
    CHECK_EQ(s.x_l_raw, 5); /* ... and unchanged */
    ecu_can_note_release(&ecu, 4001u);
    ecu_can_note_release(&ecu, 5000u);
    ecu_can_note_release(&ecu, 6000u);
    CHECK_EQ(ecu.cnt.stale, 3);
    CHECK_EQ(ecu.stale_latched, 1);
    CHECK_EQ(rx_ps(&ecu, 8, 6u, 7u, 2u, 6500u), ECU_CAN_ACCEPTED); /* a new sample clears it */
    CHECK_EQ(ecu.stale_latched, 0);
    ecu_can_sensors(&ecu, 7000u, &s);
    CHECK_EQ(s.stale, 0);
    CHECK_EQ(s.age_us, 500);
    ecu_can_note_release(&ecu, 7000u);
    CHECK_EQ(ecu.cnt.stale, 3);
    /* a rejected frame does not refresh the sample */
    CHECK_EQ(rx_ps(&ecu, 9, 6u, 7u, 2u, 9000u), ECU_CAN_REPEATED);
    CHECK_EQ(rx_ps(&ecu, 510000, 6u, 7u, 3u, 9100u), ECU_CAN_RANGE);
    ecu_can_sensors(&ecu, 9600u, &s);
    CHECK_EQ(s.age_us, 3100);
    CHECK_EQ(s.stale, 1);
    CHECK_EQ(s.x_l_raw, 8);

    /* the us clock wraps */
    (void)ecu_can_init(&ecu, NULL);
    CHECK_EQ(rx_ps(&ecu, 5, 6u, 7u, 1u, 0xFFFFFF00u), ECU_CAN_ACCEPTED);
    ecu_can_sensors(&ecu, 0x00000100u, &s);
    CHECK_EQ(s.age_us, 0x200);
    CHECK_EQ(s.stale, 0);
    ecu_can_sensors(&ecu, 0x00000C00u, &s);
    CHECK_EQ(s.age_us, 0xD00);
    CHECK_EQ(s.stale, 1);
    /* a sample ahead of now (received after the release instant) has age 0 */
    ecu_can_sensors(&ecu, 0xFFFFFE00u, &s);
    CHECK_EQ(s.age_us, 0);
    CHECK_EQ(s.stale, 0);
    /* the latch keeps a very old sample stale when its age wraps past 2^31 us */
    t0 = 12345u;
    (void)ecu_can_init(&ecu, NULL);
    CHECK_EQ(rx_ps(&ecu, 5, 6u, 7u, 1u, t0), ECU_CAN_ACCEPTED);
    ecu_can_note_release(&ecu, t0 + 4000u);
    ecu_can_sensors(&ecu, t0 + 0x80000000u, &s);
    CHECK_EQ(s.age_us, 0);
    CHECK_EQ(s.stale, 1);
    ecu_can_sensors(&ecu, t0 - 10u, &s);
    CHECK_EQ(s.stale, 1);

    /* a configured timeout */
    ecu_can_default_config(&cfg);
    cfg.stale_timeout_us = 1500u;
    CHECK_EQ(ecu_can_init(&ecu, &cfg), 0);
    CHECK_EQ(rx_ps(&ecu, 5, 6u, 7u, 1u, 0u), ECU_CAN_ACCEPTED);
    ecu_can_sensors(&ecu, 1500u, &s);
    CHECK_EQ(s.stale, 0);
    ecu_can_sensors(&ecu, 1501u, &s);
    CHECK_EQ(s.stale, 1);

    /* rx_stale exported, saturating at 15 */
    (void)ecu_can_init(&ecu, NULL);
    CHECK_EQ(rx_ps(&ecu, 5, 6u, 7u, 1u, 0u), ECU_CAN_ACCEPTED);
    {
        uint32_t k;
        uint8_t out[8];
        struct aseha_ecu_status2_t st;
        for (k = 1u; k <= 20u; k++)
        {
            ecu_can_note_release(&ecu, 3000u + 1000u * k);
        }
        CHECK_EQ(ecu.cnt.stale, 20);
        CHECK_EQ(ecu_can_pack_status2(&ecu, 0, 0, out), 8);
        CHECK_EQ(aseha_ecu_status2_unpack(&st, out, 8u), 0);
        CHECK_EQ(st.rx_stale, 15);
    }
}

/* E2E-check a transmitted frame the way the receiver does. */
static e2e_p02_status_t tx_check(const e2e_p02_config_t *cfg, e2e_p02_rx_t *rx, const uint8_t *f)
{
    return e2e_p02_check(cfg, rx, f);
}

/* The command echo (CmdCounter, CmdAge) reaches the mailbox and the task's view of it; with no
 * sample the age is unknown; a rejected frame's echo is not taken. */
static void test_command_echo(void)
{
    ecu_can_t ecu;
    ecu_can_sensors_t s;
    uint8_t f[8];
    struct aseha_plant_sensors_t m;

    (void)ecu_can_init(&ecu, NULL);
    ecu_can_sensors(&ecu, 0u, &s);
    CHECK_EQ(s.cmd_age_raw, ECU_CAN_CMD_AGE_UNKNOWN);
    memset(&m, 0, sizeof m);
    m.p_p = 400u;
    m.p_r = 300u;
    m.cmd_counter = 7u;
    m.cmd_age = 9u;
    (void)aseha_plant_sensors_pack(f, &m, 8u);
    e2e_p02_protect_counter(&PS_E2E, 1u, f);
    CHECK_EQ(ecu_can_rx(&ecu, PS_ID, 8u, f, 1000u), ECU_CAN_ACCEPTED);
    CHECK_EQ(ecu.mailbox.cmd_counter, 7);
    CHECK_EQ(ecu.mailbox.cmd_age_raw, 9);
    ecu_can_sensors(&ecu, 1200u, &s);
    CHECK_EQ(s.cmd_counter, 7);
    CHECK_EQ(s.cmd_age_raw, 9);
    m.cmd_counter = 12u;
    m.cmd_age = 3u;
    (void)aseha_plant_sensors_pack(f, &m, 8u);
    e2e_p02_protect_counter(&PS_E2E, 2u, f);
    f[0] ^= 0x01u; /* wrong CRC: refused, the mailbox keeps the previous echo */
    CHECK_EQ(ecu_can_rx(&ecu, PS_ID, 8u, f, 2000u), ECU_CAN_CRC_ERROR);
    CHECK_EQ(ecu.mailbox.cmd_counter, 7);
    CHECK_EQ(ecu.mailbox.cmd_age_raw, 9);
    CHECK_EQ(ecu_can_cmd_age_us(9u), 1152);
    CHECK_EQ(ecu_can_cmd_age_us(0u), 0);
    CHECK(ecu_can_cmd_age_us(ECU_CAN_CMD_AGE_UNKNOWN) == UINT32_MAX);
}

static void test_tx_valve_command(void)
{
    ecu_can_t ecu;
    uint8_t out[8];
    struct aseha_valve_command_t vc;
    e2e_p02_rx_t rx;
    uint32_t i;

    (void)ecu_can_init(&ecu, NULL);
    e2e_p02_rx_init(&rx);
    /* before any sample: SensorCounter 0, first alive counter 1 */
    ecu_can_note_release(&ecu, 0u);
    CHECK_EQ(ecu_can_pack_valve_command(&ecu, -123456, 1u, out), 8);
    CHECK_EQ(aseha_valve_command_unpack(&vc, out, 8u), 0);
    CHECK_EQ(vc.counter, 1);
    CHECK_EQ(vc.sensor_counter, 0);
    CHECK_EQ(vc.u, -123456);
    CHECK_EQ(vc.mode, 1);
    CHECK_EQ(out[6] & 0xFCu, 0); /* bits 50..63 zero */
    CHECK_EQ(out[7], 0);
    CHECK_EQ(tx_check(&VC_E2E, &rx, out), E2E_P02_INITIAL);
    CHECK_EQ(out[0], e2e_p02_compute_crc(&VC_E2E, out));

    /* SensorCounter = the sample of the release, even if a newer one arrives meanwhile */
    CHECK_EQ(rx_ps(&ecu, 1, 2u, 3u, 7u, 1000u), ECU_CAN_ACCEPTED);
    ecu_can_note_release(&ecu, 1000u);
    CHECK_EQ(rx_ps(&ecu, 1, 2u, 3u, 8u, 1200u), ECU_CAN_ACCEPTED); /* arrives during compute */
    CHECK_EQ(ecu_can_pack_valve_command(&ecu, 0, 1u, out), 8);
    CHECK_EQ(aseha_valve_command_unpack(&vc, out, 8u), 0);
    CHECK_EQ(vc.sensor_counter, 7);
    CHECK_EQ(vc.counter, 2);
    CHECK_EQ(tx_check(&VC_E2E, &rx, out), E2E_P02_OK);
    ecu_can_note_release(&ecu, 2000u);
    CHECK_EQ(ecu_can_pack_valve_command(&ecu, 0, 1u, out), 8);
    CHECK_EQ(aseha_valve_command_unpack(&vc, out, 8u), 0);
    CHECK_EQ(vc.sensor_counter, 8);
    CHECK_EQ(tx_check(&VC_E2E, &rx, out), E2E_P02_OK);

    /* extremes of u, mode saturation, alive counter wrap, every frame OK for the receiver */
    for (i = 0u; i < 40u; i++)
    {
        const int32_t u = ((i % 2u) == 0u) ? INT32_MIN : INT32_MAX;
        const uint8_t mode = (uint8_t)(i * 37u);
        CHECK_EQ(ecu_can_pack_valve_command(&ecu, u, mode, out), 8);
        CHECK_EQ(aseha_valve_command_unpack(&vc, out, 8u), 0);
        CHECK_EQ(vc.u, u);
        CHECK_EQ(vc.mode, (mode > 3u) ? 3u : mode);
        CHECK_EQ(vc.counter, (4u + i) % 16u);
        CHECK_EQ(tx_check(&VC_E2E, &rx, out), E2E_P02_OK);
    }
    /* NULL: nothing packed, no counter used */
    CHECK_EQ(ecu_can_pack_valve_command(&ecu, 0, 1u, NULL), 0);
    CHECK_EQ(ecu_can_pack_valve_command(NULL, 0, 1u, out), 0);
    CHECK_EQ(ecu_can_pack_valve_command(&ecu, 0, 1u, out), 8);
    CHECK_EQ(tx_check(&VC_E2E, &rx, out), E2E_P02_OK);
}

static void test_tx_status1(void)
{
    static const int32_t xi[][2] = {{0, 0},
                                    {-1, -1},
                                    {8388607, 8388607},
                                    {8388608, 8388607},
                                    {INT32_MAX, 8388607},
                                    {-8388608, -8388608},
                                    {-8388609, -8388608},
                                    {INT32_MIN, -8388608}};
    static const int32_t z4[][2] = {{0, 0},
                                    {524287, 524287},
                                    {524288, 524287},
                                    {INT32_MAX, 524287},
                                    {-524288, -524288},
                                    {-524289, -524288},
                                    {INT32_MIN, -524288},
                                    {-3, -3}};
    ecu_can_t ecu;
    uint8_t out[8];
    struct aseha_ecu_status1_t s1;
    e2e_p02_rx_t rx;
    size_t i;

    (void)ecu_can_init(&ecu, NULL);
    e2e_p02_rx_init(&rx);
    for (i = 0u; i < 8u; i++)
    {
        const uint8_t mode = (uint8_t)(i + 250u * (i % 2u)); /* 0, 251, 2, 253, ... */
        CHECK_EQ(ecu_can_pack_status1(&ecu, mode, xi[i][0], z4[i][0], out), 8);
        CHECK_EQ(aseha_ecu_status1_unpack(&s1, out, 8u), 0);
        CHECK_EQ(s1.xi1, xi[i][1]);
        CHECK_EQ(s1.z4, z4[i][1]);
        CHECK_EQ(s1.mode, (mode > 3u) ? 3u : mode);
        CHECK_EQ(s1.counter, i + 1u);
        CHECK_EQ(out[1] & 0xC0u, 0); /* bits 14..15 zero */
        CHECK_EQ(out[7] & 0xF0u, 0); /* bits 60..63 zero */
        CHECK_EQ(tx_check(&S1_E2E, &rx, out), (i == 0u) ? E2E_P02_INITIAL : E2E_P02_OK);
        CHECK(tx_check(&VC_E2E, &rx, out) == E2E_P02_ERROR); /* not a ValveCommand */
    }
    CHECK_EQ(ecu_can_pack_status1(&ecu, 0u, 0, 0, NULL), 0);
    CHECK_EQ(ecu_can_pack_status1(NULL, 0u, 0, 0, out), 0);
}

static void test_tx_status2(void)
{
    ecu_can_t ecu;
    uint8_t out[8];
    uint8_t f[8];
    struct aseha_ecu_status2_t s2;
    e2e_p02_rx_t rx;
    uint32_t i;

    (void)ecu_can_init(&ecu, NULL);
    e2e_p02_rx_init(&rx);
    CHECK_EQ(ecu_can_pack_status2(&ecu, 4095, 1048575, out), 8);
    CHECK_EQ(aseha_ecu_status2_unpack(&s2, out, 8u), 0);
    CHECK_EQ(s2.w_opt, 4095);
    CHECK_EQ(s2.k, 1048575);
    CHECK_EQ(s2.counter, 1);
    CHECK_EQ(s2.rx_crc_errors + s2.rx_counter_errors + s2.rx_dlc_errors + s2.rx_stale + s2.rx_range,
             0);
    CHECK_EQ(tx_check(&S2_E2E, &rx, out), E2E_P02_INITIAL);
    CHECK_EQ(ecu_can_pack_status2(&ecu, 4096, 1048576, out), 8);
    CHECK_EQ(aseha_ecu_status2_unpack(&s2, out, 8u), 0);
    CHECK_EQ(s2.w_opt, 4095);
    CHECK_EQ(s2.k, 1048575);
    CHECK_EQ(ecu_can_pack_status2(&ecu, INT32_MIN, -1, out), 8);
    CHECK_EQ(aseha_ecu_status2_unpack(&s2, out, 8u), 0);
    CHECK_EQ(s2.w_opt, 0);
    CHECK_EQ(s2.k, 0);
    CHECK_EQ(ecu_can_pack_status2(&ecu, 240, 40000, out), 8); /* 15 rad/s, 8 mm */
    CHECK_EQ(aseha_ecu_status2_unpack(&s2, out, 8u), 0);
    CHECK_EQ(s2.w_opt, 240);
    CHECK_EQ(s2.k, 40000);
    CHECK_EQ(s2.counter, 4);
    CHECK_EQ(tx_check(&S2_E2E, &rx, out), E2E_P02_OK_SOME_LOST); /* 2 frames not checked */

    /* fault counters: 1 crc, 2 repeated + 3 wrong sequence = 5, 4 dlc, 6 range, 7 stale */
    started(&ecu, 0u); /* counter 0 at t = 1000 */
    ps_frame(f, 1, 2u, 3u, 1u);
    f[3] = (uint8_t)(f[3] ^ 0x10u);
    (void)ecu_can_rx(&ecu, PS_ID, 8u, f, 1000u);
    (void)rx_ps(&ecu, 1, 2u, 3u, 0u, 1000u);
    (void)rx_ps(&ecu, 1, 2u, 3u, 0u, 1000u);
    (void)rx_ps(&ecu, 1, 2u, 3u, 5u, 1000u);
    (void)rx_ps(&ecu, 1, 2u, 3u, 10u, 1000u);
    (void)rx_ps(&ecu, 1, 2u, 3u, 15u, 1000u);
    for (i = 0u; i < 4u; i++)
    {
        (void)ecu_can_rx(&ecu, PS_ID, (uint8_t)i, f, 1000u);
    }
    for (i = 0u; i < 6u; i++)
    {
        (void)rx_ps(&ecu, 510000, 2u, 3u, (uint8_t)i, 1000u); /* 15 -> 0 .. 5: in sequence */
    }
    for (i = 0u; i < 7u; i++)
    {
        ecu_can_note_release(&ecu, 5000u + i);
    }
    (void)ecu_can_rx(&ecu, 0x7FFu, 8u, f, 1000u); /* not exported */
    CHECK_EQ(ecu.cnt.crc_error, 1);
    CHECK_EQ(ecu.cnt.repeated, 2);
    CHECK_EQ(ecu.cnt.wrong_sequence, 3);
    CHECK_EQ(ecu.cnt.wrong_dlc, 4);
    CHECK_EQ(ecu.cnt.range, 6);
    CHECK_EQ(ecu.cnt.stale, 7);
    CHECK_EQ(ecu.cnt.unknown_id, 1);
    CHECK_EQ(ecu_can_pack_status2(&ecu, 1, 2, out), 8);
    CHECK_EQ(aseha_ecu_status2_unpack(&s2, out, 8u), 0);
    CHECK_EQ(s2.rx_crc_errors, 1);
    CHECK_EQ(s2.rx_counter_errors, 5);
    CHECK_EQ(s2.rx_dlc_errors, 4);
    CHECK_EQ(s2.rx_range, 6);
    CHECK_EQ(s2.rx_stale, 7);
    CHECK_EQ(s2.w_opt, 1);
    CHECK_EQ(s2.k, 2);
    /* rx_counter_errors saturates on the sum */
    ecu.cnt.repeated = 10u;
    ecu.cnt.wrong_sequence = 10u;
    CHECK_EQ(ecu_can_pack_status2(&ecu, 1, 2, out), 8);
    CHECK_EQ(aseha_ecu_status2_unpack(&s2, out, 8u), 0);
    CHECK_EQ(s2.rx_counter_errors, 15);
    ecu.cnt.repeated = 65535u;
    ecu.cnt.wrong_sequence = 65535u;
    CHECK_EQ(ecu_can_pack_status2(&ecu, 1, 2, out), 8);
    CHECK_EQ(aseha_ecu_status2_unpack(&s2, out, 8u), 0);
    CHECK_EQ(s2.rx_counter_errors, 15);
    CHECK_EQ(ecu_can_pack_status2(NULL, 1, 2, out), 0);
    CHECK_EQ(ecu_can_pack_status2(&ecu, 1, 2, NULL), 0);
}

static void test_tx_counters_independent_and_reset(void)
{
    ecu_can_t ecu;
    ecu_can_config_t cfg;
    uint8_t out[8];
    ecu_can_sensors_t s;
    uint32_t i;

    ecu_can_default_config(&cfg);
    cfg.stale_timeout_us = 2000u;
    (void)ecu_can_init(&ecu, &cfg);
    for (i = 0u; i < 5u; i++)
    {
        (void)ecu_can_pack_valve_command(&ecu, 0, 0u, out);
    }
    CHECK_EQ(out[1] & 0x0Fu, 5);
    (void)ecu_can_pack_status1(&ecu, 0u, 0, 0, out);
    CHECK_EQ(out[1] & 0x0Fu, 1);
    (void)ecu_can_pack_status2(&ecu, 0, 0, out);
    CHECK_EQ(out[1] & 0x0Fu, 1);
    (void)ecu_can_pack_status2(&ecu, 0, 0, out);
    CHECK_EQ(out[1] & 0x0Fu, 2);

    (void)rx_ps(&ecu, 5, 6u, 7u, 3u, 0u);
    (void)rx_ps(&ecu, 5, 6u, 7u, 3u, 0u);
    ecu_can_note_release(&ecu, 9000u);
    CHECK_EQ(ecu.cnt.stale, 1);
    ecu_can_reset(&ecu);
    CHECK_EQ(ecu.cfg.stale_timeout_us, 2000); /* kept */
    CHECK_EQ(total_rejections(&ecu.cnt) + ecu.cnt.stale + ecu.cnt.lost, 0);
    CHECK_EQ(ecu.stale_latched, 0);
    ecu_can_sensors(&ecu, 0u, &s);
    CHECK_EQ(s.valid, 0);
    CHECK_EQ(s.seq, 0);
    (void)ecu_can_pack_valve_command(&ecu, 0, 0u, out);
    CHECK_EQ(out[1] & 0x0Fu, 1);
    CHECK_EQ((out[1] >> 4) & 0x0Fu, 0); /* SensorCounter back to 0 */
    (void)ecu_can_pack_status1(&ecu, 0u, 0, 0, out);
    CHECK_EQ(out[1] & 0x0Fu, 1);
    /* the receiver waits for a first frame again: any counter is accepted */
    CHECK_EQ(rx_ps(&ecu, 5, 6u, 7u, 3u, 0u), ECU_CAN_ACCEPTED);
}

int main(void)
{
    test_init_and_config();
    test_raw_ranges_match_generated();
    test_valid_sequence_with_wrap();
    test_lost_frames_within_max_delta();
    test_crc_error();
    test_repeated_counter();
    test_wrong_sequence();
    test_wrong_dlc();
    test_unknown_id();
    test_range();
    test_counters_saturate();
    test_staleness();
    test_command_echo();
    test_tx_valve_command();
    test_tx_status1();
    test_tx_status2();
    test_tx_counters_independent_and_reset();
    return check_summary("ecu_can");
}
