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

/* CAN CRC-15 (polynomial 0x4599, initial value 0), a byte at a time, MSB first: entry b is the
 * CRC of byte b alone, so crc' = (crc << 8) ^ TABLE[(crc >> 7) ^ b] (15 bits kept). */
static const uint16_t CRC15_TABLE[256] = {
    0x0000u, 0x4599u, 0x4EABu, 0x0B32u, 0x58CFu, 0x1D56u, 0x1664u, 0x53FDu, 0x7407u, 0x319Eu,
    0x3AACu, 0x7F35u, 0x2CC8u, 0x6951u, 0x6263u, 0x27FAu, 0x2D97u, 0x680Eu, 0x633Cu, 0x26A5u,
    0x7558u, 0x30C1u, 0x3BF3u, 0x7E6Au, 0x5990u, 0x1C09u, 0x173Bu, 0x52A2u, 0x015Fu, 0x44C6u,
    0x4FF4u, 0x0A6Du, 0x5B2Eu, 0x1EB7u, 0x1585u, 0x501Cu, 0x03E1u, 0x4678u, 0x4D4Au, 0x08D3u,
    0x2F29u, 0x6AB0u, 0x6182u, 0x241Bu, 0x77E6u, 0x327Fu, 0x394Du, 0x7CD4u, 0x76B9u, 0x3320u,
    0x3812u, 0x7D8Bu, 0x2E76u, 0x6BEFu, 0x60DDu, 0x2544u, 0x02BEu, 0x4727u, 0x4C15u, 0x098Cu,
    0x5A71u, 0x1FE8u, 0x14DAu, 0x5143u, 0x73C5u, 0x365Cu, 0x3D6Eu, 0x78F7u, 0x2B0Au, 0x6E93u,
    0x65A1u, 0x2038u, 0x07C2u, 0x425Bu, 0x4969u, 0x0CF0u, 0x5F0Du, 0x1A94u, 0x11A6u, 0x543Fu,
    0x5E52u, 0x1BCBu, 0x10F9u, 0x5560u, 0x069Du, 0x4304u, 0x4836u, 0x0DAFu, 0x2A55u, 0x6FCCu,
    0x64FEu, 0x2167u, 0x729Au, 0x3703u, 0x3C31u, 0x79A8u, 0x28EBu, 0x6D72u, 0x6640u, 0x23D9u,
    0x7024u, 0x35BDu, 0x3E8Fu, 0x7B16u, 0x5CECu, 0x1975u, 0x1247u, 0x57DEu, 0x0423u, 0x41BAu,
    0x4A88u, 0x0F11u, 0x057Cu, 0x40E5u, 0x4BD7u, 0x0E4Eu, 0x5DB3u, 0x182Au, 0x1318u, 0x5681u,
    0x717Bu, 0x34E2u, 0x3FD0u, 0x7A49u, 0x29B4u, 0x6C2Du, 0x671Fu, 0x2286u, 0x2213u, 0x678Au,
    0x6CB8u, 0x2921u, 0x7ADCu, 0x3F45u, 0x3477u, 0x71EEu, 0x5614u, 0x138Du, 0x18BFu, 0x5D26u,
    0x0EDBu, 0x4B42u, 0x4070u, 0x05E9u, 0x0F84u, 0x4A1Du, 0x412Fu, 0x04B6u, 0x574Bu, 0x12D2u,
    0x19E0u, 0x5C79u, 0x7B83u, 0x3E1Au, 0x3528u, 0x70B1u, 0x234Cu, 0x66D5u, 0x6DE7u, 0x287Eu,
    0x793Du, 0x3CA4u, 0x3796u, 0x720Fu, 0x21F2u, 0x646Bu, 0x6F59u, 0x2AC0u, 0x0D3Au, 0x48A3u,
    0x4391u, 0x0608u, 0x55F5u, 0x106Cu, 0x1B5Eu, 0x5EC7u, 0x54AAu, 0x1133u, 0x1A01u, 0x5F98u,
    0x0C65u, 0x49FCu, 0x42CEu, 0x0757u, 0x20ADu, 0x6534u, 0x6E06u, 0x2B9Fu, 0x7862u, 0x3DFBu,
    0x36C9u, 0x7350u, 0x51D6u, 0x144Fu, 0x1F7Du, 0x5AE4u, 0x0919u, 0x4C80u, 0x47B2u, 0x022Bu,
    0x25D1u, 0x6048u, 0x6B7Au, 0x2EE3u, 0x7D1Eu, 0x3887u, 0x33B5u, 0x762Cu, 0x7C41u, 0x39D8u,
    0x32EAu, 0x7773u, 0x248Eu, 0x6117u, 0x6A25u, 0x2FBCu, 0x0846u, 0x4DDFu, 0x46EDu, 0x0374u,
    0x5089u, 0x1510u, 0x1E22u, 0x5BBBu, 0x0AF8u, 0x4F61u, 0x4453u, 0x01CAu, 0x5237u, 0x17AEu,
    0x1C9Cu, 0x5905u, 0x7EFFu, 0x3B66u, 0x3054u, 0x75CDu, 0x2630u, 0x63A9u, 0x689Bu, 0x2D02u,
    0x276Fu, 0x62F6u, 0x69C4u, 0x2C5Du, 0x7FA0u, 0x3A39u, 0x310Bu, 0x7492u, 0x5368u, 0x16F1u,
    0x1DC3u, 0x585Au, 0x0BA7u, 0x4E3Eu, 0x450Cu, 0x0095u,
};

