/*
 * mps2_an386.ld - memory map of QEMU's `mps2-an386` board (Cortex-M4, ARM AN386 FPGA image).
 *
 * QEMU (hw/arm/mps2.c) gives this board 4 MiB of ZBT SSRAM1 at 0x00000000 (used here as the
 * read-only "FLASH": vector table, code, constants, the load image of .data) and 4 MiB of ZBT
 * SSRAM2/3 at 0x20000000 (RAM: .data, .bss, stack).  A real part has far less; the image sizes
 * the budget reports are those of the sections below, not of these regions.
 */
MEMORY
{
    FLASH (rx)  : ORIGIN = 0x00000000, LENGTH = 4M
    RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}

STACK_SIZE = 0x4000;   /* 16 KiB main stack (the replayer's I/O buffers live in .bss, not here) */

ENTRY(Reset_Handler)

SECTIONS
{
    .text :
    {
        KEEP(*(.isr_vector))
        *(.text .text.*)
        *(.rodata .rodata.*)
        . = ALIGN(4);
    } > FLASH

    .ARM.exidx :
    {
        *(.ARM.exidx* .gnu.linkonce.armexidx.*)
    } > FLASH

    . = ALIGN(4);
    __data_load = .;

    .data : AT(__data_load)
    {
        __data_start = .;
        *(.data .data.*)
        . = ALIGN(4);
        __data_end = .;
    } > RAM

    .bss (NOLOAD) :
    {
        __bss_start = .;
        *(.bss .bss.* COMMON)
        . = ALIGN(4);
        __bss_end = .;
    } > RAM

    .stack (NOLOAD) :
    {
        . = ALIGN(8);
        __stack_limit = .;
        . = . + STACK_SIZE;
        __stack_top = .;
    } > RAM
}
