/*
 * main.c - the integration skeleton on mps2-an386 under QEMU: the ECU task glue (ecu_task.h)
 * with IRQ 0 as the CAN receive interrupt (can_drv_file.c) and SysTick as the task's timer
 * (bridging deadline, or the periodic release), both at the same priority.
 *
 * The stimulus file (README.md, "Application skeleton") holds what the bus and the application
 * delivered in a SIL run: the received frames with their receive time stamps, the references of
 * the slots, and the instant of every release the bench's ECU node made (app_tick).  main()
 * keeps the skeleton's clock at the last event's time stamp; before a frame it lets the timer
 * fire for every deadline the task names before the frame's time stamp (SysTick one-shot, the
 * handler calls ecu_task_timer()), then delivers the frame through the receive interrupt.  At
 * an app_tick(t) it fires the deadlines up to t inclusive (a deadline and a frame with the same
 * time stamp run in the order the node ran them) and checks that the task has made exactly as
 * many releases as the node, the last one at t.
 * Output: the transmitted frames (app_tx), the CAN layer's counters (app_counters), the task's
 * counters (app_task) and the timer ticks spent in the task's releases and in the receive
 * interrupt otherwise, and the stack high-water of the interrupts (app_timing: CMSDK TIMER0 at
 * 25 MHz; with -icount shift=3 one tick is 5 instructions; not compared, the budget reports it).
 * Exit codes: pil_vec.h's, and 7 a release the node made that the task did not make at the
 * same instant (or one more), 8 a receive FIFO overflow, 9 a reference queue overflow.
 */
#include <stdint.h>

#include "can_drv.h"
#include "ecu_task.h"
#include "pil_io.h"
#include "pil_vec.h"
#include "systick.h"

#define APP_OP_START 0x40U
#define APP_OP_FRAME 0x41U
#define APP_OP_TICK 0x42U
#define APP_OP_REF 0x43U
#define APP_OP_END 0x44U
#define APP_OP_COUNTERS 0x51U
#define APP_OP_TIMING 0x52U
#define APP_OP_TASK 0x53U
#define EXIT_CLOCK 7
#define EXIT_OVERRUN 8
#define EXIT_REF_QUEUE 9
#define REF_LEN 4U
#define NVIC_ISER0 (*(volatile uint32_t *)0xE000E100U) /* set-enable, IRQ 0..31 */
#define NVIC_ENABLE_IRQ0() (NVIC_ISER0 = 1U)
/* CMSDK APB timer 0 of the board: the free-running cycle counter of the measurements */
#define TIMER0_CTRL (*(volatile uint32_t *)0x40000000U)
#define TIMER0_VALUE (*(volatile uint32_t *)0x40000004U)
#define TIMER0_RELOAD (*(volatile uint32_t *)0x40000008U)
#define TICKS_PER_US (SYSCLK_HZ / 1000000U)

typedef struct {
    ecu_task_ref_t ref;
    uint32_t k;
} slot_ref_t;

static ecu_task_t g_task;
static slot_ref_t g_refs[REF_LEN];
static uint32_t g_ref_head;
static uint32_t g_ref_tail;
static uint32_t g_ref_errors;
static volatile uint32_t g_fired;
static uint32_t g_now_us;
static uint64_t g_task_ticks;
static uint32_t g_task_max;
static uint64_t g_rx_ticks;
static uint32_t g_rx_calls;
static uint32_t g_timed;
static uint32_t g_irqs;

static int32_t s32(uint32_t w)
{
    return (w <= 0x7FFFFFFFU) ? (int32_t)w : (int32_t)(w - 0x80000000U) - 0x7FFFFFFF - 1;
}

static int32_t mdiff(uint32_t a, uint32_t b)
{
    return s32(a - b);
}

static int app_send(void *ctx, uint32_t id, const uint8_t *data, uint8_t len)
{
    (void)ctx;
    return can_drv_send(id, data, len);
}

/* the queued reference, if it is slot k's */
static int app_reference(void *ctx, uint32_t k, ecu_task_ref_t *ref)
{
    (void)ctx;
    if ((g_ref_tail == g_ref_head) || (g_refs[g_ref_tail % REF_LEN].k != k)) {
        g_ref_errors++;
        return -1;
    }
    *ref = g_refs[g_ref_tail % REF_LEN].ref;
    g_ref_tail++;
    return 0;
}

