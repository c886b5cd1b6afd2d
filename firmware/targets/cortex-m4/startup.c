/*
 * startup.c - reset and exception vectors for a Cortex-M4 (QEMU mps2-an386), no vendor code.
 *
 * Reset_Handler copies .data from its load address in FLASH, zeroes .bss, calls main() and
 * ends the program through semihosting SYS_EXIT_EXTENDED with main's return value (QEMU then
 * exits with that code).  Faults end the program with exit code 0x70 + the exception number
 * (HardFault 3 -> 115), so a fault in CI is a failing run, never a hang.  SysTick and the
 * external interrupt used by the application skeleton are weak aliases a program overrides.
 */
#include <stdint.h>

#include "semihost.h"

extern uint32_t __data_load;
extern uint32_t __data_start;
extern uint32_t __data_end;
extern uint32_t __bss_start;
extern uint32_t __bss_end;
extern uint32_t __stack_top;

int main(void);
void Reset_Handler(void);
void Default_Handler(void);
void SysTick_Handler(void) __attribute__((weak, alias("Default_Handler")));
void PendSV_Handler(void) __attribute__((weak, alias("Default_Handler")));
void SVC_Handler(void) __attribute__((weak, alias("Default_Handler")));
void Irq0_Handler(void) __attribute__((weak, alias("Default_Handler")));

/* Exception number of the active handler (IPSR), 0 in thread mode. */
static uint32_t active_exception(void)
{
    uint32_t ipsr;
    __asm__ volatile("mrs %0, ipsr" : "=r"(ipsr));
    return ipsr & 0x1FFU;
}

void Default_Handler(void)
{
    sh_exit(0x70 + (int32_t)active_exception());
}

typedef void (*vector_t)(void);

/* 16 system vectors + 32 external interrupts (the AN386 has 32; only IRQ 0 is used here). */
__attribute__((section(".isr_vector"), used)) static const vector_t vectors[48] = {
    (vector_t)(uintptr_t)&__stack_top, /* initial main stack pointer */
    Reset_Handler,
    Default_Handler, /* NMI */
    Default_Handler, /* HardFault */
    Default_Handler, /* MemManage */
    Default_Handler, /* BusFault */
    Default_Handler, /* UsageFault */
    0, 0, 0, 0,
    SVC_Handler,
    Default_Handler, /* DebugMon */
    0,
    PendSV_Handler,
    SysTick_Handler,
    Irq0_Handler, /* IRQ 0: the CAN receive interrupt of the application skeleton */
    Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
    Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
    Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
    Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
    Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
    Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
    Default_Handler,
};

void Reset_Handler(void)
{
    const uint32_t *src = &__data_load;
    uint32_t *dst;
    for (dst = &__data_start; dst < &__data_end; dst++) {
        *dst = *src;
        src++;
    }
    for (dst = &__bss_start; dst < &__bss_end; dst++) {
        *dst = 0U;
    }
    sh_exit(main());
}
