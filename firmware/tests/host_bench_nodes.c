/*
 * host_bench_nodes.c - plain-C checks of the bench's two node paths in C (firmware/host/
 * bench_ecu_node.c and bench_plant_node.c, host-only), built and run under ASan and UBSan by
 * tests/test_ecu_node_c.py. Seeded random frames (valid, repeated, out of sequence, corrupted,
 * foreign ids, wrong DLC), arrival times before and far after the grid, windows of the reference
 * that do and do not hold the slot, any k_last and any set of computed slots: every answer is
 * one of the documented ones and obeys its contract. The equality with the Python node is
 * tests/test_ecu_node_c.py's and tests/test_plant_node_c.py's. The last line is
 * "host_bench_nodes: N passed, M failed"; exits non-zero on failure.
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "aseha.h"
#include "aseha_e2e.h"
#include "bench_ecu.h"
#include "bench_ecu_node.h"
#include "bench_plant_node.h"
#include "e2e_p02.h"
#include "ecu.h"
#include "ecu_can.h"

#include "host_plant.h"
#include "test_check.h"

static uint64_t g_seed = 0x9E3779B97F4A7C15ULL;

static uint32_t rnd(uint32_t n) /* 0 .. n - 1 (n >= 1) */
{
    g_seed = g_seed * 6364136223846793005ULL + 1442695040888963407ULL;
    return (uint32_t)((g_seed >> 33) % n);
}

static const e2e_p02_config_t PS_E2E = ASEHA_PLANT_SENSORS_E2E_P02_CONFIG;
static const e2e_p02_config_t VC_E2E = ASEHA_VALVE_COMMAND_E2E_P02_CONFIG;

static void ps_frame(uint8_t out[8], uint8_t counter, uint8_t cmd_counter, uint8_t cmd_age)
{
    struct aseha_plant_sensors_t m;
    memset(&m, 0, sizeof m);
    m.x_l = (int32_t)rnd(20000U) - 10000;
    m.p_p = (uint16_t)(400U + rnd(3000U));
    m.p_r = (uint16_t)(400U + rnd(3000U));
    m.cmd_counter = cmd_counter;
    m.cmd_age = cmd_age;
    (void)aseha_plant_sensors_pack(out, &m, 8U);
    e2e_p02_protect_counter(&PS_E2E, counter, out);
}

static void check_ecu_node(void)
{
    ecu_can_t can;
    ecu_t e;
    ecu_in_t in;
    ecu_out_t out;
    int32_t z0[4] = {0, 0, 0, 0};
    CHECK(ecu_can_init(&can, NULL) == 0);
    ecu_init(&e, &aseha_config_default);
    ecu_reset(&e, z0);
    enum
    {
        N_REF = 64
    };
    double ref[4 * N_REF];
    for (uint32_t i = 0U; i < 4U * N_REF; i++)
    {
        ref[i] = 1e-3 * sin(0.01 * (double)i);
    }
    bench_ecu_node_t node;
    memset(&node, 0, sizeof node);
    node.period_us = 1000;
    node.grid_phase_us = 0;
    node.q_x = 2e-7;
    node.q_p = 6400.0;
    node.q_cmd_age = 128.0;
    node.ref = ref;
    node.n_ref = N_REF;
    uint8_t counter = 0U;
    int64_t t = 0;
    int64_t k_last = -1;
    uint64_t sent = 0U;
    int counts[4] = {0, 0, 0, 0}; /* released, rejected, late, no_ref */
    for (int i = 0; i < 20000; i++)
    {
        uint8_t f[8];
        double o[BENCH_ECU_O_N];
        uint8_t valve[8];
        const uint32_t kind = rnd(10U);
        uint32_t id = ASEHA_PLANT_SENSORS_FRAME_ID;
        uint8_t c = (uint8_t)((counter + 1U) & 0x0FU);
        if (kind == 0U)
        {
            c = counter; /* repeated */
        }
        else if (kind == 1U)
        {
            c = (uint8_t)rnd(16U); /* out of sequence, or by chance in it */
        }
        ps_frame(f, c, (uint8_t)rnd(16U), (uint8_t)rnd(16U));
        if (kind == 2U)
        {
            f[rnd(8U)] ^= (uint8_t)(1U << rnd(8U)); /* corrupted */
        }
        if (kind == 3U)
        {
            id = rnd(0x800U); /* any id, PlantSensors' by chance */
        }
        /* time: mostly a period on, sometimes before the grid or far after it */
        const uint32_t tk = rnd(20U);
        t = (tk == 0U) ? -(int64_t)rnd(5000U)
                       : ((tk == 1U) ? t + 4000000000LL : t + 1000 + rnd(700U));
        if (rnd(8U) == 0U)
        {
            k_last = (int64_t)rnd(100000U) - 1; /* any history */
            sent = ((uint64_t)rnd(1U << 31) << 33) ^ (uint64_t)rnd(1U << 31);
        }
        node.k0 = (int64_t)rnd(2U) * (t / 1000 - 8); /* a window at 0 or around the slot */
        const int64_t k = bench_ecu_node_rx(&node, &can, &e, &in, &out, id, f, t, k_last, sent, o,
                                            valve);
        if (k >= 0)
        {
            counts[0]++;
            const int64_t latest = (t >= 0) ? t / 1000 : -((-t + 999) / 1000);
            CHECK((k > k_last) && (k <= latest) && (k > latest - 16));
            CHECK((k >= node.k0) && (k - node.k0 < node.n_ref));
            struct aseha_valve_command_t vc;
            CHECK(aseha_valve_command_unpack(&vc, valve, 8U) == 0);
            CHECK(vc.sensor_counter == (uint8_t)((uint64_t)(k + 1) & 0x0FU));
            CHECK(vc.mode == (uint8_t)out.mode);
            for (uint32_t j = 0U; j < BENCH_ECU_O_N; j++)
            {
                CHECK((j == BENCH_ECU_O_K) || isfinite(o[j]));
            }
            sent = (k - k_last < 64) ? ((sent << (uint64_t)(k - k_last)) | 1U) : 1U;
            k_last = k;
        }
        else
        {
            CHECK((k == BENCH_ECU_NODE_REJECTED) || (k == BENCH_ECU_NODE_LATE)
                  || (k == BENCH_ECU_NODE_NO_REF));
            counts[(k == BENCH_ECU_NODE_REJECTED) ? 1 : ((k == BENCH_ECU_NODE_LATE) ? 2 : 3)]++;
        }
        if (k != BENCH_ECU_NODE_REJECTED)
        {
            counter = can.mailbox.counter;
        }
    }
    for (int j = 0; j < 4; j++)
    {
        CHECK(counts[j] > 100); /* every answer given many times */
    }
}

