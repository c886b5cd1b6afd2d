/*
 * e2e_p02.c - AUTOSAR E2E Profile 2 (CRC-8H2F + 4-bit alive counter). See e2e_p02.h.
 */
#include "e2e_p02.h"

uint8_t e2e_crc8h2f(const uint8_t *data, size_t length, uint8_t start_value, int is_first_call)
{
    /* CRC-8H2F lookup table: CRC8H2F_TABLE[i] = i shifted through polynomial 0x2F eight times. */
    static const uint8_t CRC8H2F_TABLE[256] = {
        0x00u, 0x2Fu, 0x5Eu, 0x71u, 0xBCu, 0x93u, 0xE2u, 0xCDu, 0x57u, 0x78u, 0x09u, 0x26u, 0xEBu,
        0xC4u, 0xB5u, 0x9Au, 0xAEu, 0x81u, 0xF0u, 0xDFu, 0x12u, 0x3Du, 0x4Cu, 0x63u, 0xF9u, 0xD6u,
        0xA7u, 0x88u, 0x45u, 0x6Au, 0x1Bu, 0x34u, 0x73u, 0x5Cu, 0x2Du, 0x02u, 0xCFu, 0xE0u, 0x91u,
        0xBEu, 0x24u, 0x0Bu, 0x7Au, 0x55u, 0x98u, 0xB7u, 0xC6u, 0xE9u, 0xDDu, 0xF2u, 0x83u, 0xACu,
        0x61u, 0x4Eu, 0x3Fu, 0x10u, 0x8Au, 0xA5u, 0xD4u, 0xFBu, 0x36u, 0x19u, 0x68u, 0x47u, 0xE6u,
        0xC9u, 0xB8u, 0x97u, 0x5Au, 0x75u, 0x04u, 0x2Bu, 0xB1u, 0x9Eu, 0xEFu, 0xC0u, 0x0Du, 0x22u,
        0x53u, 0x7Cu, 0x48u, 0x67u, 0x16u, 0x39u, 0xF4u, 0xDBu, 0xAAu, 0x85u, 0x1Fu, 0x30u, 0x41u,
        0x6Eu, 0xA3u, 0x8Cu, 0xFDu, 0xD2u, 0x95u, 0xBAu, 0xCBu, 0xE4u, 0x29u, 0x06u, 0x77u, 0x58u,
        0xC2u, 0xEDu, 0x9Cu, 0xB3u, 0x7Eu, 0x51u, 0x20u, 0x0Fu, 0x3Bu, 0x14u, 0x65u, 0x4Au, 0x87u,
        0xA8u, 0xD9u, 0xF6u, 0x6Cu, 0x43u, 0x32u, 0x1Du, 0xD0u, 0xFFu, 0x8Eu, 0xA1u, 0xE3u, 0xCCu,
        0xBDu, 0x92u, 0x5Fu, 0x70u, 0x01u, 0x2Eu, 0xB4u, 0x9Bu, 0xEAu, 0xC5u, 0x08u, 0x27u, 0x56u,
        0x79u, 0x4Du, 0x62u, 0x13u, 0x3Cu, 0xF1u, 0xDEu, 0xAFu, 0x80u, 0x1Au, 0x35u, 0x44u, 0x6Bu,
        0xA6u, 0x89u, 0xF8u, 0xD7u, 0x90u, 0xBFu, 0xCEu, 0xE1u, 0x2Cu, 0x03u, 0x72u, 0x5Du, 0xC7u,
        0xE8u, 0x99u, 0xB6u, 0x7Bu, 0x54u, 0x25u, 0x0Au, 0x3Eu, 0x11u, 0x60u, 0x4Fu, 0x82u, 0xADu,
        0xDCu, 0xF3u, 0x69u, 0x46u, 0x37u, 0x18u, 0xD5u, 0xFAu, 0x8Bu, 0xA4u, 0x05u, 0x2Au, 0x5Bu,
        0x74u, 0xB9u, 0x96u, 0xE7u, 0xC8u, 0x52u, 0x7Du, 0x0Cu, 0x23u, 0xEEu, 0xC1u, 0xB0u, 0x9Fu,
        0xABu, 0x84u, 0xF5u, 0xDAu, 0x17u, 0x38u, 0x49u, 0x66u, 0xFCu, 0xD3u, 0xA2u, 0x8Du, 0x40u,
        0x6Fu, 0x1Eu, 0x31u, 0x76u, 0x59u, 0x28u, 0x07u, 0xCAu, 0xE5u, 0x94u, 0xBBu, 0x21u, 0x0Eu,
        0x7Fu, 0x50u, 0x9Du, 0xB2u, 0xC3u, 0xECu, 0xD8u, 0xF7u, 0x86u, 0xA9u, 0x64u, 0x4Bu, 0x3Au,
        0x15u, 0x8Fu, 0xA0u, 0xD1u, 0xFEu, 0x33u, 0x1Cu, 0x6Du, 0x42u};
    uint8_t crc = (is_first_call != 0) ? (uint8_t)0xFFu : (uint8_t)(start_value ^ 0xFFu);
    size_t i;

    for (i = 0u; i < length; i++)
    {
        crc = CRC8H2F_TABLE[(uint8_t)(crc ^ data[i])];
    }
    return (uint8_t)(crc ^ 0xFFu);
}

