/*
 * ecu_can.h - the ECU's CAN handling: PlantSensors reception (E2E check, plausibility,
 * mailbox, staleness, fault counters) and ValveCommand / EcuStatus1 / EcuStatus2 packing.
 *
 * Schema: dbc/aseha.dbc (layouts and resolutions: dbc/README.md). Pack/unpack of the frames is
 * the generated code of firmware/generated/aseha.{c,h}; the E2E parameters (Data ID lists, max
 * delta counter) are those of firmware/generated/aseha_e2e.h (single source, nothing repeated
 * here); E2E Profile 2 itself is firmware/src/e2e_p02.{h,c}.
 *
 * All values are the DBC's RAW integers; physical = raw * q:
 *   PlantSensors (0x110, PLANT -> ECU, 1 kHz)
 *     x_L   int20   q = 0.2 um = 2e-7 m     raw -524288 .. 524287   (+-0.1048576 m)
 *     P_p   uint12  q = 6.4 kPa (absolute)  raw 0 .. 4095           (0 .. 26.208 MPa)
 *     P_r   uint12  q = 6.4 kPa (absolute)  raw 0 .. 4095           (0 .. 26.208 MPa)
 *     CmdCounter uint4: SensorCounter of the ValveCommand in effect at the sampling instant
 *     CmdAge     uint4  q = 128 us: how long it had been in effect, rounded; 15 = unknown
 *           (1856 us or more, or no command yet)
 *   ValveCommand (0x100, ECU -> PLANT, 1 kHz)
 *     u     int32   q = 1 nA = 1e-9 A       raw INT32_MIN .. INT32_MAX (+-2.147 A)
 *     mode  uint2   0 INIT, 1 RUN, 2 DEGRADED, 3 FAULT
 *     SensorCounter uint4: alive counter of the PlantSensors frame the command was computed
 *           from (0 before the first one)
 *   EcuStatus1 (0x300, 100 Hz)
 *     mode  uint2   as above
 *     xi1   int24   q = 20 nm = 2e-8 m      raw -8388608 .. 8388607  (+-0.16777 m)
 *     z4    int20   q = 0.004 m/s^3         raw -524288 .. 524287    (+-2097.15 m/s^3)
 *   EcuStatus2 (0x301, 100 Hz)
 *     w_opt uint12  q = 1/16 rad/s          raw 0 .. 4095            (0 .. 255.94 rad/s)
 *     k     uint20  q = 0.2 um = 2e-7 m     raw 0 .. 1048575         (0 .. 0.2097 m)
 *     rx_crc_errors, rx_counter_errors, rx_dlc_errors, rx_stale, rx_range: uint4, counts
 *           saturating at 15 (from the uint16 counters below, themselves saturating at 65535)
 * Time: now_us / rx_time_us are a free-running uint32 count of microseconds that wraps
 * (every 2^32 us = 71.6 min); differences are taken modulo 2^32 (see ecu_can_sensors()).
 *
 * Reception (ecu_can_rx), in this order; the first failing check decides the status:
 *   1. id != 0x110 (any other id, including the ECU's own frames)   -> ECU_CAN_UNKNOWN_ID
 *   2. dlc != 8 (or data == NULL)                                    -> ECU_CAN_WRONG_DLC
 *   3. E2E Profile 2 check (e2e_p02_check, state in ecu->rx_e2e):
 *        CRC wrong                                -> ECU_CAN_CRC_ERROR       (E2E state unchanged)
 *        counter delta 0                          -> ECU_CAN_REPEATED        (E2E state unchanged)
 *        counter delta > E2EMaxDeltaCounter (3)   -> ECU_CAN_WRONG_SEQUENCE  (E2E re-synchronises
 *                                                    on the received counter, as E2EReceiver)
 *        first CRC-valid frame, delta 1..3        -> passed on (E2E state advanced)
 *   4. plausibility of the raw values (configurable, defaults in ECU_CAN_CONFIG_DEFAULT):
 *        |x_L raw| > x_l_abs_max_raw (500000 = 0.1 m, the stroke limit), or
 *        P_p raw or P_r raw outside [p_min_raw, p_max_raw] (default 0 .. 4094: the value
 *        4095 = 26.208 MPa is the sensor's clipping value, the true pressure is unknown)
 *                                                 -> ECU_CAN_RANGE  (the E2E state stays advanced:
 *                                                    the frame was received in sequence, only its
 *                                                    content is refused)
 *   5. otherwise                                  -> ECU_CAN_ACCEPTED: the mailbox takes x_L,
 *                                                    P_p, P_r, the counter, the command echo
 *                                                    (CmdCounter, CmdAge) and rx_time_us = now_us
 * Every rejection increments its own saturating counter and is never applied: the mailbox keeps
 * the previous accepted sample (the only other effect is the E2E state of WRONG_SEQUENCE and
 * RANGE noted above). UNKNOWN_ID is counted (cnt.unknown_id) but not exported.
 *
 * Periodic task, once per release (control period); no ecu_can_rx() call between the first two:
 *     ecu_can_note_release(&ecu, now_us);          counts rx_stale, latches SensorCounter
 *     ecu_can_sensors(&ecu, now_us, &sensors);     the sample to compute with
 *     ... compute u ...
 *     ecu_can_pack_valve_command(&ecu, u_nA, mode, frame);   SensorCounter = the latched one
 * Frames received while the task computes may update the mailbox; the ValveCommand still names
 * the sample of its release.
 *
 * C99, fixed-width integers only, no heap, no floating point (the generated *_is_in_phys_range
 * functions are never called), reentrant: all state is in the caller-owned ecu_can_t.
 */
