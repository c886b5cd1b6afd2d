/*
 * ref_sine.h - the bench's reference trajectory for the Linux virtual ECU: x_d(t) = A sin(w t),
 * w = 2 pi F, and its first three derivatives A w cos, -A w^2 sin, -A w^3 cos, at the sampling
 * instant t = k T of slot k, quantized to the formats of ecu_task_ref_t (x_d Q31 m, v_d Q29 m/s,
 * a_d Q22 m/s^2, j_d Q20 m/s^3).  The double operations are those of the Python bench
 * (ecu_emulator/bench/common.py reference(), t = slot_us * 1e-6) and the quantization is that of
 * the SIL (ecu_emulator/ecu/sil/task.py q(): round half away from zero, saturated to int32), so
 * the C ECU computes with the reference the Python ECU computes with.
 */
#ifndef REF_SINE_H
#define REF_SINE_H

#include <stdint.h>

#include "ecu_task.h"

typedef struct {
    double amplitude_m; /* A */
    double freq_hz;     /* F */
    uint32_t period_us; /* T */
} ref_sine_t;

/* round(v * 2^frac) half away from zero, saturated to int32 (NaN -> 0) */
int32_t ref_q(double v, int frac);

/* The reference of slot k (t = k T us * 1e-6 s). */
void ref_sine_at(const ref_sine_t *r, uint32_t k, ecu_task_ref_t *out);

#endif /* REF_SINE_H */
