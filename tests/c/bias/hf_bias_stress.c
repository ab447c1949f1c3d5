/*
 * The bias-aware filter's entry points with NULL pointers, calls before init, hostile saved states and
 * a long pseudo-random run mixing valid samples with NaN, Inf, huge, denormal and zero values, for both
 * models. Built by tests/c/bias/test_bias_hostile.py with -fsanitize=address,undefined; prints the number of
 * broken invariants (state not finite, |q| != 1, an error that changed the struct but for its scratch, a
 * one-sample hf_bias_run_batch that differs from the separate calls).
 */
#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <string.h>

#include "hf_bias.h"

#ifdef HF_DOUBLE
#define TOL 1e-12
#else
#define TOL 1e-6
#endif

static unsigned long rng = 88172645463325252ul;
static int failures;
static long seen[10]; /* calls per status */

static double uniform(void)
{
    rng ^= rng << 13;
    rng ^= rng >> 7;
    rng ^= rng << 17;
    return (double)(rng >> 11) * (1.0 / 9007199254740992.0);
}

static hf_real value(double scale)
{
    static const double special[] = {0.0, -0.0, 1e-40, -1e-40, 1e30, -1e30, 3.4e38, 1e300, -1e300};
    double u = uniform();
    if (u < 0.02) {
        return (hf_real)NAN;
    }
    if (u < 0.04) {
        return (hf_real)(u < 0.03 ? INFINITY : -INFINITY);
    }
    if (u < 0.08) {
        return (hf_real)special[(int)(uniform() * 9.0)];
    }
    return (hf_real)(scale * (2.0 * uniform() - 1.0));
}

static void expect(int ok, const char *what)
{
    if (!ok) {
        ++failures;
        printf("FAILED: %s\n", what);
    }
}

static void check_state(const HfBias *f)
{
    const hf_real *q = f->state.q;
    double n = (double)q[0] * (double)q[0] + (double)q[1] * (double)q[1] + (double)q[2] * (double)q[2] +
               (double)q[3] * (double)q[3];
    size_t i;
    for (i = 0; i < sizeof(f->state) / sizeof(hf_real); ++i) {
        expect(isfinite(((const hf_real *)&f->state)[i]), "state finite");
    }
    expect(fabs(n - 1.0) <= 4 * TOL, "|q| = 1");
}

static void nulls(void)
{
    HfBias f;
    HfBiasState st;
    HfBiasCounters c;
    hf_real v[4] = {0, 0, (hf_real)9.81, 0};
    uint32_t u;
    expect(hf_bias_setup(NULL, NULL) == HF_ERR_ARG, "setup NULL");
    expect(hf_bias_setup(&f, NULL) == HF_OK, "setup defaults");
    expect(hf_bias_predict(&f, v, (hf_real)0.005) == HF_ERR_NOT_INITIALIZED, "predict before init");
    expect(hf_bias_update_accel(&f, v) == HF_ERR_NOT_INITIALIZED, "accel before init");
    expect(hf_bias_update_heading(&f, 0) == HF_ERR_NOT_INITIALIZED, "heading before init");
    expect(hf_bias_init(&f, NULL, 0) == HF_ERR_ARG && hf_bias_restart(NULL, v, 0) == HF_ERR_ARG, "init NULL");
    expect(hf_bias_predict(&f, NULL, (hf_real)0.005) == HF_ERR_ARG && hf_bias_update_accel(NULL, v) == HF_ERR_ARG, "NULL");
    expect(hf_bias_run_batch(&f, 3, NULL, v, v, NULL, NULL, NULL, NULL) == HF_ERR_ARG, "batch NULL");
    expect(hf_bias_get_quaternion(NULL, v) == HF_ERR_ARG && hf_bias_get_gyro_bias(&f, NULL) == HF_ERR_ARG, "getters");
    expect(hf_bias_get_accel_bias(NULL, v) == HF_ERR_ARG && hf_bias_get_attitude_sigma(&f, NULL) == HF_ERR_ARG, "getters");
    expect(hf_bias_get_state(&f, NULL) == HF_ERR_ARG && hf_bias_set_state(NULL, &st) == HF_ERR_ARG, "state NULL");
    expect(hf_bias_get_rest(&f, NULL) == HF_ERR_ARG && hf_bias_get_counters(NULL, &c) == HF_ERR_ARG, "rest NULL");
    expect(hf_bias_get_accel_bias_learning(&f, NULL) == HF_ERR_ARG &&
           hf_bias_get_accel_bias_learning(NULL, &u) == HF_ERR_ARG, "learning NULL");
    expect(hf_bias_get_flags(&f, &u) == HF_OK && hf_bias_get_accel_innovation(&f, NULL) == HF_ERR_ARG, "flags");
}

static void hostile_states(HfBias *f)
{
    HfBiasState good, bad;
    HfBias before;
    int k;
    (void)hf_bias_get_state(f, &good);
    for (k = 0; k < 2000; ++k) {
        size_t i = (size_t)(uniform() * (double)(sizeof(bad) / sizeof(hf_real)));
        bad = good;
        ((hf_real *)&bad)[i] = value(1e3);
        before = *f;
        if (hf_bias_set_state(f, &bad) != HF_OK) {
            expect(memcmp(&before, f, sizeof(*f)) == 0, "refused state changed the filter"); /* even the scratch */
        }
        check_state(f);
    }
    expect(hf_bias_set_state(f, &good) == HF_OK, "a good state is adopted");
}

