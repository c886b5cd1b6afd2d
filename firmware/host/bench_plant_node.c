/**
 * @file bench_plant_node.c
 *
 * @brief Host-only: the plant node's usual ValveCommand in one call (see bench_plant_node.h).
 */

#include "bench_plant_node.h"

#include "bench_can.h"

int32_t bench_plant_command(const bench_plant_t *p, const bench_disturbances_t *d, double *s,
                            double *t, double u_held, double h, uint32_t n, double *start_rate,
                            const uint8_t *data, uint32_t length, int32_t expected_counter,
                            int32_t *u, uint8_t fields[3])
{
    int32_t u_raw = 0;
    uint8_t mode = 0U;
    uint8_t sensor_counter = 0U;
    uint8_t counter = 0U;
    if (bench_valve_command_decode(data, length, &u_raw, &mode, &sensor_counter, &counter)
        != BENCH_VALVE_OK)
    {
        return BENCH_PLANT_CMD_OTHER;
    }
    if ((expected_counter < 0) || ((int32_t)counter != expected_counter))
    {
        return BENCH_PLANT_CMD_OTHER;
    }
    if (bench_plant_rk4_dist(p, d, s, t, u_held, h, n, start_rate) != BENCH_PROFILE_OK)
    {
        return BENCH_PLANT_CMD_OTHER; /* nothing written: the profiles are the caller's */
    }
    *u = u_raw;
    fields[0] = mode;
    fields[1] = sensor_counter;
    fields[2] = counter;
    return BENCH_PLANT_CMD_APPLIED;
}
