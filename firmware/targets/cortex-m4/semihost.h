/*
 * semihost.h - ARM semihosting (bkpt 0xab on ARMv7-M) for the PIL programs under QEMU
 * (-semihosting-config enable=on,target=native).  Only what the programs need.
 *
 * All functions return what the semihosting call returns (handles >= 0 or -1; for sh_read and
 * sh_write the number of bytes NOT transferred, as the ARM specification defines).
 */
#ifndef SEMIHOST_H
#define SEMIHOST_H

#include <stdint.h>

#define SH_MODE_RB 1U /* "rb": SYS_OPEN mode 1 */
#define SH_MODE_WB 5U /* "wb": SYS_OPEN mode 5 */

/* SYS_OPEN: open name (NUL-terminated) in mode SH_MODE_*; returns a handle or -1. */
int32_t sh_open(const char *name, uint32_t mode);
/* SYS_READ: returns the number of bytes not read (0: all read; len: end of file). */
int32_t sh_read(int32_t handle, void *buf, uint32_t len);
/* SYS_WRITE: returns the number of bytes not written (0 on success). */
int32_t sh_write(int32_t handle, const void *buf, uint32_t len);
/* SYS_CLOSE: 0 or -1. */
int32_t sh_close(int32_t handle);
/* SYS_GET_CMDLINE: the command line (QEMU: its -semihosting-config arg=... values joined by
 * spaces) into buf (NUL-terminated); 0 or -1. */
int32_t sh_cmdline(char *buf, uint32_t size);
/* SYS_EXIT_EXTENDED (ADP_Stopped_ApplicationExit, code): QEMU exits with code. */
void sh_exit(int32_t code) __attribute__((noreturn));

#endif /* SEMIHOST_H */
