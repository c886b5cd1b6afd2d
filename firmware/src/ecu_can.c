/*
 * ecu_can.c - the ECU's CAN handling (PlantSensors reception, ValveCommand / EcuStatus packing).
 * See ecu_can.h for the rules, units and raw scalings.
 */
#include "ecu_can.h"

#include <stddef.h>

#include "aseha.h"
#include "aseha_e2e.h"

/* An age of 2^31 us or more is read as "ahead of now" (see ecu_can_sensors()). */
#define AGE_AHEAD_LIMIT_US (0x80000000u)

/* ---------------------------------------------------------------------------- helpers */

static void sat_inc16(uint16_t *count)
{
    if (*count < UINT16_MAX)
    {
        *count = (uint16_t)(*count + 1u);
    }
}

static void sat_add16(uint16_t *count, uint8_t n)
{
    const uint32_t sum = (uint32_t)*count + (uint32_t)n;
    *count = (sum > (uint32_t)UINT16_MAX) ? (uint16_t)UINT16_MAX : (uint16_t)sum;
}

static uint8_t sat_fault_count(uint32_t count)
{
    return (count > (uint32_t)ECU_CAN_FAULT_COUNT_MAX) ? ECU_CAN_FAULT_COUNT_MAX : (uint8_t)count;
}

static int32_t sat_i32(int32_t value, int32_t lo, int32_t hi)
{
    int32_t out = value;
    if (out < lo)
    {
        out = lo;
    }
    else if (out > hi)
    {
        out = hi;
    }
    else
    {
        /* in range */
    }
    return out;
}

static uint8_t sat_mode(uint8_t mode)
{
    return (mode > ECU_CAN_MODE_RAW_MAX) ? ECU_CAN_MODE_RAW_MAX : mode;
}

/* now_us - rx_time_us modulo 2^32; a sample ahead of now (difference >= 2^31) has age 0. */
static uint32_t age_us_of(uint32_t now_us, uint32_t rx_time_us)
{
    const uint32_t diff = (uint32_t)(now_us - rx_time_us);
    return (diff >= AGE_AHEAD_LIMIT_US) ? 0u : diff;
}

static uint8_t is_stale(const ecu_can_t *ecu, uint32_t now_us)
{
    uint8_t stale = 1u;
    if ((ecu->mailbox.valid != 0u) && (ecu->stale_latched == 0u))
    {
        stale = (age_us_of(now_us, ecu->mailbox.rx_time_us) > ecu->cfg.stale_timeout_us) ? 1u : 0u;
    }
    return stale;
}

static int config_is_valid(const ecu_can_config_t *cfg)
{
    int valid = 1;
    if ((cfg->x_l_abs_max_raw < 0) || (cfg->x_l_abs_max_raw > ECU_CAN_X_L_ABS_RAW_LIMIT))
    {
        valid = 0;
    }
    if (cfg->p_min_raw > cfg->p_max_raw)
    {
        valid = 0;
    }
    return valid;
}

static int sample_is_plausible(const ecu_can_config_t *cfg, const struct aseha_plant_sensors_t *s)
{
    int ok = 1;
    if ((s->x_l < -cfg->x_l_abs_max_raw) || (s->x_l > cfg->x_l_abs_max_raw))
    {
        ok = 0;
    }
    if ((s->p_p < cfg->p_min_raw) || (s->p_p > cfg->p_max_raw))
    {
        ok = 0;
    }
    if ((s->p_r < cfg->p_min_raw) || (s->p_r > cfg->p_max_raw))
    {
        ok = 0;
    }
    return ok;
}

/* ---------------------------------------------------------------------------- init / reset */

/* Public functions are not called from here (MISRA C:2012 rule 8.7 as cppcheck sees it): init,
 * reset and default_config share these static helpers. */
static void default_config(ecu_can_config_t *cfg)
{
    static const ecu_can_config_t DEFAULT_CONFIG = ECU_CAN_CONFIG_DEFAULT;
    *cfg = DEFAULT_CONFIG;
}

static void reset_state(ecu_can_t *ecu)
{
    static const ecu_can_mailbox_t EMPTY_MAILBOX = {0,  0u, 0u, 0u, 0u,
                                                    0u, 0u, 0u, 0u, ECU_CAN_CMD_AGE_UNKNOWN};
    static const ecu_can_counters_t ZERO_COUNTERS = {0u, 0u, 0u, 0u, 0u, 0u, 0u, 0u};

    e2e_p02_rx_init(&ecu->rx_e2e);
    e2e_p02_tx_init(&ecu->tx_valve);
    e2e_p02_tx_init(&ecu->tx_status1);
    e2e_p02_tx_init(&ecu->tx_status2);
    ecu->mailbox = EMPTY_MAILBOX;
    ecu->cnt = ZERO_COUNTERS;
    ecu->stale_latched = 0u;
    ecu->release_counter = 0u;
}

void ecu_can_default_config(ecu_can_config_t *cfg)
{
    if (cfg != NULL)
    {
        default_config(cfg);
    }
}

