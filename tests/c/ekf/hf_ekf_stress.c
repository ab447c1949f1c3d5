/*
 * Every entry point with good and bad arguments, NULL pointers included, plus a long pseudo-random run
 * mixing valid samples with NaN, Inf, huge, denormal and zero values. Built by tests/c/ekf/test_ekf_hostile.py with
 * -fsanitize=address,undefined; exits non-zero if an invariant breaks (state not finite, |q| != 1, an
 * error that changed the state).
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "hf_ekf.h"

#ifdef HF_DOUBLE
#define TOL 1e-12
#else
#define TOL 1e-6
#endif

static unsigned long rng = 88172645463325252ul;

static double uniform(void) /* [0, 1) */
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

/* Every entry of the n x n row-major M finite, and M symmetric bit for bit. */
static int finite_and_symmetric(const hf_real *M, int n)
{
    int i;
    for (i = 0; i < n * n; ++i) {
        if (!isfinite(M[i]) || M[i] != M[(i % n) * n + i / n]) {
            return 0;
        }
    }
    return 1;
}

static int healthy(const HfEkf *ekf)
{
    hf_real q[4], P[16], S[9];
    double n = 0.0;
    int i;
    if (hf_ekf_get_quaternion(ekf, q) != HF_OK || hf_ekf_get_covariance(ekf, P) != HF_OK ||
        hf_ekf_get_error_covariance(ekf, S) != HF_OK) {
        return 0;
    }
    for (i = 0; i < 4; ++i) {
        n += (double)q[i] * (double)q[i];
    }
    return finite_and_symmetric(P, 4) && finite_and_symmetric(S, 3) && fabs(sqrt(n) - 1.0) <= TOL &&
           P[0] > 0 && P[5] > 0 && P[10] > 0 && P[15] > 0 && S[0] > 0 && S[4] > 0 && S[8] > 0;
}

