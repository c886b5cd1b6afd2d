/* ecu_task.c - the ECU task glue around the firmware (ecu_task.h). */
#include "ecu_task.h"

#include <stddef.h>

#define CMD_AGE_UNKNOWN 15U
#define CMD_AGE_LSB_US 128U
#define SENT_SLOTS 32U

/* round(num / 2^sh), half to even; sh in 1..62 */
static int64_t round_shift_even(int64_t num, uint32_t sh)
{
    const int64_t d = (int64_t)1 << sh;
    int64_t q = num / d;
    int64_t r = num % d;
    if (r < 0) {
        q--;
        r += d;
    }
    if ((r > (d / 2)) || ((r == (d / 2)) && ((q % 2) != 0))) {
        q++;
    }
    return q;
}

static int32_t to_i32(int64_t v)
{
    return (v > INT32_MAX) ? INT32_MAX : ((v < INT32_MIN) ? INT32_MIN : (int32_t)v);
}

/* a - b of two modular values as a signed difference (|a - b| < 2^31) */
static int32_t mdiff(uint32_t a, uint32_t b)
{
    const uint32_t d = a - b;
    return (d <= 0x7FFFFFFFU) ? (int32_t)d : (int32_t)(d - 0x80000000U) - 0x7FFFFFFF - 1;
}

static uint32_t sat_inc(uint32_t n)
{
    return (n == UINT32_MAX) ? n : (n + 1U);
}

/* The slot <= latest whose alive counter ((slot + 1) mod 16) is counter. */
static uint32_t slot_of(uint32_t counter, uint32_t latest)
{
    return latest - ((latest - (counter - 1U)) & 0xFU);
}

/* The newest slot sampled at or before t_us (t_us not before the previous call's). */
static uint32_t latest_slot(ecu_task_t *t, uint32_t t_us)
{
    const int32_t d = mdiff(t_us, t->grid_t);
    if (d >= (int32_t)t->cfg.period_us) {
        const uint32_t n = (uint32_t)d / t->cfg.period_us;
        t->grid_k += n;
        t->grid_t += n * t->cfg.period_us;
    }
    return t->grid_k;
}

int ecu_task_init(ecu_task_t *t, const ecu_task_io_t *io, const ecu_task_config_t *cfg,
                  const aseha_config_t *ecu_cfg)
{
    static const ecu_task_config_t DEF = {ECU_TASK_RELEASE_ARRIVAL, 1000U, 1500U, 0U, 0U};
    const ecu_task_config_t *c = (cfg != NULL) ? cfg : &DEF;
    if ((t == NULL) || (io == NULL) || (io->can_send == NULL) || (io->reference == NULL) ||
        (c->period_us == 0U) || (c->bridge_us == 0U) || (c->release > ECU_TASK_RELEASE_TIMER)) {
        return -1;
    }
    if (ecu_can_init(&t->can, NULL) != 0) {
        return -1;
    }
    t->cfg = *c;
    t->io = io;
    ecu_init(&t->ecu, (ecu_cfg != NULL) ? ecu_cfg : &aseha_config_default);
    t->have_pending = 0U;
    t->pending_k = 0U;
    t->grid_k = 0U;
    t->grid_t = c->grid_phase_us;
    t->k_last = UINT32_MAX;
    t->sent = 0U;
    t->releases = 0U;
    t->bridged = 0U;
    t->late = 0U;
    t->mode_changes = 0U;
    t->tx_errors = 0U;
    t->no_ref = 0U;
    t->last_r_us = 0U;
    t->started = 0U;
    t->mode = (uint8_t)ECU_MODE_INIT;
    t->deadline_armed = (c->release == ECU_TASK_RELEASE_TIMER) ? 1U : 0U;
    t->deadline_us = c->phase_us;
    return 0;
}

static void send(ecu_task_t *t, uint32_t id, const uint8_t *f, uint8_t len)
{
    if ((len == 0U) || (t->io->can_send(t->io->ctx, id, f, len) != 0)) {
        t->tx_errors = sat_inc(t->tx_errors);
    }
}

