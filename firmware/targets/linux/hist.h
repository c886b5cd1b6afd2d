/*
 * hist.h - fixed-size histogram of durations (latency, execution time, lateness) for the Linux
 * virtual ECU: 1 us bins from 0 to HIST_BINS - 1 us, the last bin holds everything longer; the
 * count and the exact maximum are kept beside it.  No heap: the bins are in the caller's struct.
 * Percentiles are nearest-rank on the bins, so they are whole microseconds rounded down (the
 * bin's lower edge); a percentile in the overflow bin reads as the maximum.
 */
#ifndef HIST_H
#define HIST_H

#include <stdint.h>

#define HIST_BINS 100000U /* 0 .. 99.999 ms in 1 us bins */

typedef struct {
    uint32_t bin[HIST_BINS];
    uint64_t n;
    int64_t max_ns;
} hist_t;

void hist_reset(hist_t *h);

/* One duration in ns (negative ones count as 0). */
void hist_add(hist_t *h, int64_t ns);

/* The q-quantile (0 < q <= 1) in whole us, nearest rank; 0 when empty. */
double hist_quantile_us(const hist_t *h, double q);

/* The largest duration in us (exact); 0 when empty. */
double hist_max_us(const hist_t *h);

#endif /* HIST_H */
