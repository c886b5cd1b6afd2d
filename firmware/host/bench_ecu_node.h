/**
 * @file bench_ecu_node.h
 *
 * @brief Host-only helper of the virtual bench (not firmware: built into the host library only):
 *        the virtual ECU node's path from one received PlantSensors frame to the ValveCommand it
 *        answers with, in one call, for the SIL ECU released on arrival. It is the C twin of
 *        ecu_emulator/bench/ecu_node.py (EcuNode.on_frame, _task and _send, the Python
 *        reference) for that path: the same firmware calls in the same order with the same
 *        arguments (ecu_can_rx, ecu_can_note_release, bench_ecu_step_si,
 *        ecu_can_set_sensor_counter, ecu_can_pack_valve_command), the same slot, the same echo
 *        and the same command rounding. The node keeps its own bookkeeping (counters, the
 *        trace, the bridge deadline, the status frames) in Python. tests/test_ecu_node_c.py
 *        shows runs through it equal, frame for frame, to runs through the Python reference.
 */

#ifndef BENCH_ECU_NODE_H
#define BENCH_ECU_NODE_H

#include <stdint.h>

#include "ecu.h"
#include "ecu_can.h"

#ifdef __cplusplus
extern "C" {
#endif

/** bench_ecu_node_rx: the frame was not accepted by ecu_can_rx (counted there). */
#define BENCH_ECU_NODE_REJECTED (-1)
/** bench_ecu_node_rx: accepted, but its slot has already been run (late or out of order). */
#define BENCH_ECU_NODE_LATE (-2)
/** bench_ecu_node_rx: accepted for a newer slot that the reference table does not hold:
 *  nothing released (the caller releases it from the mailbox, and may move the table on). */
#define BENCH_ECU_NODE_NO_REF (-3)

/** What the node knows of its time base, the DBC's scales and the reference (caller-owned). */
typedef struct
{
    int64_t period_us;     /* T, us (> 0) */
    int64_t grid_phase_us; /* sampling instant of slot 0 on the nodes' time base, us */
    double q_x;            /* PlantSensors x_L resolution, m per raw (the DBC's) */
    double q_p;            /* PlantSensors P_p / P_r resolution, Pa per raw (the DBC's) */
    double q_cmd_age;      /* PlantSensors CmdAge resolution, us per raw (the DBC's) */
    const double *ref;     /* the reference per slot: ref[4 (k - k0) + i], i = x_d m, v_d m/s,
                              a_d m/s^2, j_d m/s^3, for slots k0 .. k0 + n_ref - 1 */
    int64_t k0;            /* the first slot ref holds */
    int64_t n_ref;         /* slots ref holds (0: none) */
} bench_ecu_node_t;

/**
 * @brief  One frame received by the ECU node, released on arrival (EcuNode.on_frame after the
 *         first release): check it (ecu_can_rx); place its sample in the slot its alive counter
 *         names among the slots sampled at or before @p t_us; if that slot is newer than
 *         @p k_last, run the task for it (ecu_can_note_release, the echo, bench_ecu_step_si
 *         with the reference of the slot's sampling instant) and pack the ValveCommand
 *         (SensorCounter (k + 1) mod 16, u rounded to nA half to even, saturated to int32).
 * @param[in]     node    time base, scales and reference table.
 * @param[in,out] can     the ECU's CAN layer (ecu_can_init done).
 * @param[in,out] e       the ECU task (ecu_init and the first release done).
 * @param[out]    in      ecu_step's integer inputs (as bench_ecu_step_si).
 * @param[out]    out     ecu_step's integer outputs.
 * @param[in]     id      the frame's identifier.
 * @param[in]     data    its 8 bytes (the caller passes only 8-byte frames).
 * @param[in]     t_us    its arrival on the nodes' time base, us (>= 0): the release time.
 * @param[in]     k_last  the slot of the last release (>= 0).
 * @param[in]     sent    bit j set: a command was computed for slot k_last - j (j < 64).
 * @param[out]    o       BENCH_ECU_O_N doubles (bench_ecu_step_si), written on a release.
 * @param[out]    frame   8 bytes: the ValveCommand, written on a release.
 * @return the slot released (>= 0), or BENCH_ECU_NODE_REJECTED, BENCH_ECU_NODE_LATE or
 *         BENCH_ECU_NODE_NO_REF (nothing released; for NO_REF the sample is in the mailbox).
 * Scaling and overflow behaviour: times are int64 us; the firmware gets them modulo 2^32, as
 * the Python node passes them. The sample's raw values are scaled by the DBC's resolutions in
 * binary64 (exact for these ranges) and rounded by bench_ecu_step_si; u in nA is rint() of
 * o[BENCH_ECU_O_U] * 1e9, saturated to [INT32_MIN, INT32_MAX].
 */
int64_t bench_ecu_node_rx(const bench_ecu_node_t *node, ecu_can_t *can, ecu_t *e, ecu_in_t *in,
                          ecu_out_t *out, uint32_t id, const uint8_t data[8], int64_t t_us,
                          int64_t k_last, uint64_t sent, double *o, uint8_t frame[8]);

#ifdef __cplusplus
}
#endif

#endif /* BENCH_ECU_NODE_H */
