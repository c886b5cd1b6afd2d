/*
 * host_bench_plant.c - the profile evaluation and the RK4 of host/bench_plant.c under the
 * sanitizers (tests/test_plant_c.py builds it with host/bench_plant.c, -fsanitize=address,
 * undefined, float-cast-overflow, float-divide-by-zero): every profile kind at the awkward
 * doubles (signed zeros, the smallest subnormal, the largest finite, infinities, NaN), at hold
 * boundaries and beyond the last sample; malformed node arrays (unknown kind, indices out of
 * order or of range, cycles, sums nested too deep, a noise node without samples); the RK4 and the
 * right-hand side with the profiles evaluated in C equal, byte for byte, to the ones given the
 * values, and nothing written where a profile refuses. Not a unit test of `make test` (no test_
 * prefix: those link the firmware only, and this is a host helper). The bit-for-bit equality
 * with plant_sim is tests/test_plant_c.py's.
 */
#include "bench_plant.h"
#include "host_plant.h"
#include "test_check.h"

#include <float.h>
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#define N_SAMPLES 5u
#define N_TIMES   22u

static const double SAMPLES[N_SAMPLES] = {0.5, -1.25, 2.0, -0.0, 3.5};

static bench_profile_t node(int32_t kind)
{
    bench_profile_t q;
    memset(&q, 0, sizeof q);
    q.kind = kind;
    return q;
}

static bench_profile_t noise(double hold)
{
    bench_profile_t q = node(BENCH_PROFILE_NOISE);
    q.hold = hold;
    q.samples = SAMPLES;
    q.n_samples = N_SAMPLES;
    return q;
}

static int same(double a, double b)
{
    return memcmp(&a, &b, sizeof a) == 0;
}

static double eval(const bench_profile_t *nodes, uint32_t count, double t, int32_t *r)
{
    double v = 12345.0;
    *r = bench_profile_value(nodes, count, t, &v);
    return v;
}

static void check_kinds(void)
{
    const double times[N_TIMES] = {0.0,      -0.0,      1.0,     -1.0,     5.0,      4.999,
                                   1e-3,     2e-3,      -1e-3,   -2e-3,    4e-3,     5e-3,
                                   1e300,    -1e300,    DBL_MAX, -DBL_MAX, 4.9e-324, -4.9e-324,
                                   INFINITY, -INFINITY, NAN,     0.0049999};
    bench_profile_t step = node(BENCH_PROFILE_STEP);
    step.amplitude = 10.0;
    step.t_on = 1.0;
    step.t_off = 5.0;
    bench_profile_t sine = node(BENCH_PROFILE_SINE);
    sine.amplitude = 3.0;
    sine.freq_hz = 0.2;
    sine.phase = 0.5;
    bench_profile_t nz = noise(1e-3);
    for (uint32_t i = 0u; i < N_TIMES; i++)
    {
        double t = times[i];
        int32_t r;
        double v = eval(&step, 1u, t, &r);
        CHECK(r == BENCH_PROFILE_OK && (v == 10.0 || same(v, 0.0)));
        CHECK((1.0 <= t && t < 5.0) == (v == 10.0));
        double x = ((2.0 * 3.141592653589793) * 0.2) * t + 0.5;
        v = eval(&sine, 1u, t, &r);
        CHECK((r == BENCH_PROFILE_DOMAIN) == (isinf(x) != 0));
        CHECK(r != BENCH_PROFILE_OK || same(v, 3.0 * sin(x)));
        v = eval(&nz, 1u, t, &r);
        CHECK((r == BENCH_PROFILE_DOMAIN) == (isfinite(t / 1e-3 + 1e-9) == 0));
        if (r == BENCH_PROFILE_OK)
        {
            int found = same(v, 0.0) && t <= -2e-3;
            for (uint32_t k = 0u; k < N_SAMPLES; k++)
            {
                found = found || same(v, SAMPLES[k]);
            }
            CHECK(found);
            CHECK(t < 5e-3 || same(v, SAMPLES[N_SAMPLES - 1u]));
        }
        bench_profile_t zero = node(BENCH_PROFILE_ZERO);
        v = eval(&zero, 1u, t, &r);
        CHECK(r == BENCH_PROFILE_OK && same(v, 0.0));
    }
    int32_t r;
    CHECK(same(eval(&nz, 1u, -1e-3, &r), SAMPLES[0])); /* int(-1 + 1e-9) is 0 */
    CHECK(same(eval(&nz, 1u, 0.0049999, &r), SAMPLES[4]));
    CHECK(same(eval(&nz, 1u, 3e-3, &r), SAMPLES[3]));
    sine.freq_hz = DBL_MAX; /* 2 pi f overflows: math.sin(inf) raises */
    (void)eval(&sine, 1u, 1.0, &r);
    CHECK(r == BENCH_PROFILE_DOMAIN);
    nz.hold = 4.9e-324; /* t / hold overflows */
    (void)eval(&nz, 1u, 1.0, &r);
    CHECK(r == BENCH_PROFILE_DOMAIN);
}