static void check_plant_command(void)
{
    const bench_plant_t p = host_plant(0.0);
    bench_profile_t sine;
    memset(&sine, 0, sizeof sine);
    sine.kind = BENCH_PROFILE_SINE;
    sine.amplitude = 100.0;
    sine.freq_hz = 2.0;
    bench_disturbances_t d = {&sine, 1U, NULL, 0U};
    double s[5] = {0.01, 0.0, 3e6, 1.5e6, 0.0};
    double t = 0.0;
    int32_t last = -1; /* the last valid counter (-1: none) */
    int applied = 0;
    int other = 0;
    for (int i = 0; i < 5000; i++)
    {
        struct aseha_valve_command_t m;
        memset(&m, 0, sizeof m);
        m.u = (int32_t)rnd(2000000U) - 1000000;
        m.mode = (uint8_t)rnd(4U);
        m.sensor_counter = (uint8_t)rnd(16U);
        uint8_t f[8];
        (void)aseha_valve_command_pack(f, &m, 8U);
        const uint8_t c = (rnd(4U) == 0U) ? (uint8_t)rnd(16U) : (uint8_t)((last + 1) & 0x0F);
        e2e_p02_protect_counter(&VC_E2E, c, f);
        const uint32_t kind = rnd(10U);
        if (kind == 0U)
        {
            f[rnd(8U)] ^= (uint8_t)(1U << rnd(8U));
        }
        const uint32_t len = (kind == 1U) ? rnd(9U) : 8U;
        double s_before[5];
        memcpy(s_before, s, sizeof s);
        const double t_before = t;
        double rate[5] = {0.0, 0.0, 0.0, 0.0, 0.0};
        int32_t u = 0;
        uint8_t fields[3] = {0U, 0U, 0U};
        const int32_t want = ((last < 0) || (rnd(8U) == 0U)) ? -1 : ((last + 1) & 0x0F);
        const int32_t r = bench_plant_command(&p, &d, s, &t, 1e-3, 1e-4, 1U + rnd(5U), rate, f, len,
                                              want, &u, fields);
        if (r == BENCH_PLANT_CMD_APPLIED)
        {
            applied++;
            CHECK((want >= 0) && (fields[2] == (uint8_t)want) && (len == 8U));
            CHECK((u == m.u) && (fields[0] == m.mode) && (fields[1] == m.sensor_counter));
            CHECK(t > t_before);
        }
        else
        {
            other++;
            CHECK(r == BENCH_PLANT_CMD_OTHER);
            CHECK((memcmp(s, s_before, sizeof s) == 0) && (t == t_before)); /* nothing advanced */
        }
        if ((r == BENCH_PLANT_CMD_APPLIED) || (rnd(2U) == 0U))
        {
            last = (int32_t)c; /* taken, here or by the Python path */
        }
        if (fabs(s[0]) > 0.05) /* keep the piston in its stroke */
        {
            s[0] = 0.01;
            s[1] = 0.0;
        }
    }
    CHECK((applied > 500) && (other > 500));
}

int main(void)
{
    check_ecu_node();
    check_plant_command();
    return check_summary("host_bench_nodes");
}
