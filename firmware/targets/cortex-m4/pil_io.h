/*
 * pil_io.h - the byte streams of the PIL programs (replayer, budget, application skeleton):
 * one input file and one output file, named on the command line:
 *
 *     host:  ./pil_replay IN OUT                                  (stdio, pil_io_host.c)
 *     QEMU:  -semihosting-config enable=on,target=native,arg=pil,arg=IN,arg=OUT
 *                                                                  (semihosting, pil_io_sh.c)
 *
 * Each program defines pil_main(); the platform's main() opens the files, calls it, flushes the
 * output and returns pil_main's value as the exit code (QEMU: SYS_EXIT_EXTENDED).  A file that
 * cannot be opened or written is exit code PIL_EXIT_IO.
 */
#ifndef PIL_IO_H
#define PIL_IO_H

#include <stdint.h>

#define PIL_EXIT_IO 2 /* a file could not be opened, read or written */

/* The program proper; its return value is the exit code. */
int pil_main(void);

/* Read up to n bytes of the input; returns the number read (< n only at the end of the file). */
uint32_t pil_in(void *buf, uint32_t n);

/* Append n bytes to the output; returns 0, or -1 on a write error (then exit PIL_EXIT_IO). */
int pil_out(const void *buf, uint32_t n);

#endif /* PIL_IO_H */