static const ecu_task_io_t IO = {app_send, app_reference, 0};

void SysTick_Handler(void);
void Irq0_Handler(void);

/* Stack high-water of the interrupts, every 64th one (outside the timed ones): paint the words
 * below the handler's stack pointer, run the handler's work, find the deepest word overwritten. */
#define PROBE_WORDS 1024U
#define PROBE_MARK 0xA5C3E1F0U
static uint32_t g_stack_max;

static uint32_t *stack_pointer(void)
{
    uint32_t *sp;
    __asm__ volatile("mov %0, sp" : "=r"(sp));
    return sp;
}

static void probe_paint(uint32_t *sp)
{
    uint32_t i;
    for (i = 16U; i <= PROBE_WORDS; i++) {
        sp[-(int32_t)i] = PROBE_MARK;
    }
}

static void probe_scan(const uint32_t *sp)
{
    uint32_t i;
    for (i = PROBE_WORDS; i >= 16U; i--) {
        if (sp[-(int32_t)i] != PROBE_MARK) {
            /* bytes below the handler's sp, plus the 8-word exception frame above it */
            const uint32_t used = (i * 4U) + 32U;
            g_stack_max = (used > g_stack_max) ? used : g_stack_max;
            return;
        }
    }
}

/* The work of one interrupt, timed (or stack-probed every 64th interrupt). */
static void isr_work(void (*work)(void))
{
    uint32_t *sp = stack_pointer();
    const uint32_t before = g_task.releases;
    if ((g_irqs % 64U) == 0U) {
        probe_paint(sp);
        work();
        probe_scan(sp);
    } else {
        const uint32_t t0 = TIMER0_VALUE;
        uint32_t d;
        work();
        d = t0 - TIMER0_VALUE; /* down counter, modulo 2^32 */
        if (g_task.releases != before) {
            g_task_ticks += d;
            g_task_max = (d > g_task_max) ? d : g_task_max;
            g_timed++;
        } else {
            g_rx_ticks += d;
            g_rx_calls++;
        }
    }
    g_irqs++;
}

static void timer_work(void)
{
    (void)ecu_task_timer(&g_task);
}

static void rx_work(void)
{
    can_drv_rx_isr();
}

void SysTick_Handler(void)
{
    SYST_CSR = 0U; /* one-shot */
    isr_work(timer_work);
    g_fired = 1U;
}

void Irq0_Handler(void)
{
    isr_work(rx_work);
}

void ecu_task_can_rx(uint32_t id, uint8_t dlc, const uint8_t *data, uint32_t rx_time_us)
{
    (void)ecu_task_rx(&g_task, id, dlc, data, rx_time_us);
}

/* Let SysTick fire at every deadline before limit (inclusive unless strict). */
static void fire_due(uint32_t limit, int strict)
{
    uint32_t when;
    while (ecu_task_deadline(&g_task, &when) != 0) {
        const int32_t d = mdiff(when, limit);
        int32_t dt;
        if ((d > 0) || ((d == 0) && (strict != 0))) {
            return;
        }
        dt = mdiff(when, g_now_us);
        dt = (dt < 1) ? 1 : ((dt > 600000) ? 600000 : dt); /* 24-bit reload at 25 MHz */
        g_fired = 0U;
        SYST_RVR = ((uint32_t)dt * TICKS_PER_US) - 1U;
        SYST_CVR = 0U;
        SYST_CSR = SYST_CSR_ENABLE | SYST_CSR_TICKINT | SYST_CSR_CLKSOURCE;
        for (;;) {
            __asm__ volatile("cpsid i" ::: "memory");
            if (g_fired != 0U) {
                __asm__ volatile("cpsie i" ::: "memory");
                break;
            }
            __asm__ volatile("wfi\n\tcpsie i\n\tisb" ::: "memory");
        }
        g_now_us = when;
    }
}

