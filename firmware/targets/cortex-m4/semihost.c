/* semihost.c - see semihost.h. */
#include "semihost.h"

#define SYS_OPEN 0x01U
#define SYS_CLOSE 0x02U
#define SYS_WRITE 0x05U
#define SYS_READ 0x06U
#define SYS_FLEN 0x0CU
#define SYS_GET_CMDLINE 0x15U
#define SYS_EXIT_EXTENDED 0x20U
#define ADP_STOPPED_APPLICATION_EXIT 0x20026U

/* r0 = operation, r1 = pointer to the parameter block; result in r0. */
static int32_t sh_call(uint32_t op, void *args)
{
    register uint32_t r0 __asm__("r0") = op;
    register void *r1 __asm__("r1") = args;
    __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
    return (int32_t)r0;
}

static uint32_t str_len(const char *s)
{
    uint32_t n = 0U;
    while (s[n] != '\0') {
        n++;
    }
    return n;
}

int32_t sh_open(const char *name, uint32_t mode)
{
    uint32_t a[3];
    a[0] = (uint32_t)(uintptr_t)name;
    a[1] = mode;
    a[2] = str_len(name);
    return sh_call(SYS_OPEN, a);
}

int32_t sh_read(int32_t handle, void *buf, uint32_t len)
{
    uint32_t a[3];
    a[0] = (uint32_t)handle;
    a[1] = (uint32_t)(uintptr_t)buf;
    a[2] = len;
    return sh_call(SYS_READ, a);
}

int32_t sh_write(int32_t handle, const void *buf, uint32_t len)
{
    uint32_t a[3];
    a[0] = (uint32_t)handle;
    a[1] = (uint32_t)(uintptr_t)buf;
    a[2] = len;
    return sh_call(SYS_WRITE, a);
}

int32_t sh_close(int32_t handle)
{
    uint32_t a[1];
    a[0] = (uint32_t)handle;
    return sh_call(SYS_CLOSE, a);
}

int32_t sh_cmdline(char *buf, uint32_t size)
{
    uint32_t a[2];
    a[0] = (uint32_t)(uintptr_t)buf;
    a[1] = size;
    return sh_call(SYS_GET_CMDLINE, a);
}

void sh_exit(int32_t code)
{
    uint32_t a[2];
    a[0] = ADP_STOPPED_APPLICATION_EXIT;
    a[1] = (uint32_t)code;
    (void)sh_call(SYS_EXIT_EXTENDED, a);
    for (;;) {
    }
}