int ecu_can_init(ecu_can_t *ecu, const ecu_can_config_t *cfg)
{
    ecu_can_config_t use;
    int result = -1;

    if (cfg != NULL)
    {
        use = *cfg;
    }
    else
    {
        default_config(&use);
    }
    if ((ecu != NULL) && (config_is_valid(&use) != 0))
    {
        ecu->cfg = use;
        reset_state(ecu);
        result = 0;
    }
    return result;
}

void ecu_can_reset(ecu_can_t *ecu)
{
    if (ecu != NULL)
    {
        reset_state(ecu);
    }
}

/* ---------------------------------------------------------------------------- reception */

static ecu_can_rx_status_t rx_plant_sensors(ecu_can_t *ecu, const uint8_t *data, uint32_t now_us)
{
    static const e2e_p02_config_t PLANT_SENSORS_E2E = ASEHA_PLANT_SENSORS_E2E_P02_CONFIG;
    ecu_can_rx_status_t status;
    const e2e_p02_status_t e2e = e2e_p02_check(&PLANT_SENSORS_E2E, &ecu->rx_e2e, data);

    if (e2e == E2E_P02_ERROR)
    {
        sat_inc16(&ecu->cnt.crc_error);
        status = ECU_CAN_CRC_ERROR;
    }
    else if (e2e == E2E_P02_REPEATED)
    {
        sat_inc16(&ecu->cnt.repeated);
        status = ECU_CAN_REPEATED;
    }
    else if (e2e == E2E_P02_WRONG_SEQUENCE)
    {
        sat_inc16(&ecu->cnt.wrong_sequence);
        status = ECU_CAN_WRONG_SEQUENCE;
    }
    else
    {
        /* E2E_P02_OK, E2E_P02_INITIAL, E2E_P02_OK_SOME_LOST: the frame is in sequence. */
        struct aseha_plant_sensors_t s;
        sat_add16(&ecu->cnt.lost, ecu->rx_e2e.lost_data);
        if (aseha_plant_sensors_unpack(&s, data, (size_t)ASEHA_PLANT_SENSORS_LENGTH) != 0)
        {
            sat_inc16(&ecu->cnt.wrong_dlc); /* unreachable: the length is checked before */
            status = ECU_CAN_WRONG_DLC;
        }
        else if (sample_is_plausible(&ecu->cfg, &s) == 0)
        {
            sat_inc16(&ecu->cnt.range);
            status = ECU_CAN_RANGE;
        }
        else
        {
            ecu->mailbox.x_l_raw = s.x_l;
            ecu->mailbox.p_p_raw = s.p_p;
            ecu->mailbox.p_r_raw = s.p_r;
            ecu->mailbox.rx_time_us = now_us;
            ecu->mailbox.seq = (uint32_t)(ecu->mailbox.seq + 1u);
            ecu->mailbox.counter = s.counter;
            ecu->mailbox.lost = ecu->rx_e2e.lost_data;
            ecu->mailbox.valid = 1u;
            ecu->mailbox.cmd_counter = s.cmd_counter;
            ecu->mailbox.cmd_age_raw = s.cmd_age;
            ecu->stale_latched = 0u;
            status = ECU_CAN_ACCEPTED;
        }
    }
    return status;
}

ecu_can_rx_status_t ecu_can_rx(ecu_can_t *ecu, uint32_t id, uint8_t dlc, const uint8_t data[8],
                               uint32_t now_us)
{
    ecu_can_rx_status_t status;

    if ((ecu == NULL) || (id != ASEHA_PLANT_SENSORS_FRAME_ID))
    {
        if (ecu != NULL)
        {
            sat_inc16(&ecu->cnt.unknown_id);
        }
        status = ECU_CAN_UNKNOWN_ID;
    }
    else if ((dlc != ASEHA_PLANT_SENSORS_LENGTH) || (data == NULL))
    {
        sat_inc16(&ecu->cnt.wrong_dlc);
        status = ECU_CAN_WRONG_DLC;
    }
    else
    {
        status = rx_plant_sensors(ecu, data, now_us);
    }
    return status;
}

/* ---------------------------------------------------------------------------- staleness */

void ecu_can_sensors(const ecu_can_t *ecu, uint32_t now_us, ecu_can_sensors_t *out)
{
    if ((ecu != NULL) && (out != NULL))
    {
        const ecu_can_mailbox_t *mb = &ecu->mailbox;
        out->x_l_raw = mb->x_l_raw;
        out->p_p_raw = mb->p_p_raw;
        out->p_r_raw = mb->p_r_raw;
        out->rx_time_us = mb->rx_time_us;
        out->age_us = (mb->valid != 0u) ? age_us_of(now_us, mb->rx_time_us) : UINT32_MAX;
        out->seq = mb->seq;
        out->counter = mb->counter;
        out->lost = mb->lost;
        out->cmd_counter = mb->cmd_counter;
        out->cmd_age_raw = (mb->valid != 0u) ? mb->cmd_age_raw : ECU_CAN_CMD_AGE_UNKNOWN;
        out->valid = mb->valid;
        out->stale = is_stale(ecu, now_us);
    }
}