static uint32_t crc15_byte(uint32_t crc, uint32_t byte)
{
    uint32_t idx = ((crc >> 7) ^ byte) & 0xFFu;
    return ((crc << 8) ^ (uint32_t)CRC15_TABLE[idx]) & 0x7FFFu;
}

/* Stuff-bit counter: after five equal bits the transmitter inserts a complementary bit, which
 * itself starts the next run. */
typedef struct
{
    uint32_t last; /* value of the current run (2: none yet) */
    uint32_t run;  /* its length */
    uint32_t stuff;
} stuffer_t;

/* The @p nbits low bits of @p bits, MSB first, through the stuff-bit counter. */
static void stuff_bits(stuffer_t *s, uint32_t bits, uint32_t nbits)
{
    uint32_t last = s->last;
    uint32_t run = s->run;
    uint32_t stuff = s->stuff;
    for (uint32_t i = nbits; i > 0u; i--)
    {
        uint32_t bit = (bits >> (i - 1u)) & 1u;
        if (bit != last)
        {
            last = bit;
            run = 1u;
        }
        else if (run == 4u)
        {
            stuff++; /* the fifth equal bit: the stuff bit (the complement) starts the next run */
            last = bit ^ 1u;
            run = 1u;
        }
        else
        {
            run++;
        }
    }
    s->last = last;
    s->run = run;
    s->stuff = stuff;
}

uint32_t bench_frame_bits(uint32_t frame_id, const uint8_t *data, uint32_t length)
{
    if ((frame_id > 0x7FFu) || (length > 8u))
    {
        return 0u;
    }
    /* SOF (0), 11-bit id, RTR (0), IDE (0), r0 (0), 4-bit DLC: 19 bits, then the data, MSB first.
     * Leading zeros do not change a zero-initialised CRC: the 19 bits are taken as 3 bytes. */
    uint32_t head = (frame_id << 7) | length;
    stuffer_t s = {2u, 0u, 0u};
    uint32_t crc = crc15_byte(0u, head >> 16);
    crc = crc15_byte(crc, (head >> 8) & 0xFFu);
    crc = crc15_byte(crc, head & 0xFFu);
    stuff_bits(&s, head, 19u);
    for (uint32_t b = 0u; b < length; b++)
    {
        uint32_t byte = (uint32_t)data[b];
        crc = crc15_byte(crc, byte);
        stuff_bits(&s, byte, 8u);
    }
    stuff_bits(&s, crc, 15u);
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
