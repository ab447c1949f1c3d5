/*
 * Instruction-count benchmark, one program for both targets:
 * - Cortex-M4F on QEMU mps2-an386 with bench/qemu_insn_count.c, which reports the running instruction
 *   count at every execution of hf_bench_mark(), called at the start and end of every phase;
 * - x86-64 under valgrind --tool=callgrind, which gives each phase_* function's inclusive count.
 * Each phase makes BENCH_K calls: loop overhead only, hf_ekf_predict, hf_ekf_update_accel, hf_ekf_update_heading,
 * full 200 Hz steps (predict + accel, heading every 10th), the same through hf_ekf_run_batch, and that batch
 * with every gate on. Inputs: a hover with small rates and near-1 g accelerations (float-only generator).
 */
#include <math.h>
#include <stdint.h>

#include "hf_ekf.h"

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
static float gyro[BENCH_K][3], acc[BENCH_K][3], dt[BENCH_K], yaw[BENCH_K], yaw_sparse[BENCH_K];
static volatile float sink;

static float noise(float scale)
{
    rng ^= rng << 13;
    rng ^= rng >> 17;
    rng ^= rng << 5;
    return scale * (float)(int32_t)rng * 4.65661287e-10f; /* [-scale, scale) */
}

NOINLINE void phase_loop(HfEkf *ekf)
{
    int k;
    uint32_t flags = 0u;
    hf_bench_mark();
    for (k = 0; k < BENCH_K; ++k) {
        (void)hf_ekf_get_flags(ekf, &flags);
        sink = gyro[k][0] + dt[k] + (float)flags;
    }
    hf_bench_mark();
}

NOINLINE void phase_predict(HfEkf *ekf)
{
    int k;
    hf_bench_mark();
    for (k = 0; k < BENCH_K; ++k) {
        (void)hf_ekf_predict(ekf, gyro[k], dt[k]);
    }
    hf_bench_mark();
}

NOINLINE void phase_accel(HfEkf *ekf)
{
    int k;
    hf_bench_mark();
    for (k = 0; k < BENCH_K; ++k) {
        (void)hf_ekf_update_accel(ekf, acc[k]);
    }
    hf_bench_mark();
}

NOINLINE void phase_heading(HfEkf *ekf)
{
    int k;
    hf_bench_mark();
    for (k = 0; k < BENCH_K; ++k) {
        (void)hf_ekf_update_heading(ekf, yaw[k]);
    }
    hf_bench_mark();
}

NOINLINE void phase_full(HfEkf *ekf)
{
    int k;
    hf_bench_mark();
    for (k = 0; k < BENCH_K; ++k) {
        (void)hf_ekf_predict(ekf, gyro[k], dt[k]);
        (void)hf_ekf_update_accel(ekf, acc[k]);
        if (k % 10 == 0) {
            (void)hf_ekf_update_heading(ekf, yaw[k]);
        }
    }
    hf_bench_mark();
}

NOINLINE void phase_batch(HfEkf *ekf)
{
    hf_bench_mark();
    (void)hf_ekf_run_batch(ekf, BENCH_K, &gyro[0][0], &acc[0][0], dt, yaw_sparse, NULL, NULL, NULL);
    hf_bench_mark();
}

NOINLINE void phase_batch_gated(HfEkf *ekf)
{
    hf_bench_mark();
    (void)hf_ekf_run_batch(ekf, BENCH_K, &gyro[0][0], &acc[0][0], dt, yaw_sparse, NULL, NULL, NULL);
    hf_bench_mark();
}

int main(void)
{
    HfEkf ekf;
    HfEkfSettings gated = hf_ekf_default_settings;
    uint32_t flags = 0u;
    int k;
    for (k = 0; k < BENCH_K; ++k) {
        gyro[k][0] = noise(0.05f);
        gyro[k][1] = noise(0.05f);
        gyro[k][2] = 0.1f + noise(0.05f);
        acc[k][0] = noise(0.3f);
        acc[k][1] = noise(0.3f);
        acc[k][2] = 9.81f + noise(0.3f);
        dt[k] = 0.005f;
        yaw[k] = 0.0005f * (float)k + noise(0.01f);
        yaw_sparse[k] = k % 10 == 0 ? yaw[k] : (float)NAN; /* NaN: no heading in this sample */
    }
    (void)hf_ekf_setup(&ekf, NULL);
    (void)hf_ekf_init(&ekf, acc[0], yaw[0]);
    phase_loop(&ekf);
    phase_predict(&ekf);
    phase_accel(&ekf);
    phase_heading(&ekf);
    phase_full(&ekf);
    phase_batch(&ekf);
    gated.accel_norm_gate = 0.2f;
    gated.accel_innovation_gate = 16.27f;   /* chi-square(3) at 99.9 % */
    gated.heading_innovation_gate = 13.82f; /* chi-square(2) at 99.9 % */
    (void)hf_ekf_setup(&ekf, &gated);
    (void)hf_ekf_init(&ekf, acc[0], yaw[0]);
    phase_batch_gated(&ekf);
    (void)hf_ekf_get_flags(&ekf, &flags);
    SAY(flags & HF_EKF_FLAG_INITIALIZED ? "ok\n" : "not initialized\n");
    return 0;
}