/* the echo of sample s for slot k: into in (echo_valid 0 when unresolved) */
static void resolve_echo(const ecu_task_t *t, const ecu_task_sample_t *s, uint32_t k, ecu_in_t *in)
{
    in->echo_valid = 0U;
    in->echo_src = 0U;
    in->echo_age_valid = 0U;
    in->echo_age_us = 0U;
    if ((s->cmd_age_raw >= CMD_AGE_UNKNOWN) && (s->cmd_counter == 0U)) {
        return; /* no command in effect yet (or the valve's fail-safe) */
    }
    {
        const uint32_t src = slot_of(s->cmd_counter, k - 1U);
        const int32_t back = mdiff(t->k_last, src); /* k_last = the newest slot sent */
        if ((t->releases == 0U) || (back < 0) || (back >= (int32_t)SENT_SLOTS) ||
            (((t->sent >> (uint32_t)back) & 1U) == 0U)) {
            return;
        }
        in->echo_valid = 1U;
        in->echo_src = src;
        if (s->cmd_age_raw < CMD_AGE_UNKNOWN) {
            in->echo_age_valid = 1U;
            in->echo_age_us = (uint32_t)s->cmd_age_raw * CMD_AGE_LSB_US;
        }
    }
}

static void transmit(ecu_task_t *t, uint32_t k)
{
    const ecu_out_t *o = &t->out;
    const uint8_t mode = (uint8_t)(o->mode & 0x3U);
    uint8_t f[8];
    ecu_can_set_sensor_counter(&t->can, (uint8_t)((k + 1U) & 0xFU));
    send(t, ECU_TASK_ID_VALVE, f, ecu_can_pack_valve_command(&t->can, o->u_nA, mode, f));
    if ((t->releases % ECU_TASK_STATUS_EVERY) == 1U) {
        /* xi1 Q31 m -> 20 nm: x 1e9/20 / 2^31 = x 390625 / 2^24; z4 Q20 -> 0.004: x 125 / 2^19;
         * w Q23 -> 1/16 rad/s: / 2^19; k Q31 m -> 0.2 um: x 78125 / 2^25 (0 in FAULT) */
        const int32_t xi1 = to_i32(round_shift_even((int64_t)o->xi1 * 390625, 24U));
        const int32_t z4 = to_i32(round_shift_even((int64_t)o->z[3] * 125, 19U));
        const int32_t w = to_i32(round_shift_even((int64_t)o->w, 19U));
        const int32_t kb = (o->mode == ECU_MODE_FAULT)
                               ? 0
                               : to_i32(round_shift_even((int64_t)o->k * 78125, 25U));
        send(t, ECU_TASK_ID_STATUS1, f, ecu_can_pack_status1(&t->can, mode, xi1, z4, f));
        send(t, ECU_TASK_ID_STATUS2, f, ecu_can_pack_status2(&t->can, w, kb, f));
    }
}

