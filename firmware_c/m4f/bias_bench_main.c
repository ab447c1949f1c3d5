/*
 * Instruction counts of the bias-aware filter (hf_bias.h) on QEMU mps2-an386 (Cortex-M4F), with the
 * plugin bench/qemu_insn_count.c reporting the running count at every hf_bench_mark(). For each model
 * (gyro bias, then gyro + accel bias) BENCH_K calls per phase: loop overhead, predict, accel update,
 * heading update, full 200 Hz steps (predict + accel, heading every 10th), those steps through
 * hf_bias_run_batch with both gates on, first in one call of BENCH_K samples, then in BENCH_K calls of one
 * sample (a flight controller's loop); then BENCH_K full steps at rest (zero-rate update every sample).
 * Same float-only input generator as bench_main.c (a hover: small rates, near-1 g accelerations).
 */
#include <math.h>
#include <stdint.h>

#include "hf_bias.h"

#ifdef __arm__
#include "semihost.h"
#define SAY(text) sh_write0(text)
#else
#include <stdio.h>
#define SAY(text) fputs(text, stdout)
#endif

#define BENCH_K 1000
#define NOINLINE __attribute__((noinline))

NOINLINE void hf_bench_mark(void) { __asm__ volatile("" ::: "memory"); }

static uint32_t rng = 2463534242u;
static float gyro[BENCH_K][3], still[BENCH_K][3], acc[BENCH_K][3], dt[BENCH_K], yaw[BENCH_K], yaw_sparse[BENCH_K];
static volatile float sink;

static float noise(float scale)
{
    rng ^= rng << 13;
    rng ^= rng >> 17;
    rng ^= rng << 5;
    return scale * (float)(int32_t)rng * 4.65661287e-10f;
}

NOINLINE void phase_loop(HfBias *f)
{
    int k;
    hf_bench_mark();
    for (k = 0; k < BENCH_K; ++k) {
        sink = gyro[k][0] + dt[k] + (float)f->flags;
    }
    hf_bench_mark();
}

NOINLINE void phase_predict(HfBias *f)
{
    int k;
    hf_bench_mark();
    for (k = 0; k < BENCH_K; ++k) {
        (void)hf_bias_predict(f, gyro[k], dt[k]);
    }
    hf_bench_mark();
}

NOINLINE void phase_accel(HfBias *f)
{
    int k;
    hf_bench_mark();
    for (k = 0; k < BENCH_K; ++k) {
        (void)hf_bias_update_accel(f, acc[k]);
    }
    hf_bench_mark();
}

NOINLINE void phase_heading(HfBias *f)
{
    int k;
    hf_bench_mark();
    for (k = 0; k < BENCH_K; ++k) {
        (void)hf_bias_update_heading(f, yaw[k]);
    }
    hf_bench_mark();
}

NOINLINE void phase_full(HfBias *f, float (*rates)[3])
{
    int k;
    hf_bench_mark();
    for (k = 0; k < BENCH_K; ++k) {
        (void)hf_bias_predict(f, rates[k], dt[k]);
        (void)hf_bias_update_accel(f, acc[k]);
        if (k % 10 == 0) {
            (void)hf_bias_update_heading(f, yaw[k]);
        }
    }
    hf_bench_mark();
}

NOINLINE void phase_batch_gated(HfBias *f)
{
    hf_bench_mark();
    (void)hf_bias_run_batch(f, BENCH_K, &gyro[0][0], &acc[0][0], dt, yaw_sparse, NULL, NULL, NULL);
    hf_bench_mark();
}

/* What a flight controller's sample loop does: one sample a call (with the same gates as phase_batch_gated). */
NOINLINE void phase_batch_one(HfBias *f)
{
    int k;
    hf_bench_mark();
    for (k = 0; k < BENCH_K; ++k) {
        (void)hf_bias_run_batch(f, 1u, gyro[k], acc[k], &dt[k], &yaw_sparse[k], NULL, NULL, NULL);
    }
    hf_bench_mark();
}

static void run_model(HfBiasModel model)
{
    HfBias f;
    HfBiasSettings s = hf_bias_default_settings;
    s.model = model;
    if (hf_bias_setup(&f, &s) != HF_OK) { /* a model compiled out (-DHF_BIAS_WITH_*_BIAS=0) */
        return;
    }
    (void)hf_bias_init(&f, acc[0], yaw[0]);
    phase_loop(&f);
    phase_predict(&f);
    phase_accel(&f);
    phase_heading(&f);
    phase_full(&f, gyro);
    s.accel_innovation_gate = 16.27f;   /* chi-square(3) at 99.9 % */
    s.heading_innovation_gate = 13.82f; /* chi-square(2) at 99.9 % */
    (void)hf_bias_setup(&f, &s);
    (void)hf_bias_init(&f, acc[0], yaw[0]);
    phase_batch_gated(&f);
    (void)hf_bias_setup(&f, &s);
    (void)hf_bias_init(&f, acc[0], yaw[0]);
    phase_batch_one(&f);
    (void)hf_bias_setup(&f, &s);
    (void)hf_bias_init(&f, acc[0], yaw[0]);
    phase_full(&f, still); /* at rest after 1.5 s: a zero-rate update in most predictions */
    SAY(f.counters.rest_updates > 0u ? "rest ok\n" : "never at rest\n");
}

int main(void)
{
    int k;
    for (k = 0; k < BENCH_K; ++k) {
        gyro[k][0] = noise(0.05f);
        gyro[k][1] = noise(0.05f);
        gyro[k][2] = 0.1f + noise(0.05f);
        still[k][0] = 0.01f + noise(0.002f);
        still[k][1] = -0.005f + noise(0.002f);
        still[k][2] = 0.003f + noise(0.002f);
        acc[k][0] = noise(0.03f);
        acc[k][1] = noise(0.03f);
        acc[k][2] = 9.81f + noise(0.03f);
        dt[k] = 0.005f;
        yaw[k] = 0.0005f * (float)k + noise(0.01f);
        yaw_sparse[k] = k % 10 == 0 ? yaw[k] : (float)NAN;
    }
    run_model(HF_BIAS_MODEL_GYRO_BIAS);
    run_model(HF_BIAS_MODEL_GYRO_ACCEL_BIAS);
    return 0;
}