#ifndef ECU_CAN_H
#define ECU_CAN_H

#include <stdint.h>

#include "e2e_p02.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Raw ranges of the DBC signals (= the DBC [min|max] divided by the scale; the C test checks
 * them against the generated aseha_*_is_in_range() functions, the pytest against cantools). */
/* largest |x_L raw| (of -524288; max 524287) */
#define ECU_CAN_X_L_ABS_RAW_LIMIT ((int32_t)524288)
#define ECU_CAN_MODE_RAW_MAX      ((uint8_t)3u)
#define ECU_CAN_XI1_RAW_MIN       ((int32_t)-8388608)
#define ECU_CAN_XI1_RAW_MAX       ((int32_t)8388607)
#define ECU_CAN_Z4_RAW_MIN        ((int32_t)-524288)
#define ECU_CAN_Z4_RAW_MAX        ((int32_t)524287)
#define ECU_CAN_W_OPT_RAW_MAX     ((int32_t)4095)
#define ECU_CAN_K_RAW_MAX         ((int32_t)1048575)
#define ECU_CAN_FAULT_COUNT_MAX   ((uint8_t)15u) /* uint4 fault counters of EcuStatus2 */

/* Defaults of ecu_can_config_t. */
#define ECU_CAN_STALE_TIMEOUT_US_DEFAULT ((uint32_t)3000u) /* 3 periods of PlantSensors (1 ms) */
#define ECU_CAN_X_L_ABS_MAX_RAW_DEFAULT  ((int32_t)500000) /* 0.1 m / 0.2 um: the stroke limit */
#define ECU_CAN_P_MIN_RAW_DEFAULT        ((uint16_t)0u) /* 0 Pa (absolute; the tank is at 0 Pa) */
#define ECU_CAN_P_MAX_RAW_DEFAULT        ((uint16_t)4094u) /* 26.2016 MPa; 4095 = sensor clipped */
#define ECU_CAN_CMD_AGE_UNKNOWN          ((uint8_t)15u)    /* CmdAge raw: age unknown */
#define ECU_CAN_CMD_AGE_LSB_US           ((uint32_t)128u)  /* CmdAge resolution, us */

