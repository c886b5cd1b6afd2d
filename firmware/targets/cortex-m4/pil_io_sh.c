/*
 * pil_io_sh.c - pil_io.h on the target through semihosting.  The command line is
 * "PROG IN OUT" (QEMU's -semihosting-config arg= values); the streams are buffered in 4 KiB
 * blocks so that a run makes few semihosting calls.
 */
#include <stdint.h>

#include "pil_io.h"
#include "semihost.h"

#define BLOCK 4096U

static uint8_t g_ibuf[BLOCK];
static uint32_t g_ipos;
static uint32_t g_ilen;
static uint8_t g_obuf[BLOCK];
static uint32_t g_olen;
static int32_t g_in = -1;
static int32_t g_out = -1;
static int g_err;

static void refill(void)
{
    const int32_t left = sh_read(g_in, g_ibuf, BLOCK);
    g_ipos = 0U;
    g_ilen = ((left >= 0) && ((uint32_t)left <= BLOCK)) ? (BLOCK - (uint32_t)left) : 0U;
}

uint32_t pil_in(void *buf, uint32_t n)
{
    uint8_t *dst = (uint8_t *)buf;
    uint32_t got = 0U;
    while (got < n) {
        if (g_ipos == g_ilen) {
            refill();
            if (g_ilen == 0U) {
                break;
            }
        }
        dst[got] = g_ibuf[g_ipos];
        got++;
        g_ipos++;
    }
    return got;
}

static void flush(void)
{
    if ((g_olen > 0U) && (sh_write(g_out, g_obuf, g_olen) != 0)) {
        g_err = 1;
    }
    g_olen = 0U;
}

int pil_out(const void *buf, uint32_t n)
{
    const uint8_t *src = (const uint8_t *)buf;
    uint32_t i;
    for (i = 0U; i < n; i++) {
        if (g_olen == BLOCK) {
            flush();
        }
        g_obuf[g_olen] = src[i];
        g_olen++;
    }
    return (g_err != 0) ? -1 : 0;
}

/* Split "PROG IN OUT" in place; returns 0 when there are exactly three words. */
static int split3(char *s, char *w[3])
{
    uint32_t n = 0U;
    uint32_t i = 0U;
    while ((s[i] != '\0') && (n < 4U)) {
        while (s[i] == ' ') {
            s[i] = '\0';
            i++;
        }
        if (s[i] == '\0') {
            break;
        }
        if (n < 3U) {
            w[n] = &s[i];
        }
        n++;
        while ((s[i] != ' ') && (s[i] != '\0')) {
            i++;
        }
    }
    return (n == 3U) ? 0 : -1;
}

int main(void)
{
    static char cmd[512];
    char *w[3];
    int rc;
    if ((sh_cmdline(cmd, (uint32_t)sizeof(cmd)) != 0) || (split3(cmd, w) != 0)) {
        return PIL_EXIT_IO;
    }
    g_in = sh_open(w[1], SH_MODE_RB);
    g_out = sh_open(w[2], SH_MODE_WB);
    if ((g_in < 0) || (g_out < 0)) {
        return PIL_EXIT_IO;
    }
    rc = pil_main();
    flush();
    (void)sh_close(g_in);
    (void)sh_close(g_out);
    return (g_err != 0) ? PIL_EXIT_IO : rc;
}
