/* ref_sine.c - ref_sine.h */
#include "ref_sine.h"

#include <math.h>

int32_t ref_q(double v, int frac)
{
    const double s = ldexp(v, frac); /* exact: a power-of-two scaling */
    if ((s > -2147483648.5) && (s < 2147483647.5)) {
        return (int32_t)((s >= 0.0) ? floor(s + 0.5) : -floor(0.5 - s));
    }
    if (isnan(s)) {
        return 0;
    }
    return (s > 0.0) ? INT32_MAX : INT32_MIN;
}

void ref_sine_at(const ref_sine_t *r, uint32_t k, ecu_task_ref_t *out)
{
    const double t = (double)((uint64_t)k * (uint64_t)r->period_us) * 1e-6;
    const double a = r->amplitude_m;
    const double w = 2.0 * M_PI * r->freq_hz;
    const double s = sin(w * t);
    const double c = cos(w * t);
    out->x_d = ref_q(a * s, 31);
    out->v_d = ref_q(a * w * c, 29);
    out->a_d = ref_q(-a * w * w * s, 22);
    out->j_d = ref_q(-a * w * w * w * c, 20);
}