typedef struct
{
    uint32_t stale_timeout_us; /* sample is stale when its age is > this, us (default 3000) */
    int32_t x_l_abs_max_raw;   /* accepted |x_L| raw, 0.2 um LSB, 0..524288 (default 500000) */
    uint16_t p_min_raw;        /* accepted P_p, P_r raw range, 6.4 kPa LSB, p_min <= p_max */
    uint16_t p_max_raw;        /* (default 0 .. 4094) */
} ecu_can_config_t;

#define ECU_CAN_CONFIG_DEFAULT                                             \
    {                                                                      \
        ECU_CAN_STALE_TIMEOUT_US_DEFAULT, ECU_CAN_X_L_ABS_MAX_RAW_DEFAULT, \
            ECU_CAN_P_MIN_RAW_DEFAULT, ECU_CAN_P_MAX_RAW_DEFAULT           \
    }

typedef enum
{
    ECU_CAN_ACCEPTED = 0,       /* applied to the mailbox */
    ECU_CAN_UNKNOWN_ID = 1,     /* not a frame this ECU receives (only PlantSensors 0x110 is) */
    ECU_CAN_WRONG_DLC = 2,      /* PlantSensors with a data length other than 8 */
    ECU_CAN_CRC_ERROR = 3,      /* E2E CRC mismatch */
    ECU_CAN_REPEATED = 4,       /* alive counter not advanced (frozen sender / duplicate) */
    ECU_CAN_WRONG_SEQUENCE = 5, /* alive counter jumped by more than E2EMaxDeltaCounter */
    ECU_CAN_RANGE = 6           /* E2E-valid, but a raw value is implausible (see above) */
} ecu_can_rx_status_t;

/* Per-reason counters since init/reset, each saturating at 65535. */
typedef struct
{
    uint16_t unknown_id; /* frames with an id other than 0x110 (not exported) */
    uint16_t wrong_dlc;  /* -> EcuStatus2.rx_dlc_errors */
    uint16_t crc_error;  /* -> EcuStatus2.rx_crc_errors */
    uint16_t repeated;   /* repeated + wrong_sequence -> EcuStatus2.rx_counter_errors */
    uint16_t wrong_sequence;
    uint16_t range; /* -> EcuStatus2.rx_range */
    uint16_t stale; /* releases that found the sample stale -> EcuStatus2.rx_stale */
    uint16_t lost;  /* frames lost before accepted ones (sum of delta - 1 of the E2E
                       OK_SOME_LOST frames, range-refused ones included; not exported) */
} ecu_can_counters_t;

/* The latest accepted PlantSensors sample. */
typedef struct
{
    int32_t x_l_raw;     /* x_L, 0.2 um LSB (int20 range) */
    uint16_t p_p_raw;    /* P_p, 6.4 kPa LSB, absolute */
    uint16_t p_r_raw;    /* P_r, 6.4 kPa LSB, absolute */
    uint32_t rx_time_us; /* now_us of its ecu_can_rx() call */
    uint32_t seq;        /* number of samples accepted since init/reset (wraps); 0 = none yet */
    uint8_t counter;     /* its E2E alive counter, 0..15 */
    uint8_t lost;        /* frames lost just before it (E2E lost_data, 0..2) */
    uint8_t valid;       /* 1 once a sample has been accepted */
    uint8_t cmd_counter; /* its CmdCounter: SensorCounter of the command in effect, 0..15 */
    uint8_t cmd_age_raw; /* its CmdAge, 128 us LSB, 0..14; 15 = unknown */
} ecu_can_mailbox_t;

/* What the periodic task computes with: the mailbox plus its age. */
typedef struct
{
    int32_t x_l_raw;     /* 0.2 um LSB */
    uint16_t p_p_raw;    /* 6.4 kPa LSB */
    uint16_t p_r_raw;    /* 6.4 kPa LSB */
    uint32_t rx_time_us; /* arrival of the sample, us */
    uint32_t age_us;     /* now_us - rx_time_us (0 if rx_time_us is ahead of now_us by less
                            than 2^31 us); UINT32_MAX when there is no sample */
    uint32_t seq;        /* as ecu_can_mailbox_t.seq: a change means a new sample */
    uint8_t counter;     /* E2E alive counter of the sample, 0..15 (0 when none) */
    uint8_t lost;        /* frames lost just before the sample */
    uint8_t valid;       /* 1 once a sample has been accepted (else the values are 0) */
    uint8_t stale;       /* 1 when there is no sample, or age_us > stale_timeout_us, or a release
                            found it stale and no sample was accepted since */
    uint8_t cmd_counter; /* as ecu_can_mailbox_t.cmd_counter (0 when none) */
    uint8_t cmd_age_raw; /* as ecu_can_mailbox_t.cmd_age_raw (15 when none) */
} ecu_can_sensors_t;