static void emit_end(void)
{
    const ecu_can_counters_t *c = &g_task.can.cnt;
    uint32_t w[9];
    w[0] = c->unknown_id;
    w[1] = c->wrong_dlc;
    w[2] = c->crc_error;
    w[3] = c->repeated;
    w[4] = c->wrong_sequence;
    w[5] = c->range;
    w[6] = c->stale;
    w[7] = c->lost;
    (void)pil_vec_emit(APP_OP_COUNTERS, w, 8U);
    w[0] = g_task.releases;
    w[1] = g_task.bridged;
    w[2] = g_task.late;
    w[3] = g_task.mode_changes;
    (void)pil_vec_emit(APP_OP_TASK, w, 4U);
    w[0] = g_timed;
    w[1] = (uint32_t)(g_task_ticks & 0xFFFFFFFFU);
    w[2] = (uint32_t)(g_task_ticks >> 32);
    w[3] = g_task_max;
    w[4] = g_rx_calls;
    w[5] = (uint32_t)(g_rx_ticks & 0xFFFFFFFFU);
    w[6] = (uint32_t)(g_rx_ticks >> 32);
    w[7] = g_task.tx_errors + g_task.no_ref + g_ref_errors;
    w[8] = g_stack_max;
    (void)pil_vec_emit(APP_OP_TIMING, w, 9U);
}

static int start(const pil_rec_t *r)
{
    ecu_task_config_t c;
    if (r->n != 5U) {
        return PIL_EXIT_BAD_LEN;
    }
    c.release = r->w[0];
    c.period_us = r->w[1];
    c.bridge_us = r->w[2];
    c.phase_us = r->w[3];
    c.grid_phase_us = r->w[4];
    if (ecu_task_init(&g_task, &IO, &c, NULL) != 0) {
        return PIL_EXIT_BAD_LEN;
    }
    g_now_us = 0U;
    TIMER0_RELOAD = 0xFFFFFFFFU;
    TIMER0_VALUE = 0xFFFFFFFFU;
    TIMER0_CTRL = 1U;
    NVIC_ENABLE_IRQ0();
    return 0;
}

int pil_main(void)
{
    static pil_rec_t r;
    uint8_t d[8];
    uint32_t ticks = 0U;
    int rc = pil_vec_begin();
    if (rc != 0) {
        return rc;
    }
    for (;;) {
        rc = pil_vec_next(&r);
        if (rc <= 0) {
            return (rc == 0) ? PIL_EXIT_TRUNCATED : -rc;
        }
        if (r.op == APP_OP_START) {
            rc = start(&r);
            if (rc != 0) {
                return rc;
            }
        } else if ((r.op == APP_OP_FRAME) && (r.n == 5U)) {
            fire_due(r.w[4], 1);
            g_now_us = r.w[4];
            pil_put_le32(&d[0], r.w[2]);
            pil_put_le32(&d[4], r.w[3]);
            if (can_drv_inject(r.w[0], (uint8_t)(r.w[1] & 0xFFU), d, r.w[4]) != 0) {
                return EXIT_OVERRUN;
            }
        } else if ((r.op == APP_OP_REF) && (r.n == 5U)) {
            slot_ref_t *q = &g_refs[g_ref_head % REF_LEN];
            if ((g_ref_head - g_ref_tail) >= REF_LEN) {
                return EXIT_REF_QUEUE;
            }
            q->ref.x_d = s32(r.w[0]);
            q->ref.v_d = s32(r.w[1]);
            q->ref.a_d = s32(r.w[2]);
            q->ref.j_d = s32(r.w[3]);
            q->k = r.w[4];
            g_ref_head++;
        } else if ((r.op == APP_OP_TICK) && (r.n == 1U)) {
            fire_due(r.w[0], 0);
            ticks++;
            if ((g_task.releases != ticks) || (g_task.last_r_us != r.w[0])) {
                return EXIT_CLOCK;
            }
        } else if (r.op == APP_OP_END) {
            SYST_CSR = 0U;
            if (can_drv_flush_tx() != 0) {
                return PIL_EXIT_IO;
            }
            emit_end();
            return 0;
        } else {
            return PIL_EXIT_BAD_OP;
        }
        if (can_drv_flush_tx() != 0) {
            return PIL_EXIT_IO;
        }
    }
}
