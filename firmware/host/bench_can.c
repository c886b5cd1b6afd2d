/**
 * @file bench_can.c
 *
 * @brief Host-only bench helpers (see bench_can.h): exact CAN frame length, the plant's side of
 *        the DBC codec.
 */

#include "bench_can.h"

#include <math.h>

#include "aseha.h"
#include "aseha_e2e.h"
#include "e2e_p02.h"

/* CAN CRC-15 (polynomial 0x4599, initial value 0) of one bit, MSB first. */
static uint32_t crc15_bit(uint32_t crc, uint32_t bit)
{
    uint32_t top = ((crc >> 14) & 1u) ^ bit;
    crc = (crc << 1) & 0x7FFFu;
    return (top != 0u) ? (crc ^ 0x4599u) : crc;
}

/* Stuff-bit counter: after five equal bits the transmitter inserts a complementary bit, which
 * itself starts the next run. */
typedef struct
{
    uint32_t last; /* value of the current run (2: none yet) */
    uint32_t run;  /* its length */
    uint32_t stuff;
} stuffer_t;

static void stuff_bit(stuffer_t *s, uint32_t bit)
{
    if (bit == s->last)
    {
        s->run++;
    }
    else
    {
        s->last = bit;
        s->run = 1u;
    }
    if (s->run == 5u)
    {
        s->stuff++;
        s->last = bit ^ 1u;
        s->run = 1u;
    }
}

uint32_t bench_frame_bits(uint32_t frame_id, const uint8_t *data, uint32_t length)
{
    if ((frame_id > 0x7FFu) || (length > 8u))
    {
        return 0u;
    }
    /* SOF (0), 11-bit id, RTR (0), IDE (0), r0 (0), 4-bit DLC: 19 bits, then the data, MSB first */
    uint32_t head = (frame_id << 7) | length;
    stuffer_t s = {2u, 0u, 0u};
    uint32_t crc = 0u;
    for (uint32_t i = 0u; i < 19u; i++)
    {
        uint32_t bit = (head >> (18u - i)) & 1u;
        crc = crc15_bit(crc, bit);
        stuff_bit(&s, bit);
    }
    for (uint32_t b = 0u; b < length; b++)
    {
        for (uint32_t i = 0u; i < 8u; i++)
        {
            uint32_t bit = ((uint32_t)data[b] >> (7u - i)) & 1u;
            crc = crc15_bit(crc, bit);
            stuff_bit(&s, bit);
        }
    }
    for (uint32_t i = 0u; i < 15u; i++)
    {
        stuff_bit(&s, (crc >> (14u - i)) & 1u);
    }
    /* + CRC delimiter, ACK slot and delimiter, EOF (7), interframe space (3) */
    return 19u + 8u * length + 15u + s.stuff + 13u;
}

static const e2e_p02_config_t SENSORS_E2E = ASEHA_PLANT_SENSORS_E2E_P02_CONFIG;
static const e2e_p02_config_t VALVE_E2E = ASEHA_VALVE_COMMAND_E2E_P02_CONFIG;

void bench_plant_sensors_encode(int32_t x_l, uint16_t p_p, uint16_t p_r, uint8_t cmd_counter,
                                uint8_t cmd_age, uint8_t counter, uint8_t *out)
{
    struct aseha_plant_sensors_t msg;
    (void)aseha_plant_sensors_init(&msg);
    msg.x_l = x_l;
    msg.p_p = p_p;
    msg.p_r = p_r;
    msg.cmd_counter = cmd_counter;
    msg.cmd_age = cmd_age;
    (void)aseha_plant_sensors_pack(out, &msg, ASEHA_PLANT_SENSORS_LENGTH);
    e2e_p02_protect_counter(&SENSORS_E2E, counter, out);
}

/* clamp to the range, then round((v - offset) / scale) half to even; v is not NaN */
static double bench_raw(const bench_scaling_t *sc, double v)
{
    double c = v;
    if (c < sc->minimum)
    {
        c = sc->minimum;
    }
    else if (c > sc->maximum)
    {
        c = sc->maximum;
    }
    else
    {
        /* inside the range: as it is */
    }
    return nearbyint((c - sc->offset) / sc->scale);
}

int32_t bench_plant_sensors_encode_si(const bench_scaling_t *sc, double x_l, double p_p, double p_r,
                                      double cmd_counter, uint8_t cmd_age, uint8_t counter,
                                      uint8_t *out)
{
    if (isnan(x_l) || isnan(p_p) || isnan(p_r) || isnan(cmd_counter))
    {
        return -1;
    }
    bench_plant_sensors_encode((int32_t)bench_raw(&sc[0], x_l), (uint16_t)bench_raw(&sc[1], p_p),
                               (uint16_t)bench_raw(&sc[2], p_r),
                               (uint8_t)bench_raw(&sc[3], cmd_counter), cmd_age, counter, out);
    return 0;
}

int32_t bench_valve_command_decode(const uint8_t *data, uint32_t length, int32_t *u, uint8_t *mode,
                                   uint8_t *sensor_counter, uint8_t *counter)
{
    if (length != ASEHA_VALVE_COMMAND_LENGTH)
    {
        return BENCH_VALVE_WRONG_DLC;
    }
    *counter = (uint8_t)(data[1] & E2E_P02_COUNTER_MASK);
    if (e2e_p02_compute_crc(&VALVE_E2E, data) != data[0])
    {
        return BENCH_VALVE_CRC_ERROR;
    }
    struct aseha_valve_command_t msg;
    (void)aseha_valve_command_unpack(&msg, data, ASEHA_VALVE_COMMAND_LENGTH);
    *u = msg.u;
    *mode = msg.mode;
    *sensor_counter = msg.sensor_counter;
    return BENCH_VALVE_OK;
}
