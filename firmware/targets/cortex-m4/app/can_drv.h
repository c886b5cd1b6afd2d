/*
 * can_drv.h - the CAN controller driver interface the ECU task integration uses.
 *
 * A peripheral driver (bxCAN, FDCAN, MCAN, FlexCAN, ...) implements
 *     int can_drv_send(uint32_t id, const uint8_t *data, uint8_t len);
 * (queue one classic frame with an 11-bit identifier; 0 when queued, < 0 when the transmit
 * mailboxes are full or the controller is bus-off) and calls
 *     ecu_task_can_rx(id, dlc, data, rx_time_us)
 * from its receive interrupt for every received frame, with the controller's receive time stamp
 * in microseconds (free-running uint32, see ecu_can.h); the application's ecu_task_can_rx()
 * passes it to ecu_task_rx().  The driver is plugged into the task through ecu_task_io_t
 * (ecu_task.h), so the task module links without any driver.
 *
 * Under QEMU, can_drv_file.c implements it: received frames come from the stimulus file and
 * transmitted frames are written to the output file (the host compares them with the SIL).
 */
#ifndef CAN_DRV_H
#define CAN_DRV_H

#include <stdint.h>

typedef int (*can_drv_send_fn)(uint32_t id, const uint8_t *data, uint8_t len);

/* The file-backed implementation (can_drv_file.c). */
int can_drv_send(uint32_t id, const uint8_t *data, uint8_t len);

/* File-backed receive side: queue one frame as if the controller had received it at t_us and
 * raise its receive interrupt (IRQ 0); returns 0, or -1 when the 8-frame FIFO is full. */
int can_drv_inject(uint32_t id, uint8_t dlc, const uint8_t data[8], uint32_t t_us);

/* File-backed transmit side: write the queued frames to the output file (thread mode, after
 * a release); 0 or -1 on a write error. */
int can_drv_flush_tx(void);

/* The application's receive hook (app/main.c: hands the frame to ecu_task_rx()). */
void ecu_task_can_rx(uint32_t id, uint8_t dlc, const uint8_t *data, uint32_t rx_time_us);

/* The receive interrupt: drains the FIFO into ecu_task_can_rx(). */
void can_drv_rx_isr(void);

#endif /* CAN_DRV_H */
