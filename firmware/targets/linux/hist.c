/* hist.c - hist.h */
#include "hist.h"

#include <math.h>
#include <string.h>

void hist_reset(hist_t *h)
{
    memset(h, 0, sizeof *h);
}

void hist_add(hist_t *h, int64_t ns)
{
    const int64_t v = (ns < 0) ? 0 : ns;
    const int64_t us = v / 1000;
    const uint32_t b = (us >= (int64_t)(HIST_BINS - 1U)) ? (HIST_BINS - 1U) : (uint32_t)us;
    if (h->bin[b] < UINT32_MAX) {
        h->bin[b]++;
    }
    if ((h->n == 0U) || (v > h->max_ns)) {
        h->max_ns = v;
    }
    h->n++;
}

double hist_quantile_us(const hist_t *h, double q)
{
    uint64_t rank;
    uint64_t seen = 0U;
    uint32_t b;
    if (h->n == 0U) {
        return 0.0;
    }
    rank = (uint64_t)ceil(q * (double)h->n);
    rank = (rank < 1U) ? 1U : ((rank > h->n) ? h->n : rank);
    for (b = 0U; b < HIST_BINS; b++) {
        seen += h->bin[b];
        if (seen >= rank) {
            break;
        }
    }
    if (b >= (HIST_BINS - 1U)) {
        return hist_max_us(h);
    }
    return (double)b;
}

double hist_max_us(const hist_t *h)
{
    return (h->n == 0U) ? 0.0 : ((double)h->max_ns / 1000.0);
}
