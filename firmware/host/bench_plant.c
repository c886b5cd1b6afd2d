/**
 * @file bench_plant.c
 *
 * @brief RK4 of the plant, the twin of plant_sim/plant.py (see bench_plant.h). Every expression
 *        is Python's, evaluated left to right as Python does; nothing may be reassociated or
 *        contracted (no -ffast-math; firmware/Makefile builds host/ with -ffp-contract=off).
 */

#include "bench_plant.h"

#include <math.h>
#include <stddef.h>

/* math.pi (the double nearest pi) */
static const double PI = 3.141592653589793;
/* Noise.value's 1e-9 */
static const double NOISE_EPS = 1e-9;

/* node i of a profile of count nodes at t, i < count; depth: the sums above node i */
static int32_t node_value(const bench_profile_t *nodes, uint32_t count, uint32_t i, uint32_t depth,
                          double t, double *value)
{
    const bench_profile_t *q = &nodes[i];
    switch (q->kind)
    {
        case BENCH_PROFILE_ZERO:
            *value = 0.0;
            return BENCH_PROFILE_OK;
        case BENCH_PROFILE_STEP:
            *value = (q->t_on <= t && t < q->t_off) ? q->amplitude : 0.0;
            return BENCH_PROFILE_OK;
        case BENCH_PROFILE_SINE:
        {
            double x = ((2.0 * PI) * q->freq_hz) * t + q->phase;
            if (isinf(x))
            {
                return BENCH_PROFILE_DOMAIN; /* math.sin(inf): ValueError */
            }
            *value = q->amplitude * sin(x);
            return BENCH_PROFILE_OK;
        }
        case BENCH_PROFILE_NOISE:
        {
            if (q->samples == NULL || q->n_samples == 0u || !(q->hold > 0.0))
            {
                return BENCH_PROFILE_MALFORMED; /* (Noise refuses hold <= 0) */
            }
            double k = t / q->hold + NOISE_EPS;
            if (!isfinite(k))
            {
                return BENCH_PROFILE_DOMAIN; /* int(nan), int(inf): ValueError, OverflowError */
            }
            if (k <= -1.0)
            {
                *value = 0.0; /* int(k) < 0 */
            }
            else if (k >= (double)q->n_samples)
            {
                *value = q->samples[q->n_samples - 1u]; /* int(k) >= n_samples */
            }
            else
            {
                /* int(k) in [0, n_samples): k in (-1, n_samples), truncated toward zero */
                *value = q->samples[(k > 0.0) ? (uint32_t)k : 0u];
            }
            return BENCH_PROFILE_OK;
        }
        case BENCH_PROFILE_SUM:
        {
            if (depth >= BENCH_PROFILE_MAX_DEPTH)
            {
                return BENCH_PROFILE_MALFORMED;
            }
            double acc = 0.0;
            uint32_t prev = i;
            for (uint32_t j = q->first; j != 0u; j = nodes[j].next)
            {
                if (j <= prev || j >= count)
                {
                    return BENCH_PROFILE_MALFORMED; /* out of order: no cycle is possible */
                }
                double v;
                int32_t r = node_value(nodes, count, j, depth + 1u, t, &v);
                if (r != BENCH_PROFILE_OK)
                {
                    return r;
                }
                acc += v;
                prev = j;
            }
            *value = acc;
            return BENCH_PROFILE_OK;
        }
        default:
            return BENCH_PROFILE_MALFORMED;
    }
}

int32_t bench_profile_value(const bench_profile_t *nodes, uint32_t count, double t, double *value)
{
    if (nodes == NULL || count == 0u || value == NULL)
    {
        return BENCH_PROFILE_MALFORMED;
    }
    return node_value(nodes, count, 0u, 0u, t, value);
}

/* F_f into *f and the jerk disturbance into *j at t, each only where d has that profile */
static int32_t dist_at(const bench_disturbances_t *d, double t, double *f, double *j)
{
    int32_t r = BENCH_PROFILE_OK;
    if (d->force != NULL)
    {
        r = bench_profile_value(d->force, d->n_force, t, f);
    }
    if (r == BENCH_PROFILE_OK && d->jerk != NULL)
    {
        r = bench_profile_value(d->jerk, d->n_jerk, t, j);
    }
    return r;
}