int main(void)
{
    HfEkf ekf, before;
    HfEkfSettings wide = hf_ekf_default_settings;
    hf_real v3[3] = {0, 0, (hf_real)9.81}, out[16], nis;
    hf_real gyro[6], acc[6], dt[2], yaw[2], qo[8], Po[20];
    uint8_t st[2];
    uint32_t a, b, c, flags = 0u;
    long k, failures = 0;
    int round, status;

    /* NULLs and calls before init */
    if (hf_ekf_setup(NULL, NULL) != HF_ERR_ARG || hf_ekf_settings_check(NULL) != HF_ERR_ARG) {
        failures++;
    }
    (void)hf_ekf_setup(&ekf, NULL);
    if (hf_ekf_init(NULL, v3, 0) != HF_ERR_ARG || hf_ekf_init(&ekf, NULL, 0) != HF_ERR_ARG ||
        hf_ekf_predict(NULL, v3, (hf_real)0.005) != HF_ERR_ARG || hf_ekf_predict(&ekf, NULL, (hf_real)0.005) != HF_ERR_ARG ||
        hf_ekf_update_accel(NULL, v3) != HF_ERR_ARG || hf_ekf_update_accel(&ekf, NULL) != HF_ERR_ARG ||
        hf_ekf_update_heading(NULL, 0) != HF_ERR_ARG || hf_ekf_predict(&ekf, v3, (hf_real)0.005) != HF_ERR_NOT_INITIALIZED ||
        hf_ekf_run_batch(NULL, 1, gyro, acc, dt, yaw, qo, Po, st) != HF_ERR_ARG ||
        hf_ekf_run_batch(&ekf, 1, NULL, acc, dt, yaw, qo, Po, st) != HF_ERR_ARG ||
        hf_ekf_run_batch(&ekf, 0, NULL, NULL, NULL, NULL, NULL, NULL, NULL) != HF_OK) {
        failures++;
    }
    /* The getters refuse a NULL filter or a NULL required output, and accept NULL optional outputs. */
    if (hf_ekf_get_quaternion(NULL, out) != HF_ERR_ARG || hf_ekf_get_quaternion(&ekf, NULL) != HF_ERR_ARG ||
        hf_ekf_get_covariance(NULL, out) != HF_ERR_ARG || hf_ekf_get_covariance(&ekf, NULL) != HF_ERR_ARG ||
        hf_ekf_get_error_covariance(NULL, out) != HF_ERR_ARG || hf_ekf_get_error_covariance(&ekf, NULL) != HF_ERR_ARG ||
        hf_ekf_get_euler(NULL, out) != HF_ERR_ARG || hf_ekf_get_euler(&ekf, NULL) != HF_ERR_ARG ||
        hf_ekf_get_accel_innovation(NULL, out, out, &nis) != HF_ERR_ARG ||
        hf_ekf_get_accel_innovation(&ekf, NULL, NULL, NULL) != HF_OK ||
        hf_ekf_get_heading_innovation(NULL, out, out, &nis) != HF_ERR_ARG ||
        hf_ekf_get_heading_innovation(&ekf, NULL, NULL, NULL) != HF_OK ||
        hf_ekf_get_counters(NULL, &a, &b, &c) != HF_ERR_ARG || hf_ekf_get_counters(&ekf, NULL, NULL, NULL) != HF_OK ||
        hf_ekf_get_flags(NULL, &flags) != HF_ERR_ARG || hf_ekf_get_flags(&ekf, NULL) != HF_ERR_ARG ||
        hf_ekf_get_flags(&ekf, &flags) != HF_OK || hf_ekf_get_quaternion(&ekf, out) != HF_OK ||
        hf_ekf_get_covariance(&ekf, out) != HF_OK || hf_ekf_get_error_covariance(&ekf, out) != HF_OK ||
        hf_ekf_get_euler(&ekf, out) != HF_OK) {
        failures++;
    }

    wide.gyro_max = (hf_real)3e38;
    wide.accel_max = (hf_real)3e38;
    wide.dt_max = (hf_real)1e30;
    for (round = 0; round < 4; ++round) {
        HfEkfSettings s = round % 2 ? wide : hf_ekf_default_settings;
        s.accel_norm_gate = round >= 2 ? (hf_real)0.2 : (hf_real)0;
        s.accel_innovation_gate = round >= 2 ? (hf_real)16.3 : (hf_real)0;
        s.heading_innovation_gate = round >= 2 ? (hf_real)13.8 : (hf_real)0;
        if (hf_ekf_setup(&ekf, &s) != HF_OK) {
            failures++;
        }
        v3[0] = v3[1] = 0;
        v3[2] = (hf_real)9.81;
        (void)hf_ekf_init(&ekf, v3, (hf_real)0.3);
        for (k = 0; k < 50000; ++k) {
            double op = uniform();
            memcpy(&before, &ekf, sizeof ekf);
            if (op < 0.45) {
                v3[0] = value(40.0); v3[1] = value(1.0); v3[2] = value(1.0);
                status = hf_ekf_predict(&ekf, v3, uniform() < 0.1 ? value(0.2) : (hf_real)(0.2 * uniform()));
            } else if (op < 0.85) {
                v3[0] = value(5.0); v3[1] = value(5.0); v3[2] = (hf_real)9.81 + value(200.0) * (hf_real)(uniform() < 0.2);
                status = hf_ekf_update_accel(&ekf, v3);
            } else if (op < 0.97) {
                status = hf_ekf_update_heading(&ekf, value(10.0));
            } else if (op < 0.99) {
                v3[0] = value(5.0); v3[1] = value(5.0); v3[2] = value(12.0);
                status = hf_ekf_init(&ekf, v3, value(4.0));
            } else {
                gyro[0] = value(1.0); gyro[1] = value(1.0); gyro[2] = value(1.0);
                gyro[3] = value(1.0); gyro[4] = value(1.0); gyro[5] = value(1.0);
                acc[0] = value(1.0); acc[1] = value(1.0); acc[2] = (hf_real)9.8;
                acc[3] = value(1.0); acc[4] = value(1.0); acc[5] = (hf_real)9.8;
                dt[0] = (hf_real)0.005; dt[1] = value(0.01);
                yaw[0] = (hf_real)NAN; yaw[1] = value(3.0);
                status = hf_ekf_run_batch(&ekf, 2, gyro, acc, dt, yaw, qo, uniform() < 0.5 ? Po : NULL, st);
                status = HF_OK; /* a batch may commit one sample and reject the other */
            }
            if (hf_ekf_get_euler(&ekf, out) != HF_OK || hf_ekf_get_accel_innovation(&ekf, out, out + 3, &nis) != HF_OK ||
                hf_ekf_get_heading_innovation(&ekf, out, out + 2, &nis) != HF_OK) {
                failures++;
            }
            if (hf_ekf_get_flags(&ekf, &flags) != HF_OK) {
                failures++;
            }
            if ((flags & HF_EKF_FLAG_INITIALIZED) && !healthy(&ekf)) {
                failures++;
            }
            if (status >= HF_ERR_ARG && status <= HF_ERR_NUMERIC && memcmp(&before, &ekf, sizeof ekf) != 0) {
                failures++;
            }
            if ((status == HF_SKIPPED_DYNAMIC || status == HF_REJECTED_GATE) &&
                memcmp(&before.state, &ekf.state, sizeof ekf.state) != 0) {
                failures++;
            }
        }
    }
    if (hf_ekf_get_counters(&ekf, &a, &b, &c) != HF_OK) {
        failures++;
    }
    printf("hf_ekf_stress: %ld failures; counters %u %u %u\n", failures, (unsigned)a, (unsigned)b, (unsigned)c);
    return failures != 0;
}
