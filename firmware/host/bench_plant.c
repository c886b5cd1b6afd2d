/**
 * @file bench_plant.c
 *
 * @brief RK4 of the plant, the twin of plant_sim/plant.py (see bench_plant.h). Every expression
 *        is Python's, evaluated left to right as Python does; nothing may be reassociated or
 *        contracted (no -ffast-math; firmware/Makefile builds host/ with -ffp-contract=off).
 */

#include "bench_plant.h"

#include <math.h>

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

void bench_plant_rk4(const bench_plant_t *p, double *s, double u_cmd, double h, uint32_t n,
                     const double *force, const double *jerk, double *start_rate)
{
    double h2 = 0.5 * h;
    double h6 = h / 6.0;
    double k1[5], k2[5], k3[5], k4[5], y[5];
    for (uint32_t step = 0u; step < n; step++)
    {
        uint32_t i0 = 2u * step; /* t_j, t_j + h/2, t_(j+1) */
        uint32_t im = i0 + 1u;
        uint32_t i1 = i0 + 2u;
        rhs(p, s, u_cmd, force ? force[i0] : 0.0, jerk ? &jerk[i0] : 0, k1);
        if (step == 0u)
        {
            for (int i = 0; i < 5; i++)
            {
                start_rate[i] = k1[i];
            }
        }
        for (int i = 0; i < 5; i++)
        {
            y[i] = s[i] + h2 * k1[i];
        }
        rhs(p, y, u_cmd, force ? force[im] : 0.0, jerk ? &jerk[im] : 0, k2);
        for (int i = 0; i < 5; i++)
        {
            y[i] = s[i] + h2 * k2[i];
        }
        rhs(p, y, u_cmd, force ? force[im] : 0.0, jerk ? &jerk[im] : 0, k3);
        for (int i = 0; i < 5; i++)
        {
            y[i] = s[i] + h * k3[i];
        }
        rhs(p, y, u_cmd, force ? force[i1] : 0.0, jerk ? &jerk[i1] : 0, k4);
        for (int i = 0; i < 5; i++)
        {
            s[i] = s[i] + h6 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
        }
    }
}