/* Caller-owned state; fields are public for inspection, change them only through the API. */
typedef struct
{
    ecu_can_config_t cfg;
    e2e_p02_rx_t rx_e2e;   /* PlantSensors receive-side E2E state */
    e2e_p02_tx_t tx_valve; /* alive counters of the transmitted messages */
    e2e_p02_tx_t tx_status1;
    e2e_p02_tx_t tx_status2;
    ecu_can_mailbox_t mailbox;
    ecu_can_counters_t cnt;
    uint8_t stale_latched;   /* a release found the sample stale; cleared by the next sample */
    uint8_t release_counter; /* sample counter latched by the last ecu_can_note_release() */
} ecu_can_t;

/**
 * @brief  The age a PlantSensors CmdAge raw value stands for.
 * @param[in] raw  CmdAge, 128 us LSB (ecu_can_sensors_t.cmd_age_raw).
 * @return the age in us (raw * 128), or UINT32_MAX for ECU_CAN_CMD_AGE_UNKNOWN (and above).
 * Scaling and overflow behaviour: at most 14 * 128 = 1792 us; no overflow.
 */
uint32_t ecu_can_cmd_age_us(uint8_t raw);

/**
 * @brief  Name the sample slot the next ValveCommand is computed for, when it is not the sample
 *         latched by the last ecu_can_note_release() (a bridged slot whose frame is missing).
 * @param[in,out] ecu      instance; NULL: no effect.
 * @param[in]     counter  the slot's PlantSensors alive counter; only its low 4 bits are used.
 * @return none.
 * Scaling and overflow behaviour: none (a 4-bit field).
 */
void ecu_can_set_sensor_counter(ecu_can_t *ecu, uint8_t counter);

/**
 * @brief  The default configuration (ECU_CAN_CONFIG_DEFAULT).
 * @param[out] cfg  filled with the defaults.
 *
 * <b>Scaling and overflow behaviour:</b> none.
 */
void ecu_can_default_config(ecu_can_config_t *cfg);

/**
 * @brief  Store a configuration and reset.
 * @param[out] ecu  instance (caller-owned).
 * @param[in]  cfg  configuration, copied; NULL: the defaults.
 * @return 0, or -1 (ecu untouched) when ecu is NULL or cfg is invalid (x_l_abs_max_raw
 *         outside 0..524288, or p_min_raw > p_max_raw).
 *
 * <b>Scaling and overflow behaviour:</b> none.
 */
int ecu_can_init(ecu_can_t *ecu, const ecu_can_config_t *cfg);

/**
 * @brief  Back to the state after init, keeping the configuration.
 * @param[in,out] ecu  instance: empty mailbox, counters 0, E2E receiver waiting for its first
 *                     frame, transmit counters 0 (the next frame of each message carries
 *                     alive counter 1).
 *
 * <b>Scaling and overflow behaviour:</b> none.
 */
void ecu_can_reset(ecu_can_t *ecu);

/**
 * @brief  Handle one received frame.
 * @param[in,out] ecu     instance (mailbox, counters and E2E receiver updated).
 * @param[in]     id      11-bit identifier (any flag bits make it unknown).
 * @param[in]     dlc     data length.
 * @param[in]     data    the bytes (read only for id 0x110 with dlc 8; then not NULL).
 * @param[in]     now_us  reception time, us (modulo 2^32).
 * @return what happened to the frame (ecu_can_rx_status_t).
 *
 * <b>Scaling and overflow behaviour:</b> raw values are range-checked against the configuration,
 * never converted; the fault counters saturate at 65535.
 */
