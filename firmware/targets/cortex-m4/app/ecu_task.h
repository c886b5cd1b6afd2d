/*
 * ecu_task.h - integration of the ECU firmware into a 1 kHz control task: what an ECU
 * integrator writes around firmware/src (ecu.h, ecu_can.h).
 *
 *   CAN receive interrupt  -> ecu_task_can_rx()   (E2E check, plausibility, mailbox)
 *   1 kHz timer (SysTick)  -> ecu_task_release()  note_release, sensors, ecu_step, transmit
 *   transmission           -> io->can_send()      ValveCommand every release, EcuStatus1/2
 *                                                  every ECU_TASK_STATUS_EVERY-th one
 *
 * The receive interrupt and the timer interrupt must not preempt each other (same priority, as
 * app/main.c configures them): ecu_can.h requires no ecu_can_rx() between
 * ecu_can_note_release() and ecu_can_sensors().  An integration that gives the task a lower
 * priority masks the receive interrupt around those two calls instead.
 *
 * The reference trajectory is the application's (io->reference); ECU inputs are the CAN raw
 * values converted exactly as the bench's ECU node does: x_L nm = raw * 200, P Pa = raw * 400.
 * The first release that finds a sample resets the observer to z0 = (x_L, v_d, a_d, 0).
 * Status signals are rounded from the ECU outputs to the DBC's resolutions (round half to even
 * on the exact value): xi1 20 nm, z4 0.004 m/s^3, w_opt 1/16 rad/s, k 0.2 um.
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

/* Reference of one release (formats of ecu_in_t). */
typedef struct {
    int32_t x_d;   /* Q31 m */
    int32_t v_d;   /* Q29 m/s */
    int32_t a_d;   /* Q22 m/s^2 */
    int32_t j_d;   /* Q20 m/s^3 */
    uint32_t tick; /* sample index */
} ecu_task_ref_t;

typedef struct {
    /* transmit one frame (can_drv.h); 0 when queued */
    int (*can_send)(uint32_t id, const uint8_t *data, uint8_t len);
    /* the reference for the release at now_us; 0, or < 0 when there is none (no step then) */
    int (*reference)(uint32_t now_us, ecu_task_ref_t *ref);
} ecu_task_io_t;

/* Everything the task owns (one static instance in ecu_task.c; exposed for inspection). */
typedef struct {
    ecu_t ecu;
    ecu_can_t can;
    const ecu_task_io_t *io;
    uint32_t releases;  /* releases that computed a command */
    uint32_t tx_errors; /* can_send() refusals */
    uint32_t no_ref;    /* releases without a reference */
    uint8_t started;    /* observer reset done */
} ecu_task_t;

/* Initialise with the default configurations; io must stay valid.  Returns 0 or -1. */
int ecu_task_init(const ecu_task_io_t *io);
/* From the CAN receive interrupt. */
void ecu_task_can_rx(uint32_t id, uint8_t dlc, const uint8_t *data, uint32_t rx_time_us);
/* From the periodic timer interrupt, now_us = the release instant. */
void ecu_task_release(uint32_t now_us);
/* The task state (read only). */
const ecu_task_t *ecu_task_state(void);

#endif /* ECU_TASK_H */