/* A one-sample hf_bias_run_batch (its fused step: one health test) against the separate calls on a copy:
 * the same status and the same struct but for the scratch. */
static HfStatus batch_equals_calls(HfBias *f, const hf_real g[3], const hf_real a[3], hf_real dt, hf_real yaw)
{
    HfBias calls = *f;
    HfStatus c[3], first = HF_OK, r;
    uint8_t st;
    int i;
    r = hf_bias_run_batch(f, 1, g, a, &dt, &yaw, NULL, NULL, &st);
    c[0] = hf_bias_predict(&calls, g, dt);
    c[1] = hf_bias_update_accel(&calls, a);
    c[2] = isnan(yaw) ? HF_OK : hf_bias_update_heading(&calls, yaw);
    for (i = 2; i >= 0; --i) {
        first = c[i] != HF_OK ? c[i] : first;
    }
    expect(r == first && st == (uint8_t)first, "batch status differs from the separate calls");
    expect(memcmp(f, &calls, offsetof(HfBias, scratch)) == 0, "batch differs from the separate calls");
    return r;
}

/* spread_off: the spread that R_a adds and the levelling window off, so that the gate refuses some updates
 * (the spread widens R_a under these hostile accelerations, by design); on: both as the defaults. */
static void run(int model, int spread_off)
{
    HfBias f, before;
    HfBiasSettings s = hf_bias_default_settings;
    hf_real g[3], a[3], q[4 * 8], st[8 * 58];
    hf_real dt[8], yaw[8], gy[24], ac[24];
    uint8_t status[8];
    long k;
    int i;
    s.model = model;
    s.accel_innovation_gate = 16.3f;
    if (spread_off) {
        s.spread_tau = (hf_real)1e30;
        s.level_time = (hf_real)0.0;
    }
    expect(hf_bias_setup(&f, &s) == HF_OK, "setup");
    a[0] = (hf_real)0.1;
    a[1] = (hf_real)-0.2;
    a[2] = (hf_real)9.8;
    expect(hf_bias_init(&f, a, (hf_real)0.3) == HF_OK, "init");
    for (k = 0; k < 50000; ++k) {
        HfStatus r;
        double op = uniform();
        for (i = 0; i < 3; ++i) {
            g[i] = value(2.0);
            a[i] = value(3.0) + (hf_real)(i == 2 ? 9.81 : 0.0);
        }
        before = f;
        if (op < 0.4) {
            r = hf_bias_predict(&f, g, uniform() < 0.05 ? value(1.0) : (hf_real)(0.005 + 0.01 * uniform()));
        } else if (op < 0.8) {
            r = hf_bias_update_accel(&f, a);
        } else if (op < 0.88) {
            r = hf_bias_update_heading_sigma(&f, value(10.0), uniform() < 0.1 ? value(1.0) : (hf_real)0.05);
        } else if (op < 0.98) { /* a whole sample: some of it may be adopted, whatever the status */
            r = batch_equals_calls(&f, g, a, uniform() < 0.05 ? value(1.0) : (hf_real)(0.005 + 0.01 * uniform()),
                                   uniform() < 0.5 ? (hf_real)NAN : value(10.0));
            seen[r]++;
            check_state(&f);
            continue;
        } else {
            r = uniform() < 0.5 ? hf_bias_restart(&f, a, value(3.0)) : hf_bias_init(&f, a, value(3.0));
        }
        seen[r]++;
        if (r >= HF_ERR_ARG && r <= HF_ERR_NUMERIC) {
            /* all but the scratch, where the kernels write a result the health test may refuse */
            expect(memcmp(&before, &f, offsetof(HfBias, scratch)) == 0, "an error changed the filter");
        }
        check_state(&f);
    }
    for (i = 0; i < 8; ++i) {
        dt[i] = (hf_real)0.005;
        yaw[i] = i % 2 ? (hf_real)NAN : (hf_real)0.1;
        gy[3 * i] = gy[3 * i + 1] = gy[3 * i + 2] = (hf_real)0.01;
        ac[3 * i] = ac[3 * i + 1] = 0;
        ac[3 * i + 2] = (hf_real)9.81;
    }
    (void)hf_bias_run_batch(&f, 8, gy, ac, dt, yaw, q, st, status);
    (void)hf_bias_run_batch(&f, 0, NULL, NULL, NULL, NULL, NULL, NULL, NULL);
    check_state(&f);
    hostile_states(&f);
}

int main(void)
{
    int i;
    nulls();
    run(HF_BIAS_MODEL_GYRO_BIAS, 0);
    run(HF_BIAS_MODEL_GYRO_BIAS, 1);
    run(HF_BIAS_MODEL_GYRO_ACCEL_BIAS, 0);
    run(HF_BIAS_MODEL_GYRO_ACCEL_BIAS, 1);
    printf("statuses:");
    for (i = 0; i < 10; ++i) {
        printf(" %ld", seen[i]);
    }
    printf("\n%d failures\n", failures);
    return failures != 0;
}
