/*
 * can_drv_file.c - can_drv.h backed by files under QEMU: frames injected by main.c from the
 * stimulus file into an 8-frame receive FIFO and delivered by the receive interrupt (IRQ 0,
 * pended through the NVIC as a controller would raise it); transmitted frames go into an
 * 8-frame transmit FIFO (what writing a controller's mailbox costs, not file I/O, is inside the
 * task) that main.c drains to the output file as app_tx records (README.md).
 */
#include "can_drv.h"

#include "ecu_task.h"
#include "pil_vec.h"

#define NVIC_ISPR0 (*(volatile uint32_t *)0xE000E200U) /* set-pending, IRQ 0..31 */
#define FIFO_LEN 8U
#define APP_OP_TX 0x50U

typedef struct {
    uint32_t id;
    uint32_t t_us;
    uint8_t dlc;
    uint8_t data[8];
} frame_t;

static frame_t g_fifo[FIFO_LEN];
static volatile uint32_t g_head; /* written by the injector (thread mode) */
static volatile uint32_t g_tail; /* written by the ISR */

static frame_t g_tx[FIFO_LEN];
static volatile uint32_t g_tx_head; /* written by can_drv_send (task) */
static volatile uint32_t g_tx_tail; /* written by can_drv_flush_tx (thread mode) */

int can_drv_send(uint32_t id, const uint8_t *data, uint8_t len)
{
    const uint32_t h = g_tx_head;
    frame_t *f;
    uint32_t i;
    if ((len > 8U) || ((h - g_tx_tail) >= FIFO_LEN)) {
        return -1; /* as a controller with all transmit mailboxes busy */
    }
    f = &g_tx[h % FIFO_LEN];
    f->id = id;
    f->dlc = len;
    for (i = 0U; i < 8U; i++) {
        f->data[i] = (i < len) ? data[i] : 0U;
    }
    g_tx_head = h + 1U;
    return 0;
}

int can_drv_flush_tx(void)
{
    while (g_tx_tail != g_tx_head) {
        const frame_t *f = &g_tx[g_tx_tail % FIFO_LEN];
        uint32_t w[4];
        w[0] = f->id;
        w[1] = f->dlc;
        w[2] = pil_le32(&f->data[0]);
        w[3] = pil_le32(&f->data[4]);
        if (pil_vec_emit(APP_OP_TX, w, 4U) != 0) {
            return -1;
        }
        g_tx_tail = g_tx_tail + 1U;
    }
    return 0;
}

int can_drv_inject(uint32_t id, uint8_t dlc, const uint8_t data[8], uint32_t t_us)
{
    const uint32_t h = g_head;
    frame_t *f;
    uint32_t i;
    if ((h - g_tail) >= FIFO_LEN) {
        return -1;
    }
    f = &g_fifo[h % FIFO_LEN];
    f->id = id;
    f->t_us = t_us;
    f->dlc = dlc;
    for (i = 0U; i < 8U; i++) {
        f->data[i] = data[i];
    }
    g_head = h + 1U;
    NVIC_ISPR0 = 1U; /* the controller raises its receive interrupt */
    __asm__ volatile("dsb\n\tisb" ::: "memory");
    return 0;
}

void can_drv_rx_isr(void)
{
    while (g_tail != g_head) {
        const frame_t *f = &g_fifo[g_tail % FIFO_LEN];
        ecu_task_can_rx(f->id, f->dlc, f->data, f->t_us);
        g_tail = g_tail + 1U;
    }
}
