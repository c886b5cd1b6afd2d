/* ecu_task.c - the 1 kHz ECU task around the firmware (ecu_task.h). */
#include "ecu_task.h"

#include <stddef.h>

static ecu_task_t g_task;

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

int ecu_task_init(const ecu_task_io_t *io)
{
    if ((io == NULL) || (io->can_send == NULL) || (io->reference == NULL)) {
        return -1;
    }
    g_task.io = io;
    g_task.releases = 0U;
    g_task.tx_errors = 0U;
    g_task.no_ref = 0U;
    g_task.started = 0U;
    ecu_init(&g_task.ecu, &aseha_config_default);
    return ecu_can_init(&g_task.can, NULL);
}

void ecu_task_can_rx(uint32_t id, uint8_t dlc, const uint8_t *data, uint32_t rx_time_us)
{
    (void)ecu_can_rx(&g_task.can, id, dlc, data, rx_time_us);
}

static void send(uint32_t id, const uint8_t *f, uint8_t len)
{
    if ((len == 0U) || (g_task.io->can_send(id, f, len) != 0)) {
        g_task.tx_errors++;
    }
}

void ecu_task_release(uint32_t now_us)
{
    ecu_can_sensors_t s;
    ecu_task_ref_t r;
    ecu_in_t in;
    ecu_out_t out;
    uint8_t f[8];
    uint8_t mode;
    ecu_can_note_release(&g_task.can, now_us);
    ecu_can_sensors(&g_task.can, now_us, &s);
    if (s.valid == 0U) {
        return; /* nothing received yet: no command (the valve stays at its safe state) */
    }
    if (g_task.io->reference(now_us, &r) != 0) {
        g_task.no_ref++;
        return;
    }
    /* raw -> ECU units: |x_l_raw| <= 524288 (x 200 < 2^27), p_raw <= 65535 (x 400 < 2^25) */
    in.x_L_nm = s.x_l_raw * 200;
    in.p_p_pa = (int32_t)s.p_p_raw * 400;
    in.p_r_pa = (int32_t)s.p_r_raw * 400;
    in.x_d = r.x_d;
    in.v_d = r.v_d;
    in.a_d = r.a_d;
    in.j_d = r.j_d;
    in.tick = r.tick;
    if (g_task.started == 0U) {
        const int32_t z0[4] = {ecu_x_nm_to_q31(in.x_L_nm), r.v_d, r.a_d, 0};
        ecu_reset(&g_task.ecu, z0);
        g_task.started = 1U;
    }
    ecu_step(&g_task.ecu, &in, &out);
    g_task.releases++;
    mode = (uint8_t)(out.mode & 0x3U);
    send(ECU_TASK_ID_VALVE, f, ecu_can_pack_valve_command(&g_task.can, out.u_nA, mode, f));
    if ((g_task.releases % ECU_TASK_STATUS_EVERY) == 1U) {
        /* xi1 Q31 m -> 20 nm: x 1e9/20 / 2^31 = x 390625 / 2^24; z4 Q20 -> 0.004: x 125 / 2^19;
         * w Q23 -> 1/16 rad/s: / 2^19; k Q31 m -> 0.2 um: x 78125 / 2^25 */
        const int32_t xi1 = to_i32(round_shift_even((int64_t)out.xi1 * 390625, 24U));
        const int32_t z4 = to_i32(round_shift_even((int64_t)out.z[3] * 125, 19U));
        const int32_t w = to_i32(round_shift_even((int64_t)out.w, 19U));
        const int32_t k = to_i32(round_shift_even((int64_t)out.k * 78125, 25U));
        send(ECU_TASK_ID_STATUS1, f, ecu_can_pack_status1(&g_task.can, mode, xi1, z4, f));
        send(ECU_TASK_ID_STATUS2, f, ecu_can_pack_status2(&g_task.can, w, k, f));
    }
}

const ecu_task_t *ecu_task_state(void)
{
    return &g_task;
}