static void check_sums(void)
{
    /* Sum(Step, Sum(Zero, Noise), Sine), pre-order */
    bench_profile_t t[6];
    t[0] = node(BENCH_PROFILE_SUM);
    t[0].first = 1u;
    t[1] = node(BENCH_PROFILE_STEP);
    t[1].amplitude = -0.0;
    t[1].t_off = INFINITY;
    t[1].next = 2u;
    t[2] = node(BENCH_PROFILE_SUM);
    t[2].first = 3u;
    t[2].next = 5u;
    t[3] = node(BENCH_PROFILE_ZERO);
    t[3].next = 4u;
    t[4] = noise(1e-3);
    t[5] = node(BENCH_PROFILE_SINE);
    t[5].amplitude = 1.0;
    t[5].freq_hz = 1.0;
    int32_t r;
    double v = eval(t, 6u, 0.002, &r);
    double want = 0.0;
    want += -0.0;
    double inner = 0.0;
    inner += 0.0;
    inner += SAMPLES[2];
    want += inner;
    want += 1.0 * sin(((2.0 * 3.141592653589793) * 1.0) * 0.002 + 0.0);
    CHECK(r == BENCH_PROFILE_OK && same(v, want));
    v = eval(t, 6u, -INFINITY, &r); /* the noise refuses */
    CHECK(r == BENCH_PROFILE_DOMAIN && v == 12345.0);
    t[0].first = 0u; /* no parts */
    v = eval(t, 6u, 1.0, &r);
    CHECK(r == BENCH_PROFILE_OK && same(v, 0.0));

    /* malformed: nothing written */
    t[0].first = 6u; /* beyond the array */
    v = eval(t, 6u, 1.0, &r);
    CHECK(r == BENCH_PROFILE_MALFORMED && v == 12345.0);
    t[0].first = 1u;
    t[1].next = 1u; /* a cycle */
    (void)eval(t, 6u, 1.0, &r);
    CHECK(r == BENCH_PROFILE_MALFORMED);
    t[1].next = 2u;
    t[3].next = 2u; /* backwards */
    (void)eval(t, 6u, 1.0, &r);
    CHECK(r == BENCH_PROFILE_MALFORMED);
    t[3].next = 4u;
    t[4].samples = NULL;
    (void)eval(t, 6u, 1.0, &r);
    CHECK(r == BENCH_PROFILE_MALFORMED);
    t[4].samples = SAMPLES;
    t[4].n_samples = 0u;
    (void)eval(t, 6u, 1.0, &r);
    CHECK(r == BENCH_PROFILE_MALFORMED);
    t[4].n_samples = N_SAMPLES;
    t[4].hold = NAN;
    (void)eval(t, 6u, 1.0, &r);
    CHECK(r == BENCH_PROFILE_MALFORMED);
    t[4].hold = 0.0;
    (void)eval(t, 6u, 1.0, &r);
    CHECK(r == BENCH_PROFILE_MALFORMED);
    t[4].hold = 1e-3;
    t[5].kind = 77;
    (void)eval(t, 6u, 1.0, &r);
    CHECK(r == BENCH_PROFILE_MALFORMED);
    t[5].kind = BENCH_PROFILE_SINE;
    (void)eval(t, 6u, 1.0, &r);
    CHECK(r == BENCH_PROFILE_OK);
    (void)eval(t, 0u, 1.0, &r);
    CHECK(r == BENCH_PROFILE_MALFORMED);
    (void)eval(NULL, 6u, 1.0, &r);
    CHECK(r == BENCH_PROFILE_MALFORMED);
    CHECK(bench_profile_value(t, 6u, 1.0, NULL) == BENCH_PROFILE_MALFORMED);

    /* nesting: a chain of sums, each the only part of the one before */
    bench_profile_t deep[BENCH_PROFILE_MAX_DEPTH + 2u];
    for (uint32_t i = 0u; i < BENCH_PROFILE_MAX_DEPTH + 2u; i++)
    {
        deep[i] = node(BENCH_PROFILE_SUM);
        deep[i].first = i + 1u;
    }
    deep[BENCH_PROFILE_MAX_DEPTH] = node(BENCH_PROFILE_ZERO); /* 32 sums above it: the limit */
    (void)eval(deep, BENCH_PROFILE_MAX_DEPTH + 1u, 1.0, &r);
    CHECK(r == BENCH_PROFILE_OK);
    deep[BENCH_PROFILE_MAX_DEPTH] = node(BENCH_PROFILE_SUM);
    deep[BENCH_PROFILE_MAX_DEPTH].first = BENCH_PROFILE_MAX_DEPTH + 1u;
    deep[BENCH_PROFILE_MAX_DEPTH + 1u] = node(BENCH_PROFILE_ZERO); /* one deeper */
    (void)eval(deep, BENCH_PROFILE_MAX_DEPTH + 2u, 1.0, &r);
    CHECK(r == BENCH_PROFILE_MALFORMED);
}

