/*
 * main.c - the integration skeleton on mps2-an386 under QEMU: SysTick releases the ECU task at
 * 1 kHz, IRQ 0 is the CAN receive interrupt (can_drv_file.c), both at the same priority.
 *
 * The stimulus file (README.md, "Application skeleton") holds what the bus and the application
 * delivered in a timer-released SIL run: received frames with their time stamps, the release
 * instants and the reference of every step.  main() feeds the frames to the driver in file order
 * and waits (WFI) for each release; the SysTick handler keeps the task clock
 * (now = phase + n * period) and the file's release instant must equal it.
 * Output: the transmitted frames (app_tx), the CAN layer's counters (app_counters), and the
 * SysTick ticks spent in the task and in the receive interrupt and the task's stack high-water
 * (app_timing: with -icount shift=3 one tick is 5 instructions; not compared, reported by the
 * budget).
 * Exit codes: pil_vec.h's, and 7 a release instant that differs from the task clock, 8 a
 * release that came before its frames were delivered, 9 a reference queue overflow.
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
#define EXIT_CLOCK 7
#define EXIT_OVERRUN 8
#define EXIT_REF_QUEUE 9
#define REF_LEN 4U
#define NVIC_ISER0 (*(volatile uint32_t *)0xE000E100U) /* set-enable, IRQ 0..31 */
#define NVIC_ENABLE_IRQ0() (NVIC_ISER0 = 1U)

static ecu_task_ref_t g_refs[REF_LEN];
static uint32_t g_ref_head;
static uint32_t g_ref_tail;
static volatile uint32_t g_ticks;
static uint32_t g_phase_us;
static uint32_t g_period_us;
static volatile uint32_t g_last_release_us;
static uint64_t g_task_ticks;
static uint32_t g_task_max;
static uint64_t g_rx_ticks;
static uint32_t g_rx_calls;
static uint32_t g_timed;

static int32_t s32(uint32_t w)
{
    return (w <= 0x7FFFFFFFU) ? (int32_t)w : (int32_t)(w - 0x80000000U) - 0x7FFFFFFF - 1;
}

static int app_reference(uint32_t now_us, ecu_task_ref_t *ref)
{
    (void)now_us;
    if (g_ref_tail == g_ref_head) {
        return -1;
    }
    *ref = g_refs[g_ref_tail % REF_LEN];
    g_ref_tail++;
    return 0;
}

static const ecu_task_io_t IO = {can_drv_send, app_reference};

void SysTick_Handler(void);
void Irq0_Handler(void);

/* Stack high-water of the task, every 64th release (outside the timed part): paint the words
 * below the handler's stack pointer, run the task, find the deepest word it overwrote. */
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

static void release(uint32_t now)
{
    ecu_task_release(now);
}

void SysTick_Handler(void)
{
    uint32_t *sp = stack_pointer();
    const int probe = ((g_ticks % 64U) == 0U) ? 1 : 0;
    uint32_t t0;
    uint32_t t1;
    uint32_t d;
    const uint32_t now = g_phase_us + (g_ticks * g_period_us);
    if (probe != 0) {
        probe_paint(sp);
        release(now);
        probe_scan(sp);
    } else {
        t0 = SYST_CVR;
        release(now);
        g_last_release_us = now;
        t1 = SYST_CVR;
        d = (t0 >= t1) ? (t0 - t1) : ((t0 + SYST_RVR + 1U) - t1); /* the counter reloaded */
        g_task_ticks += d;
        g_task_max = (d > g_task_max) ? d : g_task_max;
        g_timed++;
    }
    g_last_release_us = now;
    g_ticks = g_ticks + 1U;
}

void Irq0_Handler(void)
{
    const uint32_t t0 = SYST_CVR;
    uint32_t t1;
    can_drv_rx_isr();
    t1 = SYST_CVR;
    g_rx_ticks += (t0 >= t1) ? (t0 - t1) : ((t0 + SYST_RVR + 1U) - t1);
    g_rx_calls++;
}

