/**
 * @file bench_ecu_node.c
 *
 * @brief Host-only: the virtual ECU node's receive-to-command path (see bench_ecu_node.h).
 */

#include "bench_ecu_node.h"

#include <math.h>

#include "bench_ecu.h"

/* a mod 16 in 0..15 for any a (Python's %) */
static int64_t mod16(int64_t a)
{
    const int64_t r = a % 16;
    return (r < 0) ? (r + 16) : r;
}

/* floor(a / b) for b > 0 (Python's //) */
static int64_t floor_div(int64_t a, int64_t b)
{
    const int64_t q = a / b;
    return ((a % b) < 0) ? (q - 1) : q;
}

/* the low 32 bits, as Python's t % 2^32 */
static uint32_t low32(int64_t t)
{
    return (uint32_t)((uint64_t)t & 0xFFFFFFFFU);
}

int64_t bench_ecu_node_rx(const bench_ecu_node_t *node, ecu_can_t *can, ecu_t *e, ecu_in_t *in,
                          ecu_out_t *out, uint32_t id, const uint8_t data[8], int64_t t_us,
                          int64_t k_last, uint64_t sent, double *o, uint8_t frame[8])
{
    if (ecu_can_rx(can, id, 8U, data, low32(t_us)) != ECU_CAN_ACCEPTED)
    {
        return BENCH_ECU_NODE_REJECTED;
    }
    const ecu_can_mailbox_t *mb = &can->mailbox;
    /* slot_of(counter, latest): the slot <= latest whose alive counter is the sample's */
    const int64_t latest = floor_div(t_us - node->grid_phase_us, node->period_us);
    const int64_t k = latest - mod16(latest - ((int64_t)mb->counter - 1));
    if (k <= k_last)
    {
        return BENCH_ECU_NODE_LATE;
    }
    if ((k < node->k0) || ((k - node->k0) >= node->n_ref))
    {
        return BENCH_ECU_NODE_NO_REF;
    }
    ecu_can_note_release(can, low32(t_us));
    /* the echo: the command in effect at the sample's instant, resolved to the newest slot < k
       with its SensorCounter, if a command was computed for that slot */
    const uint32_t age_known = (mb->cmd_age_raw < ECU_CAN_CMD_AGE_UNKNOWN) ? 1U : 0U;
    uint32_t echo_valid = 0U;
    uint32_t echo_src = 0U;
    if ((age_known != 0U) || (mb->cmd_counter != 0U))
    {
        const int64_t src = (k - 1) - mod16((k - 1) - ((int64_t)mb->cmd_counter - 1));
        const int64_t j = k_last - src;
        if ((j >= 0) && (j < 64) && (((sent >> (uint64_t)j) & 1U) != 0U))
        {
            echo_valid = 1U;
            echo_src = low32(src);
        }
    }
    const uint32_t echo_age_valid = ((echo_valid != 0U) && (age_known != 0U)) ? 1U : 0U;
    const uint32_t echo_age_us = (echo_age_valid != 0U)
                                     ? (uint32_t)((double)mb->cmd_age_raw * node->q_cmd_age)
                                     : 0U;
    const double *r = &node->ref[4 * (k - node->k0)];
    bench_ecu_step_si(e, in, out, (double)mb->x_l_raw * node->q_x, (double)mb->p_p_raw * node->q_p,
                      (double)mb->p_r_raw * node->q_p, 1U, r[0], r[1], r[2], r[3], low32(k),
                      low32(t_us), echo_valid, echo_src, echo_age_valid, echo_age_us, o);
    /* the ValveCommand (EcuNode._send, CCanLayer.pack_valve): round half to even, saturate */
    const double u_nA = rint(o[BENCH_ECU_O_U] * 1e9);
    int32_t u = 0;
    if (u_nA > 2147483647.0)
    {
        u = INT32_MAX;
    }
    else if (u_nA < -2147483648.0)
    {
        u = INT32_MIN;
    }
    else
    {
        u = (int32_t)u_nA;
    }
    ecu_can_set_sensor_counter(can, (uint8_t)((uint64_t)(k + 1) & 0x0FU));
    (void)ecu_can_pack_valve_command(can, u, (uint8_t)out->mode, frame); /* 0..3 */
    return k;
}