/* One release at r_us (ecu_node.py's _task); 1 when the task ran. */
static int task(ecu_task_t *t, uint32_t r_us)
{
    ecu_task_ref_t ref;
    ecu_in_t in;
    uint32_t k;
    const uint8_t had = t->have_pending;
    ecu_can_note_release(&t->can, r_us);
    t->have_pending = 0U;
    if (had != 0U) {
        const ecu_task_sample_t *s = &t->pending;
        k = t->pending_k;
        in.x_L_nm = s->x_l_raw * 200; /* |raw| <= 524288: < 2^27 */
        in.p_p_pa = (int32_t)s->p_p_raw * 6400; /* raw <= 65535: < 2^29 */
        in.p_r_pa = (int32_t)s->p_r_raw * 6400;
        in.have_sample = 1U;
        resolve_echo(t, s, k, &in);
    } else if (t->started != 0U) {
        k = t->k_last + 1U;
        in.x_L_nm = 0;
        in.p_p_pa = 0;
        in.p_r_pa = 0;
        in.have_sample = 0U;
        in.echo_valid = 0U;
        in.echo_src = 0U;
        in.echo_age_valid = 0U;
        in.echo_age_us = 0U;
    } else {
        return 0; /* INIT: no sample yet, no command (the valve stays at its safe state) */
    }
    if (t->io->reference(t->io->ctx, k, &ref) != 0) {
        t->no_ref = sat_inc(t->no_ref);
        return 0;
    }
    if (had == 0U) {
        t->bridged = sat_inc(t->bridged);
    }
    in.x_d = ref.x_d;
    in.v_d = ref.v_d;
    in.a_d = ref.a_d;
    in.j_d = ref.j_d;
    in.k = k;
    in.r_us = r_us;
    if (t->started == 0U) {
        const int32_t z0[4] = {ecu_x_nm_to_q31(in.x_L_nm), ref.v_d, ref.a_d, 0};
        ecu_reset(&t->ecu, z0);
        t->started = 1U;
    }
    ecu_step(&t->ecu, &in, &t->out);
    {
        const int32_t adv = mdiff(k, t->k_last);
        t->sent = ((t->releases == 0U) || (adv >= (int32_t)SENT_SLOTS))
                      ? 1U
                      : ((t->sent << (uint32_t)adv) | 1U);
    }
    t->k_last = k;
    t->last_r_us = r_us;
    t->releases = sat_inc(t->releases);
    if (t->out.mode != (uint32_t)t->mode) {
        t->mode = (uint8_t)(t->out.mode & 0x3U);
        t->mode_changes = sat_inc(t->mode_changes);
    }
    transmit(t, k);
    if (t->cfg.release == ECU_TASK_RELEASE_ARRIVAL) {
        /* the next slot is due one period after this one's sample arrived: bridge it if its
         * sample is bridge_us late (after a bridged release: one period, keeping the grid) */
        t->deadline_us = r_us + ((had != 0U) ? t->cfg.bridge_us : t->cfg.period_us);
        t->deadline_armed = 1U;
    }
    return 1;
}

int ecu_task_rx(ecu_task_t *t, uint32_t id, uint8_t dlc, const uint8_t *data, uint32_t rx_us)
{
    uint32_t k;
    if ((id == ECU_TASK_ID_VALVE) || (id == ECU_TASK_ID_STATUS1) || (id == ECU_TASK_ID_STATUS2)) {
        return 0; /* the ECU's own transmissions */
    }
    if (ecu_can_rx(&t->can, id, dlc, data, rx_us) != ECU_CAN_ACCEPTED) {
        return 0;
    }
    k = slot_of(t->can.mailbox.counter, latest_slot(t, rx_us));
    if (mdiff(k, t->k_last) <= 0) { /* k_last = UINT32_MAX (slot -1) before the first */
        t->late = sat_inc(t->late);
        return 0;
    }
    t->pending.x_l_raw = t->can.mailbox.x_l_raw;
    t->pending.p_p_raw = t->can.mailbox.p_p_raw;
    t->pending.p_r_raw = t->can.mailbox.p_r_raw;
    t->pending.cmd_counter = t->can.mailbox.cmd_counter;
    t->pending.cmd_age_raw = t->can.mailbox.cmd_age_raw;
    t->pending_k = k;
    t->have_pending = 1U;
    return (t->cfg.release == ECU_TASK_RELEASE_ARRIVAL) ? task(t, rx_us) : 0;
}

int ecu_task_timer(ecu_task_t *t)
{
    const uint32_t now = t->deadline_us;
    if (t->deadline_armed == 0U) {
        return 0;
    }
    if (t->cfg.release == ECU_TASK_RELEASE_TIMER) {
        t->deadline_us = now + t->cfg.period_us;
        return ((t->started != 0U) || (t->have_pending != 0U)) ? task(t, now) : 0;
    }
    t->deadline_armed = 0U;
    return task(t, now); /* no newer sample in time: bridge the next slot */
}

int ecu_task_deadline(const ecu_task_t *t, uint32_t *when)
{
    if (t->deadline_armed == 0U) {
        return 0;
    }
    *when = t->deadline_us;
    return 1;
}
