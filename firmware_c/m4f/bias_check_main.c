/*
 * Bit-exactness check of the bias-aware filter on QEMU mps2-an386 (Cortex-M4F): the filter over a fixed
 * input sequence, printing after every sample its status and the bits of the whole state (HfBiasState),
 * then the bits of the whole filter struct. tests/m4f/test_bias_m4f.py runs the same inputs through the host
 * float build and compares the text. Inputs in hf_bias_check_inputs.h (written by the test), as float bit
 * patterns: HF_CHECK_N, hf_check_settings[27] (model, then the 26 hf_real settings), hf_check_init[4]
 * (acc, yaw), hf_check_samples[HF_CHECK_N][10] (gyro xyz, acc xyz, dt, yaw, sigma, then the operation as an
 * integer; yaw NaN = no heading). The operations (enum below): a one-sample hf_bias_run_batch; the separate
 * calls with hf_bias_update_heading_sigma(yaw, sigma); hf_bias_restart(acc, yaw); hf_bias_get_state into a
 * saved state; hf_bias_set_state of the saved state; hf_bias_set_state of the saved state with P[0] = sigma.
 */
#include <math.h>
#include <stdint.h>
#include <string.h>

#include "hf_bias.h"
#include "hf_bias_check_inputs.h"
#include "semihost.h"

enum { OP_BATCH, OP_CALLS, OP_RESTART, OP_SAVE, OP_RESTORE, OP_RESTORE_P0 };

typedef char hf_bias_settings_are_27_words[sizeof(HfBiasSettings) == sizeof(hf_check_settings) ? 1 : -1];

static float from_bits(uint32_t u)
{
    float f;
    memcpy(&f, &u, sizeof f);
    return f;
}

static void put_words(char **cursor, const void *data, size_t n_words)
{
    size_t i;
    for (i = 0; i < n_words; ++i) {
        uint32_t u;
        memcpy(&u, (const char *)data + 4u * i, sizeof u);
        *(*cursor)++ = ' ';
        sh_hex32(cursor, u);
    }
}

static void put_line(char *line, uint32_t head, const void *data, size_t n_words)
{
    char *c = line;
    sh_hex32(&c, head);
    put_words(&c, data, n_words);
    *c++ = '\n';
    *c = '\0';
    sh_write0(line);
}

static uint32_t first_error(uint32_t first, HfStatus s) { return first != 0u ? first : (uint32_t)s; }

/* One sample's operation (gyro xyz, acc xyz, dt, yaw, sigma); its status. */
static uint32_t run_op(HfBias *f, HfBiasState *saved, uint32_t op, const float *x)
{
    uint8_t status;
    uint32_t first = 0u;
    HfBiasState bad;
    switch (op) {
    case OP_BATCH:
        (void)hf_bias_run_batch(f, 1u, &x[0], &x[3], &x[6], &x[7], NULL, NULL, &status);
        return status;
    case OP_CALLS:
        first = first_error(first, hf_bias_predict(f, &x[0], x[6]));
        first = first_error(first, hf_bias_update_accel(f, &x[3]));
        return !isnan(x[7]) ? first_error(first, hf_bias_update_heading_sigma(f, x[7], x[8])) : first;
    case OP_RESTART:
        return (uint32_t)hf_bias_restart(f, &x[3], x[7]);
    case OP_SAVE:
        return (uint32_t)hf_bias_get_state(f, saved);
    case OP_RESTORE:
        return (uint32_t)hf_bias_set_state(f, saved);
    default:
        bad = *saved;
        bad.P[0] = x[8];
        return (uint32_t)hf_bias_set_state(f, &bad);
    }
}

int main(void)
{
    static HfBias f;
    static char line[16 + 9 * (sizeof(HfBias) / 4u) + 2];
    static HfBiasState saved;
    HfBiasSettings settings;
    float init[4], sample[9];
    size_t i, k;
    memcpy(&settings, hf_check_settings, sizeof settings);
    for (i = 0; i < 4u; ++i) {
        init[i] = from_bits(hf_check_init[i]);
    }
    if (hf_bias_setup(&f, &settings) != HF_OK) {
        sh_write0("setup failed\n");
        return 1;
    }
    put_line(line, (uint32_t)hf_bias_init(&f, init, init[3]), NULL, 0u);
    for (k = 0; k < HF_CHECK_N; ++k) {
        for (i = 0; i < 9u; ++i) {
            sample[i] = from_bits(hf_check_samples[k][i]);
        }
        put_line(line, run_op(&f, &saved, hf_check_samples[k][9], sample), &f.state, sizeof(f.state) / 4u);
    }
    put_line(line, 0xffffffffu, &f, sizeof(f) / 4u);
    return 0;
}
