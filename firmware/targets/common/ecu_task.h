/*
 * ecu_task.h - integration of the ECU firmware (ecu.h, ecu_can.h) into a target: the glue an
 * integrator writes around firmware/src, the C twin of the bench's ECU node
 * (ecu_emulator/bench/ecu_node.py).  Caller-owned state, no heap, no target code: the CAN
 * transmit and the application's reference come in through ecu_task_io_t, time as the
 * controller's receive time stamps and the timer's compare instants (free-running uint32 us).
 *
 *   CAN receive interrupt  -> ecu_task_rx()        E2E check, plausibility, slot placement;
 *                                                  release "arrival": the task runs here
 *   timer compare          -> ecu_task_timer()     bridging deadline ("arrival") or the
 *                                                  periodic release ("timer")
 *   after either           -> ecu_task_deadline()  when to call ecu_task_timer() next
 *   transmission           -> io->can_send()       ValveCommand every release (the ECU's mode,
 *                                                  SensorCounter = (k + 1) mod 16), EcuStatus1/2
 *                                                  every ECU_TASK_STATUS_EVERY-th release
 *
 * Time base: the plant samples slot k at s_k = grid_phase_us + k T.  A sample's slot is the one
 * its alive counter names (counter = (k + 1) mod 16) among the slots sampled at or before its
 * arrival; a sample of a slot the task already ran for is dropped (late).  The echo
 * (CmdCounter, CmdAge) is resolved to the newest slot < k with that counter a command was sent
 * for (the last 32 slots are remembered), else the release has no echo.
 * Release "arrival": a newer slot's sample releases the task at its arrival time; the deadline is
 * then bridge_us (1.5 T) later, after a bridged release T later: if it passes with no newer
 * sample, the next slot runs bridged (have_sample = 0, the release time is the deadline).
 * Release "timer": every T at phase_us (grid time), with the newest unused sample if any, else
 * bridged once the task has started.
 * The first release needs a sample; it resets the observer to z0 = (x_L, v_d, a_d, 0).
 * Inputs: x_L nm = raw * 200, P Pa = raw * 6400 (exact), the reference of the slot from
 * io->reference; status signals rounded to the DBC's resolutions (half to even on the exact
 * value): xi1 20 nm, z4 0.004 m/s^3, w_opt 1/16 rad/s, k 0.2 um (0 in FAULT).
 *
 * Concurrency: ecu_task_rx() and ecu_task_timer() must not preempt each other (the receive and
 * the timer interrupt at the same priority, as cortex-m4/app/main.c configures them; one thread
 * calls both in linux/main.c).
 *
 * Scaling and overflow behaviour: times and slots are uint32 modulo 2^32 (differences are taken
 * modulo 2^32 and must stay below 2^31 us); counters saturate at UINT32_MAX.
 */
#ifndef ECU_TASK_H
#define ECU_TASK_H

#include <stdint.h>

#include "ecu.h"
#include "ecu_can.h"

#define ECU_TASK_STATUS_EVERY 10U
#define ECU_TASK_ID_VALVE ((uint32_t)0x100U)
#define ECU_TASK_ID_STATUS1 ((uint32_t)0x300U)
#define ECU_TASK_ID_STATUS2 ((uint32_t)0x301U)
#define ECU_TASK_RELEASE_ARRIVAL 0U
#define ECU_TASK_RELEASE_TIMER 1U

/* Reference at a slot's sampling instant (formats of ecu_in_t). */
typedef struct {
    int32_t x_d; /* Q31 m */
    int32_t v_d; /* Q29 m/s */
    int32_t a_d; /* Q22 m/s^2 */
    int32_t j_d; /* Q20 m/s^3 */
} ecu_task_ref_t;

typedef struct {
    /* transmit one frame (can_drv.h); 0 when queued */
    int (*can_send)(void *ctx, uint32_t id, const uint8_t *data, uint8_t len);
    /* the reference of slot k; 0, or < 0 when there is none (the release is skipped) */
    int (*reference)(void *ctx, uint32_t k, ecu_task_ref_t *ref);
    void *ctx;
} ecu_task_io_t;

