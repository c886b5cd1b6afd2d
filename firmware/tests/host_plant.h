/*
 * host_plant.h - the plant constants the host helpers' C checks integrate with (test-only):
 * plausible orders of magnitude of plant_sim's parameters, with the valve lag tau (s; 0: none,
 * and then the physical leakage form).
 */
#ifndef HOST_PLANT_H
#define HOST_PLANT_H

#include <string.h>

#include "bench_plant.h"

static bench_plant_t host_plant(double tau)
{
    bench_plant_t p;
    memset(&p, 0, sizeof p);
    p.tau = tau;
    p.umax = 2.5;
    p.kq = 4e-8;
    p.Ps = 2.1e7;
    p.P0 = 1e5;
    p.Ap = 3.1e-3;
    p.Ar = 1.6e-3;
    p.cip = 2e-13;
    p.cep = 1e-13;
    p.be = 7e8;
    p.B = 1e3;
    p.mg = 300.0 * 9.81;
    p.inv_m = 1.0 / 300.0;
    p.Vp0 = 4e-4;
    p.Vr0 = 3e-4;
    p.c_li = 2.0 * p.cip / (p.Ap + p.Ar);
    p.jerk_flow = 300.0 / p.Ap;
    p.remark2 = (tau > 0.0) ? 1 : 0;
    return p;
}

#endif /* HOST_PLANT_H */