static void wait_release(uint32_t target)
{
    for (;;) {
        __asm__ volatile("cpsid i" ::: "memory");
        if (g_ticks >= target) {
            __asm__ volatile("cpsie i" ::: "memory");
            return;
        }
        __asm__ volatile("wfi\n\tcpsie i\n\tisb" ::: "memory");
    }
}

static void emit_end(void)
{
    const ecu_can_counters_t *c = &ecu_task_state()->can.cnt;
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
    w[0] = g_timed;
    w[1] = (uint32_t)(g_task_ticks & 0xFFFFFFFFU);
    w[2] = (uint32_t)(g_task_ticks >> 32);
    w[3] = g_task_max;
    w[4] = g_rx_calls;
    w[5] = (uint32_t)(g_rx_ticks & 0xFFFFFFFFU);
    w[6] = (uint32_t)(g_rx_ticks >> 32);
    w[7] = ecu_task_state()->tx_errors + ecu_task_state()->no_ref;
    w[8] = g_stack_max;
    (void)pil_vec_emit(APP_OP_TIMING, w, 9U);
}

int pil_main(void)
{
    static pil_rec_t r;
    uint8_t d[8];
    uint32_t released = 0U;
    int rc = pil_vec_read_header();
    if (rc != 0) {
        return rc;
    }
    if (pil_vec_write_header() != 0) {
        return PIL_EXIT_IO;
    }
    for (;;) {
        rc = pil_vec_next(&r);
        if (rc <= 0) {
            return (rc == 0) ? PIL_EXIT_TRUNCATED : -rc;
        }
        if (r.op == APP_OP_START) {
            g_phase_us = r.w[0];
            g_period_us = r.w[1];
            if ((r.n != 2U) || (ecu_task_init(&IO) != 0)) {
                return PIL_EXIT_BAD_LEN;
            }
            NVIC_ENABLE_IRQ0();
            SYST_RVR = (SYSCLK_HZ / 1000000U) * g_period_us - 1U;
            SYST_CVR = 0U;
            SYST_CSR = SYST_CSR_ENABLE | SYST_CSR_TICKINT | SYST_CSR_CLKSOURCE;
        } else if ((r.op == APP_OP_FRAME) && (r.n == 5U)) {
            if (g_ticks != released) {
                return EXIT_OVERRUN;
            }
            pil_put_le32(&d[0], r.w[2]);
            pil_put_le32(&d[4], r.w[3]);
            if (can_drv_inject(r.w[0], (uint8_t)(r.w[1] & 0xFFU), d, r.w[4]) != 0) {
                return EXIT_OVERRUN;
            }
        } else if ((r.op == APP_OP_REF) && (r.n == 5U)) {
            if ((g_ref_head - g_ref_tail) >= REF_LEN) {
                return EXIT_REF_QUEUE;
            }
            g_refs[g_ref_head % REF_LEN].x_d = s32(r.w[0]);
            g_refs[g_ref_head % REF_LEN].v_d = s32(r.w[1]);
            g_refs[g_ref_head % REF_LEN].a_d = s32(r.w[2]);
            g_refs[g_ref_head % REF_LEN].j_d = s32(r.w[3]);
            g_refs[g_ref_head % REF_LEN].tick = r.w[4];
            g_ref_head++;
        } else if ((r.op == APP_OP_TICK) && (r.n == 1U)) {
            if (g_ticks != released) {
                return EXIT_OVERRUN;
            }
            released++;
            wait_release(released);
            if (can_drv_flush_tx() != 0) {
                return PIL_EXIT_IO;
            }
            if ((g_ticks != released) || (g_last_release_us != r.w[0])) {
                return (g_ticks != released) ? EXIT_OVERRUN : EXIT_CLOCK;
            }
        } else if (r.op == APP_OP_END) {
            SYST_CSR = 0U;
            emit_end();
            return 0;
        } else {
            return PIL_EXIT_BAD_OP;
        }
    }
}