typedef struct {
    uint32_t release;       /* ECU_TASK_RELEASE_* */
    uint32_t period_us;     /* T, Q0 us (> 0) */
    uint32_t bridge_us;     /* arrival: deadline after a release with a sample (> 0) */
    uint32_t phase_us;      /* timer: release instants phase_us + n T */
    uint32_t grid_phase_us; /* s_0 on the receive time stamps' clock */
} ecu_task_config_t;

/* Sample received, not yet run. */
typedef struct {
    int32_t x_l_raw;
    uint16_t p_p_raw;
    uint16_t p_r_raw;
    uint8_t cmd_counter;
    uint8_t cmd_age_raw;
} ecu_task_sample_t;

/* Everything the task owns (caller-owned; fields public for inspection only). */
typedef struct {
    ecu_task_config_t cfg;
    ecu_t ecu;
    ecu_can_t can;
    ecu_out_t out; /* outputs of the last release */
    const ecu_task_io_t *io;
    ecu_task_sample_t pending; /* the newest accepted sample of a newer slot */
    uint32_t pending_k;
    uint32_t grid_k;      /* a slot sampled at or before the last event ... */
    uint32_t grid_t;      /* ... and its sampling instant s_grid_k */
    uint32_t k_last;      /* slot of the last release (UINT32_MAX before the first) */
    uint32_t sent;        /* bit i: a command was sent for slot k_last - i */
    uint32_t deadline_us; /* next ecu_task_timer() instant (when deadline_armed) */
    uint32_t releases;    /* releases that computed a command */
    uint32_t bridged;     /* of which without a sample */
    uint32_t late;        /* samples dropped: their slot had already run */
    uint32_t mode_changes;
    uint32_t tx_errors;  /* can_send() refusals */
    uint32_t no_ref;     /* releases skipped: no reference */
    uint32_t last_r_us;  /* release time of the last release */
    uint8_t have_pending;
    uint8_t started; /* observer reset done */
    uint8_t deadline_armed;
    uint8_t mode; /* ECU_MODE_* of the last release */
} ecu_task_t;

/**
 * @brief  Bind the task to its I/O and configurations and reset it.
 * @param[out] t       instance (caller-owned).
 * @param[in]  io      transmit and reference callbacks (kept by reference).
 * @param[in]  cfg     release and time base; NULL: arrival, T = 1 ms, bridge 1.5 ms, phase 0.
 * @param[in]  ecu_cfg ECU configuration (kept by reference); NULL: aseha_config_default.
 * @return 0, or -1 for a NULL t / io / callback, T = 0, bridge 0 or a refused CAN configuration.
 * Scaling and overflow behaviour: none.
 */
int ecu_task_init(ecu_task_t *t, const ecu_task_io_t *io, const ecu_task_config_t *cfg,
                  const aseha_config_t *ecu_cfg);

/**
 * @brief  One received frame (from the CAN receive interrupt).
 * @param[in,out] t      instance.
 * @param[in]     id     11-bit identifier; the ECU's own frames (0x100, 0x300, 0x301) are ignored.
 * @param[in]     dlc    data length.
 * @param[in]     data   the bytes.
 * @param[in]     rx_us  the controller's receive time stamp, us.
 * @return 1 when the frame released the task (arrival), else 0.
 * Scaling and overflow behaviour: see the file comment.
 */
int ecu_task_rx(ecu_task_t *t, uint32_t id, uint8_t dlc, const uint8_t *data, uint32_t rx_us);

/**
 * @brief  The timer reached the instant ecu_task_deadline() named (call only when it named one).
 * @param[in,out] t  instance.
 * @return 1 when the task ran (bridged or, with release "timer", with a sample), else 0.
 * Scaling and overflow behaviour: see the file comment.
 */
int ecu_task_timer(ecu_task_t *t);

/**
 * @brief  When ecu_task_timer() is due.
 * @param[in]  t    instance.
 * @param[out] when the instant, us (written only when one is due).
 * @return 1 when a call is due at *when, 0 when none (before the first release, "arrival").
 * Scaling and overflow behaviour: none.
 */
int ecu_task_deadline(const ecu_task_t *t, uint32_t *when);

#endif /* ECU_TASK_H */