ecu_can_rx_status_t ecu_can_rx(ecu_can_t *ecu, uint32_t id, uint8_t dlc, const uint8_t data[8],
                               uint32_t now_us);

/**
 * @brief  The mailbox and its age at now_us.
 * @param[in]  ecu     instance.
 * @param[in]  now_us  current time, us.
 * @param[out] out     sample, age and stale flag.
 *
 * <b>Scaling and overflow behaviour:</b> ages are computed modulo 2^32 us; an age of 2^31 us (35.8
 * min) or more cannot be told from a sample ahead of now_us, but the stale flag stays 1 through it
 * as long as ecu_can_note_release() runs periodically.
 */
void ecu_can_sensors(const ecu_can_t *ecu, uint32_t now_us, ecu_can_sensors_t *out);

/**
 * @brief  Call once per task release.
 * @param[in,out] ecu     instance: when a sample has been accepted before and it is stale at
 *                        now_us (as ecu_can_sensors() says), one cnt.stale is counted and the
 *                        staleness latched until the next accepted sample (releases before
 *                        the first sample are not counted); the sample's counter is latched
 *                        for ecu_can_pack_valve_command().
 * @param[in]     now_us  release time, us.
 *
 * <b>Scaling and overflow behaviour:</b> the counters saturate at 65535.
 */
void ecu_can_note_release(ecu_can_t *ecu, uint32_t now_us);

/**
 * @brief  Pack ValveCommand.
 * @param[in,out] ecu   instance (E2E transmit counter incremented).
 * @param[in]     u_nA  command, 1 nA LSB (the whole int32 range is the field's).
 * @param[in]     mode  ECU mode, saturated to 0..3.
 * @param[out]    out   8 bytes: u, mode, SensorCounter = the counter latched by the last
 *                      ecu_can_note_release() (0 before the first sample), E2E counter, CRC.
 * @return the DLC (8), or 0 (nothing written, no counter used) when ecu or out is NULL.
 *
 * <b>Scaling and overflow behaviour:</b> fields saturate to their DBC ranges, never wrap.
 */
uint8_t ecu_can_pack_valve_command(ecu_can_t *ecu, int32_t u_nA, uint8_t mode, uint8_t out[8]);

/**
 * @brief  Pack EcuStatus1.
 * @param[in,out] ecu      instance (E2E transmit counter incremented).
 * @param[in]     mode     saturated to 0..3.
 * @param[in]     xi1_raw  20 nm LSB, saturated to -8388608..8388607.
 * @param[in]     z4_raw   0.004 m/s^3 LSB, saturated to -524288..524287.
 * @param[out]    out      8 bytes, E2E protected.
 * @return 8, or 0 for a NULL pointer.
 *
 * <b>Scaling and overflow behaviour:</b> fields saturate to their DBC ranges, never wrap.
 */
uint8_t ecu_can_pack_status1(ecu_can_t *ecu, uint8_t mode, int32_t xi1_raw, int32_t z4_raw,
                             uint8_t out[8]);

/**
 * @brief  Pack EcuStatus2.
 * @param[in,out] ecu        instance (E2E transmit counter incremented).
 * @param[in]     w_opt_raw  1/16 rad/s LSB, saturated to 0..4095.
 * @param[in]     k_raw      0.2 um LSB, saturated to 0..1048575.
 * @param[out]    out        8 bytes: also the rx fault counters of ecu->cnt saturated to
 *                           0..15 (rx_counter_errors = repeated + wrong_sequence), E2E.
 * @return 8, or 0 for a NULL pointer.
 *
 * <b>Scaling and overflow behaviour:</b> fields saturate to their DBC ranges, never wrap.
 */
uint8_t ecu_can_pack_status2(ecu_can_t *ecu, int32_t w_opt_raw, int32_t k_raw, uint8_t out[8]);

#ifdef __cplusplus
}
#endif

#endif /* ECU_CAN_H */