uint8_t e2e_p02_compute_crc(const e2e_p02_config_t *cfg, const uint8_t *data)
{
    const uint8_t data_id = cfg->data_id_list[data[1] & E2E_P02_COUNTER_MASK];
    uint8_t crc = 0u;

    if (cfg->data_length >= E2E_P02_MIN_DATA_LENGTH)
    {
        crc = e2e_crc8h2f(&data[1], (size_t)cfg->data_length - 1u, 0u, 1);
    }
    return e2e_crc8h2f(&data_id, 1u, crc, 0);
}

void e2e_p02_protect_counter(const e2e_p02_config_t *cfg, uint8_t counter, uint8_t *data)
{
    data[1] = (uint8_t)((data[1] & 0xF0u) | (counter & E2E_P02_COUNTER_MASK));
    data[0] = e2e_p02_compute_crc(cfg, data);
}

void e2e_p02_tx_init(e2e_p02_tx_t *tx)
{
    tx->counter = 0u;
}

void e2e_p02_protect(const e2e_p02_config_t *cfg, e2e_p02_tx_t *tx, uint8_t *data)
{
    /* Same as e2e_p02_protect_counter(cfg, next counter, data), written out so that every
     * public function stays reachable on its own (MISRA C:2012 rule 8.7 as cppcheck sees it). */
    tx->counter = (uint8_t)((tx->counter + 1u) & E2E_P02_COUNTER_MASK);
    data[1] = (uint8_t)((data[1] & 0xF0u) | tx->counter);
    data[0] = e2e_p02_compute_crc(cfg, data);
}

void e2e_p02_rx_init(e2e_p02_rx_t *rx)
{
    rx->last_valid_counter = 0u;
    rx->wait_for_first_data = 1u;
    rx->lost_data = 0u;
    rx->status = (uint8_t)E2E_P02_INITIAL;
}

e2e_p02_status_t e2e_p02_check(const e2e_p02_config_t *cfg, e2e_p02_rx_t *rx, const uint8_t *data)
{
    e2e_p02_status_t status;

    if (data[0] != e2e_p02_compute_crc(cfg, data))
    {
        status = E2E_P02_ERROR;
    }
    else
    {
        const uint8_t counter = (uint8_t)(data[1] & E2E_P02_COUNTER_MASK);
        if (rx->wait_for_first_data != 0u)
        {
            rx->wait_for_first_data = 0u;
            rx->last_valid_counter = counter;
            rx->lost_data = 0u;
            status = E2E_P02_INITIAL;
        }
        else
        {
            const uint8_t delta = (uint8_t)((uint8_t)(counter - rx->last_valid_counter)
                                            & E2E_P02_COUNTER_MASK);
            if (delta == 0u)
            {
                status = E2E_P02_REPEATED;
            }
            else if (delta <= cfg->max_delta_counter)
            {
                rx->last_valid_counter = counter;
                rx->lost_data = (uint8_t)(delta - 1u);
                status = (delta == 1u) ? E2E_P02_OK : E2E_P02_OK_SOME_LOST;
            }
            else
            {
                rx->last_valid_counter = counter; /* re-synchronise on the received counter */
                rx->lost_data = 0u;
                status = E2E_P02_WRONG_SEQUENCE;
            }
        }
    }
    rx->status = (uint8_t)status;
    return status;
}

int e2e_p02_status_accepted(e2e_p02_status_t status)
{
    return ((status == E2E_P02_OK) || (status == E2E_P02_INITIAL)
            || (status == E2E_P02_OK_SOME_LOST))
               ? 1
               : 0;
}