static void check_rk4(void)
{
    bench_profile_t force[3];
    force[0] = node(BENCH_PROFILE_SUM);
    force[0].first = 1u;
    force[1] = node(BENCH_PROFILE_STEP);
    force[1].amplitude = 800.0;
    force[1].t_on = 1.0006;
    force[1].t_off = INFINITY;
    force[1].next = 2u;
    force[2] = node(BENCH_PROFILE_SINE);
    force[2].amplitude = 50.0;
    force[2].freq_hz = 3.0;
    bench_profile_t jerk = noise(2.5e-4);
    const bench_disturbances_t cases[3] = {
        {force, 3u, &jerk, 1u}, {NULL, 0u, &jerk, 1u}, {force, 3u, NULL, 0u}};
    for (uint32_t c = 0u; c < 3u; c++)
    {
        const bench_disturbances_t *d = &cases[c];
        bench_plant_t p = host_plant((c == 1u) ? 2e-3 : 0.0);
        for (uint32_t n = 1u; n <= 4u; n++)
        {
            double s0[5] = {0.01, -0.02, 9e6, 1.1e7, 0.3};
            double s1[5], s2[5], r1[5], r2[5], f[9], j[9];
            double h = 1e-3 / (double)n;
            double t = 1.0;
            double tt = t;
            for (uint32_t k = 0u; k < n; k++) /* the stage times as Plant.advance builds them */
            {
                int32_t r;
                f[2u * k] = (d->force != NULL) ? eval(d->force, d->n_force, tt, &r) : 0.0;
                j[2u * k] = (d->jerk != NULL) ? eval(d->jerk, d->n_jerk, tt, &r) : 0.0;
                f[2u * k + 1u] = (d->force != NULL) ? eval(d->force, d->n_force, tt + 0.5 * h, &r)
                                                    : 0.0;
                j[2u * k + 1u] = (d->jerk != NULL) ? eval(d->jerk, d->n_jerk, tt + 0.5 * h, &r)
                                                   : 0.0;
                tt += h;
            }
            int32_t r;
            f[2u * n] = (d->force != NULL) ? eval(d->force, d->n_force, tt, &r) : 0.0;
            j[2u * n] = (d->jerk != NULL) ? eval(d->jerk, d->n_jerk, tt, &r) : 0.0;
            memcpy(s1, s0, sizeof s0);
            memcpy(s2, s0, sizeof s0);
            bench_plant_rk4(&p, s1, 0.4, h, n, (d->force != NULL) ? f : NULL,
                            (d->jerk != NULL) ? j : NULL, r1);
            CHECK(bench_plant_rk4_dist(&p, d, s2, &t, 0.4, h, n, r2) == BENCH_PROFILE_OK);
            CHECK(memcmp(s1, s2, sizeof s1) == 0 && memcmp(r1, r2, sizeof r1) == 0 && same(t, tt));
            bench_plant_rhs(&p, s0, 0.4, f[1], (d->jerk != NULL) ? &j[1] : NULL, r1);
            CHECK(bench_plant_rhs_dist(&p, d, 1.0 + 0.5 * h, s0, 0.4, r2) == BENCH_PROFILE_OK);
            CHECK(memcmp(r1, r2, sizeof r1) == 0);
        }
        /* a stage time the noise or the sine refuses: nothing written */
        double s[5] = {0.01, -0.02, 9e6, 1.1e7, 0.3};
        double rate[5] = {7.0, 7.0, 7.0, 7.0, 7.0};
        double t = 1.0;
        int32_t r = bench_plant_rk4_dist(&p, d, s, &t, 0.4, INFINITY, 2u, rate); /* noise, sine */
        CHECK(r == BENCH_PROFILE_DOMAIN && t == 1.0 && s[0] == 0.01 && rate[0] == 7.0);
        r = bench_plant_rhs_dist(&p, d, NAN, s, 0.4, rate);
        CHECK((r == BENCH_PROFILE_DOMAIN) == (d->jerk != NULL));
        t = 1.0;
        CHECK(bench_plant_rk4_dist(&p, d, s, &t, 0.4, 1e-3, 0u, rate) == BENCH_PROFILE_OK
              && t == 1.0);
    }
    /* no disturbances at all: the time still advances, by the same additions */
    const bench_disturbances_t none = {NULL, 0u, NULL, 0u};
    bench_plant_t p = host_plant(0.0);
    double s[5] = {0.0, 0.0, 9e6, 1.1e7, 0.0};
    double rate[5];
    double t = 0.1;
    CHECK(bench_plant_rk4_dist(&p, &none, s, &t, 0.1, 1e-3, 3u, rate) == BENCH_PROFILE_OK);
    CHECK(same(t, ((0.1 + 1e-3) + 1e-3) + 1e-3));
    t = INFINITY;
    CHECK(bench_plant_rk4_dist(&p, &none, s, &t, 0.1, 1e-3, 1u, rate) == BENCH_PROFILE_OK);
    CHECK(isinf(t) != 0);
}

