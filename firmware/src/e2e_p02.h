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

/**
 * @brief  AUTOSAR Crc_CalculateCRC8H2F (polynomial 0x2F, final XOR 0xFF).
 * @param[in] data           length bytes (may be NULL when length is 0).
 * @param[in] length         number of bytes.
 * @param[in] start_value    result of the previous call (chained computation); ignored when
 *                           is_first_call != 0 (the CRC then starts from 0xFF).
 * @param[in] is_first_call  non-zero for the first call of a chain.
 * @return the CRC.
 *
 * <b>Scaling and overflow behaviour:</b> integer bytes only, no overflow (uint8 arithmetic).
 */
uint8_t e2e_crc8h2f(const uint8_t *data, size_t length, uint8_t start_value, int is_first_call);

/**
 * @brief  The Profile-2 CRC of a frame.
 * @param[in] cfg   profile configuration (data_length >= 2, DataIDList).
 * @param[in] data  cfg->data_length bytes; byte 0 (the CRC) is ignored, the counter is the
 *                  low nibble of byte 1.
 * @return CRC8H2F over bytes 1..data_length-1 and DataIDList[counter].
 *
 * <b>Scaling and overflow behaviour:</b> none (byte arithmetic).
 */
uint8_t e2e_p02_compute_crc(const e2e_p02_config_t *cfg, const uint8_t *data);

/**
 * @brief  Write an alive counter and the CRC into a frame.
 * @param[in]     cfg      profile configuration.
 * @param[in]     counter  alive counter; only its low nibble is used.
 * @param[in,out] data     frame: low nibble of byte 1 = counter (high nibble kept), byte 0
 *                         = e2e_p02_compute_crc().
 *
 * <b>Scaling and overflow behaviour:</b> none (byte arithmetic).
 */
void e2e_p02_protect_counter(const e2e_p02_config_t *cfg, uint8_t counter, uint8_t *data);

/**
 * @brief  Transmitter state before the first frame (counter 0: the first frame carries 1).
 * @param[out] tx  sender state.
 *
 * <b>Scaling and overflow behaviour:</b> none.
 */
void e2e_p02_tx_init(e2e_p02_tx_t *tx);

/**
 * @brief  Protect the next frame: tx->counter + 1 (mod 16), then e2e_p02_protect_counter().
 * @param[in]     cfg   profile configuration.
 * @param[in,out] tx    sender state (counter incremented).
 * @param[in,out] data  frame to protect (bytes 0 and 1 written).
 *
 * <b>Scaling and overflow behaviour:</b> the counter wraps modulo 16 by definition of the profile.
 */
void e2e_p02_protect(const e2e_p02_config_t *cfg, e2e_p02_tx_t *tx, uint8_t *data);

/**
 * @brief  Receiver state before the first frame (waits for a CRC-valid frame).
 * @param[out] rx  receiver state.
 *
 * <b>Scaling and overflow behaviour:</b> none.
 */
void e2e_p02_rx_init(e2e_p02_rx_t *rx);

/**
 * @brief  Check a received frame (AUTOSAR E2E Profile 2 state machine).
 * @param[in]     cfg   profile configuration (max_delta_counter 1..15).
 * @param[in,out] rx    receiver state (updated for every status but ERROR).
 * @param[in]     data  cfg->data_length bytes of the frame.
 * @return OK, INITIAL, OK_SOME_LOST (accepted), REPEATED, WRONG_SEQUENCE or ERROR (CRC).
 *
 * <b>Scaling and overflow behaviour:</b> counter differences are taken modulo 16.
 */
e2e_p02_status_t e2e_p02_check(const e2e_p02_config_t *cfg, e2e_p02_rx_t *rx, const uint8_t *data);

/**
 * @brief  Whether the data of a frame with this status may be used.
 * @param[in] status  a result of e2e_p02_check().
 * @return 1 for OK, INITIAL and OK_SOME_LOST, else 0.
 *
 * <b>Scaling and overflow behaviour:</b> none.
 */
int e2e_p02_status_accepted(e2e_p02_status_t status);

#ifdef __cplusplus
}
#endif

#endif /* E2E_P02_H */
