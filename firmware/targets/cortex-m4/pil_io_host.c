/* pil_io_host.c - pil_io.h on a host (stdio): ./prog IN OUT */
#include <stdio.h>

#include "pil_io.h"

static FILE *g_in;
static FILE *g_out;
static int g_err;

uint32_t pil_in(void *buf, uint32_t n)
{
    return (uint32_t)fread(buf, 1U, (size_t)n, g_in);
}

int pil_out(const void *buf, uint32_t n)
{
    if (fwrite(buf, 1U, (size_t)n, g_out) != (size_t)n) {
        g_err = 1;
        return -1;
    }
    return 0;
}

int main(int argc, char **argv)
{
    int rc;
    if (argc != 3) {
        (void)fprintf(stderr, "usage: %s IN OUT\n", argv[0]);
        return PIL_EXIT_IO;
    }
    g_in = fopen(argv[1], "rb");
    if (g_in == NULL) {
        (void)fprintf(stderr, "%s: cannot open %s\n", argv[0], argv[1]);
        return PIL_EXIT_IO;
    }
    g_out = fopen(argv[2], "wb");
    if (g_out == NULL) {
        (void)fprintf(stderr, "%s: cannot create %s\n", argv[0], argv[2]);
        (void)fclose(g_in);
        return PIL_EXIT_IO;
    }
    rc = pil_main();
    (void)fclose(g_in);
    if (fclose(g_out) != 0) {
        g_err = 1;
    }
    return (g_err != 0) ? PIL_EXIT_IO : rc;
}