/* bench_model_d_ext under the sanitizers: finite at the bench's states, gamma's branch by the
   sign of u, d_ext linear in the jerk, and NaN and infinities passed through (the bench gives
   those to Python: tests/test_plant_c.py compares every double with it) */
static void check_d_ext(void)
{
    bench_model_t g = {5.67e-3, 1.25e-3, 1.022e-3, 2.26e-4, 1500.0, 1500.0, 1.78e7,
                       0.0,     9.8,     1e-12,    0.0,     0.0,    0.0,    -1.0};
    g.bm = 7e8 / 1500.0;
    g.cl0 = 2.0 * 7e8 * 5e-12 / (5.67e-3 + 1.25e-3);
    g.gq = g.bm * 0.0178;
    for (int32_t i = -20; i <= 20; i++)
    {
        double x = 0.005 * (double)i; /* the whole stroke, +-0.1 m */
        double d0 = bench_model_d_ext(&g, x, 0.1, 9e6, 4e6, 1.0, 0.0, 0.0);
        double dj = bench_model_d_ext(&g, x, 0.1, 9e6, 4e6, 1.0, 1.0, 0.0);
        CHECK(isfinite(d0) != 0 && dj - d0 > 0.0);
        /* beyond the supply and below the tank: the square roots see 0, never a negative drop */
        CHECK(isfinite(bench_model_d_ext(&g, x, 0.1, 2e7, -1e5, 1.0, 0.0, 0.5)) != 0);
        CHECK(isfinite(bench_model_d_ext(&g, x, 0.1, -1e5, 2e7, 1.0, 0.0, -0.5)) != 0);
        /* u >= 0 takes P_s - P_p and P_r - P_0, u < 0 P_p - P_0 and P_s - P_r: at P_p = P_r = P_s
           the two gammas differ (A_p / V_p is not A_r / V_r), and so does what +-u adds */
        double dz = bench_model_d_ext(&g, x, 0.0, 1.78e7, 1.78e7, 0.0, 0.0, 0.0);
        double up = bench_model_d_ext(&g, x, 0.0, 1.78e7, 1.78e7, 0.0, 0.0, 1e-3);
        double un = bench_model_d_ext(&g, x, 0.0, 1.78e7, 1.78e7, 0.0, 0.0, -1e-3);
        CHECK(up < dz && un > dz && fabs(up - dz) != fabs(un - dz));
    }
    CHECK(isnan(bench_model_d_ext(&g, NAN, 0.1, 9e6, 4e6, 1.0, 0.0, 0.0)) != 0);
    CHECK(isnan(bench_model_d_ext(&g, 0.0, 0.1, NAN, 4e6, 1.0, 0.0, 1.0)) != 0);
    CHECK(isinf(bench_model_d_ext(&g, 0.0, 0.1, 9e6, 4e6, 1.0, INFINITY, 0.0)) != 0);
    CHECK(isnan(bench_model_d_ext(&g, 0.0, INFINITY, 9e6, 4e6, -INFINITY, 0.0, 0.0)) != 0);
}

int main(void)
{
    check_kinds();
    check_sums();
    check_rk4();
    check_d_ext();
    return check_summary("host_bench_plant");
}