static double ssqrt(double d)
{
    return (d >= 0.0) ? sqrt(d) : -sqrt(-d);
}

/* Plant.rhs; f = F_f(t) (0.0 without a force), j = jerk(t) or NULL */
static void rhs(const bench_plant_t *p, const double *s, double u_cmd, double f, const double *j,
                double *out)
{
    double x = s[0], v = s[1], Pp = s[2], Pr = s[3], i_sv = s[4];
    double u, di;
    if (p->tau > 0.0)
    {
        u = i_sv;
        double lo = (-p->umax > u_cmd) ? -p->umax : u_cmd; /* max(u_cmd, -umax) */
        double c = (p->umax < lo) ? p->umax : lo;          /* min(., umax) */
        di = (c - i_sv) / p->tau;
    }
    else
    {
        u = (-p->umax <= u_cmd && u_cmd <= p->umax) ? u_cmd : copysign(p->umax, u_cmd);
        di = 0.0;
    }
    double kq_u = p->kq * u;
    double d1, d2;
    if (u >= 0.0)
    {
        d1 = p->Ps - Pp;
        d2 = Pr - p->P0;
    }
    else
    {
        d1 = Pp - p->P0;
        d2 = p->Ps - Pr;
    }
    double Qp = kq_u * ssqrt(d1);
    double Qr = kq_u * ssqrt(d2);
    double q_li = (p->remark2 != 0) ? p->c_li * (Pp * p->Ap - Pr * p->Ar) : p->cip * (Pp - Pr);
    double dv = ((((Pp * p->Ap) - (Pr * p->Ar)) - p->mg) - (p->B * v) - f) * p->inv_m;
    double dPp = (p->be / (p->Vp0 + p->Ap * x)) * ((((-p->Ap) * v) - q_li) + Qp);
    if (j != 0)
    {
        dPp += p->jerk_flow * *j;
    }
    double dPr = (p->be / (p->Vr0 - p->Ar * x)) * ((((p->Ar * v) + q_li) - (p->cep * Pr)) - Qr);
    out[0] = v;
    out[1] = dv;
    out[2] = dPp;
    out[3] = dPr;
    out[4] = di;
}

void bench_plant_rhs(const bench_plant_t *p, const double *s, double u_cmd, double force,
                     const double *jerk, double *out)
{
    rhs(p, s, u_cmd, force, jerk, out);
}

int32_t bench_plant_rhs_dist(const bench_plant_t *p, const bench_disturbances_t *d, double t,
                             const double *s, double u_cmd, double *out)
{
    double f = 0.0; /* Plant subtracts 0.0 without a force */
    double j = 0.0;
    int32_t r = dist_at(d, t, &f, &j);
    if (r == BENCH_PROFILE_OK)
    {
        rhs(p, s, u_cmd, f, (d->jerk != NULL) ? &j : NULL, out);
    }
    return r;
}

/* One RK4 step of Plant.advance on s, in place: f holds F_f at t_j, t_j + h/2 and t_j + h (NULL:
   no force), j the jerk disturbance at the same times (NULL: none); k1 receives the first stage */
static void rk4_step(const bench_plant_t *p, double *s, double u_cmd, double h, const double *f,
                     const double *j, double *k1)
{
    double h2 = 0.5 * h;
    double h6 = h / 6.0;
    double k2[5], k3[5], k4[5], y[5];
    rhs(p, s, u_cmd, (f != NULL) ? f[0] : 0.0, (j != NULL) ? &j[0] : NULL, k1);
    for (uint32_t i = 0u; i < 5u; i++)
    {
        y[i] = s[i] + h2 * k1[i];
    }
    rhs(p, y, u_cmd, (f != NULL) ? f[1] : 0.0, (j != NULL) ? &j[1] : NULL, k2);
    for (uint32_t i = 0u; i < 5u; i++)
    {
        y[i] = s[i] + h2 * k2[i];
    }
    rhs(p, y, u_cmd, (f != NULL) ? f[1] : 0.0, (j != NULL) ? &j[1] : NULL, k3);
    for (uint32_t i = 0u; i < 5u; i++)
    {
        y[i] = s[i] + h * k3[i];
    }
    rhs(p, y, u_cmd, (f != NULL) ? f[2] : 0.0, (j != NULL) ? &j[2] : NULL, k4);
    for (uint32_t i = 0u; i < 5u; i++)
    {
        s[i] = s[i] + h6 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
    }
}

