/*
 * e2e_p02.h - AUTOSAR E2E Profile 2 (E2E_P02) protection of CAN frames.
 *
 * Profile and parameters (AUTOSAR E2E Protocol Specification, profile 2):
 *   - CRC:      CRC-8H2F (AUTOSAR Crc_CalculateCRC8H2F): polynomial 0x2F (x^8+x^5+x^3+x^2+x+1),
 *               initial value 0xFF, final XOR 0xFF, not reflected; check value of "123456789"
 *               is 0xDF. Table-driven (256-byte const table).
 *   - Layout:   byte 0 = CRC, byte 1 bits 0..3 = alive counter (0..15, wraps 15 -> 0),
 *               bytes 1..data_length-1 = protected payload (byte 1 bits 4..7 included).
 *   - CRC input: data[1] .. data[data_length-1], then one Data ID byte,
 *               DataID = data_id_list[counter] (a 16-entry DataIDList per message).
 *               The chained computation CRC(payload) then CRC(DataID, start = previous result)
 *               equals one CRC over the concatenation (as in cantools.autosar.end_to_end).
 *   - Sender:   e2e_p02_protect() increments its counter (mod 16) BEFORE writing it, as
 *               E2E_P02Protect does: the first frame after e2e_p02_tx_init() carries 1.
 *   - Receiver: e2e_p02_check(), with delta = (counter - last_valid_counter) mod 16:
 *                 CRC wrong                  -> E2E_P02_ERROR          (state unchanged)
 *                 first CRC-valid frame      -> E2E_P02_INITIAL        (accept)
 *                 delta == 0                 -> E2E_P02_REPEATED       (reject: frozen/duplicate)
 *                 delta == 1                 -> E2E_P02_OK             (accept)
 *                 2 <= delta <= max_delta    -> E2E_P02_OK_SOME_LOST   (accept, lost = delta-1)
 *                 delta >  max_delta         -> E2E_P02_WRONG_SEQUENCE (reject, re-synchronise:
 *                                               last_valid_counter = counter)
 *               This is E2E_P02Check without the NONEWDATA status (the caller only checks
 *               received frames and tracks staleness itself) and without the SYNC phase.
 *               The Python twin is ecu_emulator.canbus.codec.E2EReceiver; the status values
 *               equal ecu_emulator.canbus.codec.E2EStatus.
 *   - DLC:      the caller checks the received length against data_length before calling.
 *
 * The per-message parameters (DataIDList, data length, max delta counter) come from the DBC
 * attributes of dbc/aseha.dbc; firmware/generated/aseha_e2e.h has them as initialisers, e.g.
 *     static const e2e_p02_config_t cfg = ASEHA_PLANT_SENSORS_E2E_P02_CONFIG;
 *
 * C99, <stdint.h> and <stddef.h> only, no heap, no floating point, reentrant (state is
 * caller-owned).
 */
#ifndef E2E_P02_H
#define E2E_P02_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define E2E_P02_DATA_ID_LIST_LEN (16u)
#define E2E_P02_COUNTER_MASK     (0x0Fu)
#define E2E_P02_MIN_DATA_LENGTH  (2u)

typedef struct
{
    uint8_t data_id_list[E2E_P02_DATA_ID_LIST_LEN]; /* DataIDList, indexed by the counter */
    uint8_t data_length;                            /* protected bytes incl. CRC+counter, >= 2 */
    uint8_t max_delta_counter;                      /* largest accepted counter step, 1..15 */
} e2e_p02_config_t;

typedef enum
{
    E2E_P02_OK = 0,
    E2E_P02_INITIAL = 1,
    E2E_P02_OK_SOME_LOST = 2,
    E2E_P02_REPEATED = 3,
    E2E_P02_WRONG_SEQUENCE = 4,
    E2E_P02_ERROR = 5
} e2e_p02_status_t;

typedef struct
{
    uint8_t counter; /* counter of the last protected frame */
} e2e_p02_tx_t;

typedef struct
{
    uint8_t last_valid_counter;  /* counter of the last accepted frame */
    uint8_t wait_for_first_data; /* 1 until the first CRC-valid frame */
    uint8_t lost_data;           /* frames lost before the last accepted one */
    uint8_t status;              /* last e2e_p02_status_t returned */
} e2e_p02_rx_t;

/* AUTOSAR Crc_CalculateCRC8H2F: is_first_call != 0 starts from 0xFF and ignores start_value;
 * otherwise start_value is the result of the previous call (chained computation). */
uint8_t e2e_crc8h2f(const uint8_t *data, size_t length, uint8_t start_value, int is_first_call);

/* The Profile-2 CRC of a frame (byte 0 ignored; the counter is read from byte 1). */
uint8_t e2e_p02_compute_crc(const e2e_p02_config_t *cfg, const uint8_t *data);

/* Write counter (low nibble of byte 1; the high nibble is kept) and the CRC (byte 0). */
void e2e_p02_protect_counter(const e2e_p02_config_t *cfg, uint8_t counter, uint8_t *data);

void e2e_p02_tx_init(e2e_p02_tx_t *tx);
/* Increment tx->counter (mod 16), then e2e_p02_protect_counter() with it. */
void e2e_p02_protect(const e2e_p02_config_t *cfg, e2e_p02_tx_t *tx, uint8_t *data);

void e2e_p02_rx_init(e2e_p02_rx_t *rx);
e2e_p02_status_t e2e_p02_check(const e2e_p02_config_t *cfg, e2e_p02_rx_t *rx, const uint8_t *data);

/* 1 for OK, INITIAL and OK_SOME_LOST (the data may be used), else 0. */
int e2e_p02_status_accepted(e2e_p02_status_t status);

#ifdef __cplusplus
}
#endif

#endif /* E2E_P02_H */
