/*
 * The delayed-heading history on the Cortex-M4F and on the host (tests/m4f/test_heading_delay_m4f.py): a fixed
 * pseudo-random sequence of 500 predictions (an LCG, so the same numbers everywhere), every 5th a compensation
 * at a pseudo-random age and an age lookup at a pseudo-random capture time; one line of hex words per query.
 * Then the marks the instruction counter reads: 1,000 pushes, 100 compensations at age 24, 100 at age 64.
 */
#include <stdint.h>

#include "hf_heading_delay.h"
#include "semihost.h"

#define NOINLINE __attribute__((noinline))
NOINLINE void hf_bench_mark(void);
NOINLINE void hf_bench_mark(void) { __asm__ volatile("" ::: "memory"); }

static HfHeadingDelay h;
static uint32_t lcg = 12345u;

static float uniform(void) /* [0, 1) */
{
    lcg = lcg * 1664525u + 1013904223u;
    return (float)(lcg >> 8) * (1.0f / 16777216.0f);
}

static uint32_t bits(float x)
{
    union { float f; uint32_t u; } v;
    v.f = x;
    return v.u;
}

static void query(uint32_t t_us)
{
    char line[64], *c = line;
    float yaw_now = 0.0f, sigma_now = 0.0f;
    uint32_t age = (uint32_t)(70.0f * uniform()), found = 0xffffffffu;
    HfStatus st = hf_heading_delay_compensate(&h, age, 6.0f * uniform() - 3.0f, 0.01f, &yaw_now, &sigma_now);
    HfStatus st_age = hf_heading_delay_age(&h, t_us - (uint32_t)(400000.0f * uniform()), &found);
    sh_hex32(&c, (uint32_t)st);
    *c++ = ' ';
    sh_hex32(&c, bits(yaw_now));
    *c++ = ' ';
    sh_hex32(&c, bits(sigma_now));
    *c++ = ' ';
    sh_hex32(&c, (uint32_t)st_age);
    *c++ = ' ';
    sh_hex32(&c, found);
    *c++ = '\n';
    *c = '\0';
    sh_write0(line);
}

int main(void)
{
    float yaw = 0.0f, now = 0.0f, sum = 0.0f;
    uint32_t k, t_us = 4294000000u; /* the clock wraps during the run */
    if (hf_heading_delay_setup(&h, 1.7e-4f) != HF_OK) return 1;
    for (k = 0; k < 500; ++k) {
        float dt = 0.004f + 0.002f * uniform();
        float before = yaw + 0.002f * (uniform() - 0.5f); /* an update moved it since the last prediction */
        yaw = before + (4.0f * uniform() - 2.0f) * dt;
        t_us += (uint32_t)(dt * 1e6f);
        if (hf_heading_delay_push(&h, t_us, dt, before, yaw) != HF_OK) return 2;
        if (k % 5 == 4) query(t_us);
    }
    hf_bench_mark();
    for (k = 0; k < 1000; ++k) (void)hf_heading_delay_push(&h, t_us + k, 0.005f, yaw, yaw + 0.001f);
    hf_bench_mark();
    for (k = 0; k < 100; ++k) {
        (void)hf_heading_delay_compensate(&h, 24u, 0.1f, 0.01f, &now, &yaw);
        sum += now;
    }
    hf_bench_mark();
    for (k = 0; k < 100; ++k) {
        (void)hf_heading_delay_compensate(&h, 64u, 0.1f, 0.01f, &now, &yaw);
        sum += now;
    }
    hf_bench_mark();
    return sum == sum ? 0 : 3;
}
