/**
 * @file bench_plant_node.h
 *
 * @brief Host-only helper of the virtual bench (not firmware: built into the host library only):
 *        the plant node's usual ValveCommand in one call. It checks the frame (DLC, E2E CRC:
 *        bench_valve_command_decode) and its alive counter against the one the node expects
 *        (the previous valid counter + 1: E2E OK, nothing lost), and then integrates the plant
 *        to the frame's arrival under the command held until then (bench_plant_rk4_dist), as
 *        ecu_emulator/bench/plant_node.py (PlantNode.on_frame and advance_to, with
 *        plant_codec.CPlantCodec.decode_command and plant_c.CPlant.advance: the Python
 *        reference) does for that frame. Any other frame, or profiles the C does not evaluate,
 *        leave everything as it was: the node takes its Python path. tests/test_plant_node_c.py
 *        shows runs through it equal to runs through the Python reference.
 */

#ifndef BENCH_PLANT_NODE_H
#define BENCH_PLANT_NODE_H

#include <stdint.h>

#include "bench_plant.h"

#ifdef __cplusplus
extern "C" {
#endif

/** bench_plant_command: a valid ValveCommand with the expected counter; the plant advanced. */
#define BENCH_PLANT_CMD_APPLIED (0)
/** bench_plant_command: anything else; nothing advanced, nothing the caller keeps written. */
#define BENCH_PLANT_CMD_OTHER (1)

/**
 * @brief  One ValveCommand frame received by the plant node: when it is valid (DLC 8, CRC) and
 *         its alive counter is @p expected_counter, advance the plant by @p n RK4 steps of
 *         @p h under @p u_held (bench_plant_rk4_dist) and give the command's raw fields.
 * @param[in]     p                 the plant's constants.
 * @param[in]     d                 its disturbances (every profile evaluated in C).
 * @param[in,out] s                 the state, 5 values (written only on APPLIED).
 * @param[in,out] t                 the time, s (written only on APPLIED).
 * @param[in]     u_held            the command applied until the frame's arrival, A.
 * @param[in]     h                 the RK4 step, s.
 * @param[in]     n                 the number of steps (>= 1).
 * @param[out]    start_rate        the first stage's derivative, 5 values (only on APPLIED).
 * @param[in]     data              the frame's bytes (@p length of them).
 * @param[in]     length            its DLC.
 * @param[in]     expected_counter  the alive counter of the next frame in sequence, 0..15, or
 *                                  -1 when no valid frame came before (no counter expected).
 * @param[out]    u                 the command, 1 nA LSB (only on APPLIED).
 * @param[out]    fields            mode, SensorCounter, alive counter (only on APPLIED).
 * @return BENCH_PLANT_CMD_APPLIED or BENCH_PLANT_CMD_OTHER.
 * Scaling and overflow behaviour: as bench_valve_command_decode and bench_plant_rk4_dist.
 */
int32_t bench_plant_command(const bench_plant_t *p, const bench_disturbances_t *d, double *s,
                            double *t, double u_held, double h, uint32_t n, double *start_rate,
                            const uint8_t *data, uint32_t length, int32_t expected_counter,
                            int32_t *u, uint8_t fields[3]);

#ifdef __cplusplus
}
#endif

#endif /* BENCH_PLANT_NODE_H */
