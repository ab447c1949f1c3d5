/*
 * Bit-exactness check of the bias-aware filter on QEMU mps2-an386 (Cortex-M4F): the filter over a fixed
 * input sequence, printing after every sample its status and the bits of the whole state (HfBiasState),
 * then the bits of the whole filter struct. tests/test_bias_arm.py runs the same inputs through the host
 * float build and compares the text. Inputs in hf_bias_check_inputs.h (written by the test), as float bit
 * patterns: HF_CHECK_N, hf_check_settings[24] (model, then the 23 hf_real settings), hf_check_init[4]
 * (acc, yaw), hf_check_samples[HF_CHECK_N][8] (gyro xyz, acc xyz, dt, yaw; yaw NaN = no heading).
 */
#include <stdint.h>
#include <string.h>

#include "hf_bias.h"
#include "hf_bias_check_inputs.h"
#include "semihost.h"

typedef char hf_bias_settings_are_24_words[sizeof(HfBiasSettings) == sizeof(hf_check_settings) ? 1 : -1];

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

int main(void)
{
    static HfBias f;
    static char line[16 + 9 * (sizeof(HfBias) / 4u) + 2];
    HfBiasSettings settings;
    float init[4], sample[8];
    uint8_t status;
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
        for (i = 0; i < 8u; ++i) {
            sample[i] = from_bits(hf_check_samples[k][i]);
        }
        (void)hf_bias_run_batch(&f, 1u, &sample[0], &sample[3], &sample[6], &sample[7], NULL, NULL, &status);
        put_line(line, status, &f.state, sizeof(f.state) / 4u);
    }
    put_line(line, 0xffffffffu, &f, sizeof(f) / 4u);
    return 0;
}