void bench_plant_rk4(const bench_plant_t *p, double *s, double u_cmd, double h, uint32_t n,
                     const double *force, const double *jerk, double *start_rate)
{
    double k1[5];
    for (uint32_t step = 0u; step < n; step++)
    {
        uint32_t i0 = 2u * step; /* t_j, t_j + h/2, t_(j+1) */
        rk4_step(p, s, u_cmd, h, (force != NULL) ? &force[i0] : NULL,
                 (jerk != NULL) ? &jerk[i0] : NULL, k1);
        if (step == 0u)
        {
            for (uint32_t i = 0u; i < 5u; i++)
            {
                start_rate[i] = k1[i];
            }
        }
    }
}

int32_t bench_plant_rk4_dist(const bench_plant_t *p, const bench_disturbances_t *d, double *s,
                             double *t, double u_cmd, double h, uint32_t n, double *start_rate)
{
    if (n == 0u)
    {
        return BENCH_PROFILE_OK;
    }
    double h2 = 0.5 * h;
    double x[5], k1[5], rate0[5];
    double f[3] = {0.0, 0.0, 0.0}; /* at t_j, t_j + h/2, t_(j+1) */
    double j[3] = {0.0, 0.0, 0.0};
    const double *fp = (d->force != NULL) ? f : NULL;
    const double *jp = (d->jerk != NULL) ? j : NULL;
    double tj = *t;
    int32_t r = dist_at(d, tj, &f[0], &j[0]);
    for (uint32_t i = 0u; i < 5u; i++)
    {
        x[i] = s[i];
    }
    for (uint32_t step = 0u; step < n && r == BENCH_PROFILE_OK; step++)
    {
        r = dist_at(d, tj + h2, &f[1], &j[1]);
        tj += h;
        if (r == BENCH_PROFILE_OK)
        {
            r = dist_at(d, tj, &f[2], &j[2]);
        }
        if (r == BENCH_PROFILE_OK)
        {
            rk4_step(p, x, u_cmd, h, fp, jp, (step == 0u) ? rate0 : k1);
            f[0] = f[2];
            j[0] = j[2];
        }
    }
    if (r == BENCH_PROFILE_OK)
    {
        for (uint32_t i = 0u; i < 5u; i++)
        {
            s[i] = x[i];
            start_rate[i] = rate0[i];
        }
        *t = tj;
    }
    return r;
}

/* sqrt of a pressure drop, a negative one taken as 0 (terms' guard; NaN stays NaN) */
static double sqrt_drop(double d)
{
    return sqrt((d < 0.0) ? 0.0 : d);
}

double bench_model_d_ext(const bench_model_t *m, double x, double v, double P_p, double P_r,
                         double acc, double jerk, double u)
{
    double ApVp = m->Ap / (m->Vp0 + m->Ap * x);
    double ArVr = m->Ar / (m->Vr0 - m->Ar * x);
    double cl = m->cl0 * (ApVp + ArVr);
    double alpha = -m->bm * (m->Ap * ApVp + m->Ar * ArVr) - cl * m->B / m->mL;
    double beta = m->beta0 - cl;
    double gamma;
    if (u >= 0.0)
    {
        gamma = m->gq * (ApVp * sqrt_drop(m->Ps - P_p) + ArVr * sqrt_drop(P_r - m->P0));
    }
    else
    {
        gamma = m->gq * (ApVp * sqrt_drop(P_p - m->P0) + ArVr * sqrt_drop(m->Ps - P_r));
    }
    double dphy = -cl * m->g + m->bm * ArVr * m->cep * P_r;
    return jerk - (alpha * v + beta * acc + gamma * u + dphy);
}
