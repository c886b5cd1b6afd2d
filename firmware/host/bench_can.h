/**
 * @file bench_can.h
 *
 * @brief Host-only helpers of the virtual bench (not firmware: built into the host library
 *        build/host/libaseha_fw.so only, never for the Cortex-M4): the exact length of a CAN
 *        frame on the wire, and the plant's side of the DBC codec (PlantSensors out,
 *        ValveCommand in) on the generated codec (generated/aseha.c) and E2E profile 2
 *        (src/e2e_p02.c). The Python reference of each is ecu_emulator/canbus/codec.py
 *        (frame_bits, encode_plant_sensors, decode); tests/test_plant_codec.py shows them equal.
 */

#ifndef BENCH_CAN_H
#define BENCH_CAN_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define BENCH_VALVE_OK        (0)
#define BENCH_VALVE_WRONG_DLC (1)
#define BENCH_VALVE_CRC_ERROR (2)

/**
 * @brief  Bits a classic CAN data frame with an 11-bit identifier occupies the bus for: SOF to
 *         the end of the CRC with its real stuff bits (CRC-15 computed), CRC delimiter, ACK
 *         slot and delimiter, EOF (7) and interframe space (3): 47 + 8 n + stuff bits.
 * @param[in] frame_id  identifier, 0..0x7FF.
 * @param[in] data      payload (length bytes).
 * @param[in] length    0..8.
 * @return bits on the wire, or 0 for an identifier or length outside those ranges.
 */
uint32_t bench_frame_bits(uint32_t frame_id, const uint8_t *data, uint32_t length);

/**
 * @brief  One PlantSensors frame from raw signal values (already scaled, rounded and clamped
 *         to the DBC ranges by the caller), E2E-protected with alive counter @p counter.
 * @param[out] out  8 bytes.
 */
void bench_plant_sensors_encode(int32_t x_l, uint16_t p_p, uint16_t p_r, uint8_t cmd_counter,
                                uint8_t cmd_age, uint8_t counter, uint8_t *out);

/** cantools' physical -> raw conversion of one signal, saturated (encode with saturate=True). */
typedef struct
{
    double minimum; /* the DBC's range, physical units */
    double maximum;
    double scale; /* physical = raw * scale + offset */
    double offset;
} bench_scaling_t;

/**
 * @brief  One PlantSensors frame from physical values, as cantools encodes it with saturation:
 *         each value clamped to its DBC range, then raw = round((v - offset) / scale), ties to
 *         even (nearbyint in the default rounding mode: Python's round of the same double);
 *         then bench_plant_sensors_encode.
 * @param[in]  sc          scalings of x_L, P_p, P_r and CmdCounter, in that order (4).
 * @param[in]  x_l         m; p_p, p_r in Pa; cmd_counter as a number (0..15).
 * @param[in]  cmd_age     raw CmdAge (0..15); counter: the alive counter (0..15).
 * @param[out] out         8 bytes (untouched on error).
 * @return 0, or -1 when a value is NaN (the caller's reference names it).
 * Scaling and overflow behaviour: the clamp keeps every raw value inside the DBC range, which
 * the signals' C types hold; binary64 throughout, no fused multiply-add.
 */
int32_t bench_plant_sensors_encode_si(const bench_scaling_t *sc, double x_l, double p_p, double p_r,
                                      double cmd_counter, uint8_t cmd_age, uint8_t counter,
                                      uint8_t *out);

/**
 * @brief  Check (DLC 8, E2E CRC) and unpack one ValveCommand frame; the alive-counter sequence
 *         is the caller's. Outputs are written only for BENCH_VALVE_OK, except @p counter, which
 *         is written whenever the DLC is right.
 * @return BENCH_VALVE_OK, BENCH_VALVE_WRONG_DLC or BENCH_VALVE_CRC_ERROR.
 */
int32_t bench_valve_command_decode(const uint8_t *data, uint32_t length, int32_t *u, uint8_t *mode,
                                   uint8_t *sensor_counter, uint8_t *counter);

#ifdef __cplusplus
}
#endif

#endif /* BENCH_CAN_H */
