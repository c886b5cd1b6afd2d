/*
 * systick.h - the Cortex-M SysTick timer (ARMv7-M architecture registers, no vendor header).
 * QEMU clocks it for mps2-an386 from the 25 MHz system clock (CSR.CLKSOURCE = 1).
 */
#ifndef SYSTICK_H
#define SYSTICK_H

#include <stdint.h>

#define SYST_CSR (*(volatile uint32_t *)0xE000E010U) /* control and status */
#define SYST_RVR (*(volatile uint32_t *)0xE000E014U) /* reload value (24 bits) */
#define SYST_CVR (*(volatile uint32_t *)0xE000E018U) /* current value, counts down */
#define SYST_CSR_ENABLE 0x1U
#define SYST_CSR_TICKINT 0x2U
#define SYST_CSR_CLKSOURCE 0x4U /* processor clock */
#define SYST_MASK 0x00FFFFFFU

#define SYSCLK_HZ 25000000U /* mps2-an386 system clock (QEMU: SYSCLK_FRQ) */

#endif /* SYSTICK_H */
