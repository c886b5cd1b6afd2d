/* pil_vec.c - reading and writing PIL vector files (pil_vec.h). */
#include "pil_vec.h"

#include "pil_io.h"

uint32_t pil_le32(const uint8_t b[4])
{
    return (uint32_t)b[0] | ((uint32_t)b[1] << 8) | ((uint32_t)b[2] << 16) | ((uint32_t)b[3] << 24);
}

void pil_put_le32(uint8_t b[4], uint32_t v)
{
    b[0] = (uint8_t)(v & 0xFFU);
    b[1] = (uint8_t)((v >> 8) & 0xFFU);
    b[2] = (uint8_t)((v >> 16) & 0xFFU);
    b[3] = (uint8_t)((v >> 24) & 0xFFU);
}

static int put_header(const char magic[5])
{
    uint8_t h[8];
    uint32_t i;
    for (i = 0U; i < 4U; i++) {
        h[i] = (uint8_t)magic[i];
    }
    pil_put_le32(&h[4], PIL_VEC_VERSION);
    return pil_out(h, 8U);
}

int pil_vec_read_header(void)
{
    static const char magic[5] = PIL_VEC_MAGIC_IN;
    uint8_t h[8];
    uint32_t i;
    if (pil_in(h, 8U) != 8U) {
        return PIL_EXIT_TRUNCATED;
    }
    for (i = 0U; i < 4U; i++) {
        if (h[i] != (uint8_t)magic[i]) {
            return PIL_EXIT_BAD_HEADER;
        }
    }
    return (pil_le32(&h[4]) == PIL_VEC_VERSION) ? 0 : PIL_EXIT_BAD_HEADER;
}

int pil_vec_write_header(void)
{
    return put_header(PIL_VEC_MAGIC_OUT);
}

int pil_vec_begin(void)
{
    int rc = pil_vec_read_header();
    if ((rc == 0) && (pil_vec_write_header() != 0)) {
        rc = PIL_EXIT_IO;
    }
    return rc;
}

int pil_vec_next(pil_rec_t *r)
{
    uint8_t h[4];
    uint8_t b[4];
    uint32_t len;
    uint32_t i;
    const uint32_t got = pil_in(h, 4U);
    if (got == 0U) {
        return 0;
    }
    if (got != 4U) {
        return -PIL_EXIT_TRUNCATED;
    }
    len = (uint32_t)h[2] | ((uint32_t)h[3] << 8);
    if (((len % 4U) != 0U) || ((len / 4U) > PIL_VEC_MAX_WORDS) || (h[1] != 0U)) {
        return -PIL_EXIT_BAD_LEN;
    }
    r->op = h[0];
    r->n = (uint8_t)(len / 4U);
    for (i = 0U; i < r->n; i++) {
        if (pil_in(b, 4U) != 4U) {
            return -PIL_EXIT_TRUNCATED;
        }
        r->w[i] = pil_le32(b);
    }
    return 1;
}

int pil_vec_emit(uint8_t op, const uint32_t *w, uint32_t n)
{
    uint8_t h[4];
    uint8_t b[4];
    uint32_t i;
    h[0] = op;
    h[1] = 0U;
    h[2] = (uint8_t)((n * 4U) & 0xFFU);
    h[3] = (uint8_t)(((n * 4U) >> 8) & 0xFFU);
    if (pil_out(h, 4U) != 0) {
        return -1;
    }
    for (i = 0U; i < n; i++) {
        pil_put_le32(b, w[i]);
        if (pil_out(b, 4U) != 0) {
            return -1;
        }
    }
    return 0;
}