void ecu_can_note_release(ecu_can_t *ecu, uint32_t now_us)
{
    if (ecu != NULL)
    {
        if ((ecu->mailbox.valid != 0u) && (is_stale(ecu, now_us) != 0u))
        {
            sat_inc16(&ecu->cnt.stale);
            ecu->stale_latched = 1u;
        }
        ecu->release_counter = ecu->mailbox.counter;
    }
}

/* ---------------------------------------------------------------------------- transmission */

uint8_t ecu_can_pack_valve_command(ecu_can_t *ecu, int32_t u_nA, uint8_t mode, uint8_t out[8])
{
    static const e2e_p02_config_t VALVE_COMMAND_E2E = ASEHA_VALVE_COMMAND_E2E_P02_CONFIG;
    uint8_t dlc = 0u;

    if ((ecu != NULL) && (out != NULL))
    {
        struct aseha_valve_command_t msg;
        (void)aseha_valve_command_init(&msg);
        msg.sensor_counter = ecu->release_counter;
        msg.u = u_nA; /* int32 = the field's range: nothing to saturate */
        msg.mode = sat_mode(mode);
        if (aseha_valve_command_pack(out, &msg, (size_t)ASEHA_VALVE_COMMAND_LENGTH)
            == (int)ASEHA_VALVE_COMMAND_LENGTH)
        {
            e2e_p02_protect(&VALVE_COMMAND_E2E, &ecu->tx_valve, out);
            dlc = (uint8_t)ASEHA_VALVE_COMMAND_LENGTH;
        }
    }
    return dlc;
}

uint8_t ecu_can_pack_status1(ecu_can_t *ecu, uint8_t mode, int32_t xi1_raw, int32_t z4_raw,
                             uint8_t out[8])
{
    static const e2e_p02_config_t ECU_STATUS1_E2E = ASEHA_ECU_STATUS1_E2E_P02_CONFIG;
    uint8_t dlc = 0u;

    if ((ecu != NULL) && (out != NULL))
    {
        struct aseha_ecu_status1_t msg;
        (void)aseha_ecu_status1_init(&msg);
        msg.mode = sat_mode(mode);
        msg.xi1 = sat_i32(xi1_raw, ECU_CAN_XI1_RAW_MIN, ECU_CAN_XI1_RAW_MAX);
        msg.z4 = sat_i32(z4_raw, ECU_CAN_Z4_RAW_MIN, ECU_CAN_Z4_RAW_MAX);
        if (aseha_ecu_status1_pack(out, &msg, (size_t)ASEHA_ECU_STATUS1_LENGTH)
            == (int)ASEHA_ECU_STATUS1_LENGTH)
        {
            e2e_p02_protect(&ECU_STATUS1_E2E, &ecu->tx_status1, out);
            dlc = (uint8_t)ASEHA_ECU_STATUS1_LENGTH;
        }
    }
    return dlc;
}

uint8_t ecu_can_pack_status2(ecu_can_t *ecu, int32_t w_opt_raw, int32_t k_raw, uint8_t out[8])
{
    static const e2e_p02_config_t ECU_STATUS2_E2E = ASEHA_ECU_STATUS2_E2E_P02_CONFIG;
    uint8_t dlc = 0u;

    if ((ecu != NULL) && (out != NULL))
    {
        struct aseha_ecu_status2_t msg;
        const ecu_can_counters_t *c = &ecu->cnt;
        (void)aseha_ecu_status2_init(&msg);
        msg.w_opt = (uint16_t)sat_i32(w_opt_raw, 0, ECU_CAN_W_OPT_RAW_MAX);
        msg.k = (uint32_t)sat_i32(k_raw, 0, ECU_CAN_K_RAW_MAX);
        msg.rx_crc_errors = sat_fault_count(c->crc_error);
        msg.rx_counter_errors = sat_fault_count((uint32_t)c->repeated
                                                + (uint32_t)c->wrong_sequence);
        msg.rx_dlc_errors = sat_fault_count(c->wrong_dlc);
        msg.rx_stale = sat_fault_count(c->stale);
        msg.rx_range = sat_fault_count(c->range);
        if (aseha_ecu_status2_pack(out, &msg, (size_t)ASEHA_ECU_STATUS2_LENGTH)
            == (int)ASEHA_ECU_STATUS2_LENGTH)
        {
            e2e_p02_protect(&ECU_STATUS2_E2E, &ecu->tx_status2, out);
            dlc = (uint8_t)ASEHA_ECU_STATUS2_LENGTH;
        }
    }
    return dlc;
}

void ecu_can_set_sensor_counter(ecu_can_t *ecu, uint8_t counter)
{
    if (ecu != NULL)
    {
        ecu->release_counter = (uint8_t)(counter & 0x0Fu);
    }
}

uint32_t ecu_can_cmd_age_us(uint8_t raw)
{
    uint32_t age_us = UINT32_MAX;
    if (raw < ECU_CAN_CMD_AGE_UNKNOWN)
    {
        age_us = (uint32_t)raw * ECU_CAN_CMD_AGE_LSB_US;
    }
    return age_us;
}
