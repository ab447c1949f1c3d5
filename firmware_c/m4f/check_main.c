/*
 * Bit-exactness check, run on QEMU's mps2-an386 (Cortex-M4F): the filter over a fixed input sequence,
 * printing after every sample its status and the bits of q and P as hex (semihosting), then the bits of
 * the whole filter struct. tests/m4f/test_ekf_m4f.py runs the same inputs through the host float build and
 * compares the text. The inputs come as float bit patterns in hf_check_inputs.h (written by the test):
 *   HF_CHECK_N, hf_check_settings[13], hf_check_init[4] (acc, yaw), hf_check_samples[HF_CHECK_N][8]
 *   (gyro xyz, acc xyz, dt, yaw; yaw NaN = no heading).
 */
#include <stdint.h>
#include <string.h>

#include "hf_check_inputs.h"
#include "hf_ekf.h"
#include "semihost.h"

/* HfEkfSettings is 13 floats in declaration order, as the bit patterns are. */
typedef char hf_settings_are_13_floats[sizeof(HfEkfSettings) == sizeof(hf_check_settings) ? 1 : -1];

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

int main(void)
{
    HfEkf ekf;
    HfEkfSettings settings;
    float init[4], sample[8], q[4], P[10];
    uint8_t status;
    char line[16 + 9 * (sizeof(HfEkf) / 4u) + 2];
    char *c;
    size_t i, k;
    HfStatus s;
    memcpy(&settings, hf_check_settings, sizeof settings);
    for (i = 0; i < 4u; ++i) {
        init[i] = from_bits(hf_check_init[i]);
    }
    if (hf_ekf_setup(&ekf, &settings) != HF_OK) {
        sh_write0("setup failed\n");
        return 1;
    }
    s = hf_ekf_init(&ekf, init, init[3]);
    c = line;
    sh_hex32(&c, (uint32_t)s);
    *c++ = '\n';
    *c = '\0';
    sh_write0(line);
    for (k = 0; k < HF_CHECK_N; ++k) {
        for (i = 0; i < 8u; ++i) {
            sample[i] = from_bits(hf_check_samples[k][i]);
        }
        (void)hf_ekf_run_batch(&ekf, 1u, &sample[0], &sample[3], &sample[6], &sample[7], q, P, &status);
        c = line;
        sh_hex32(&c, status);
        put_words(&c, q, 4u);
        put_words(&c, P, 10u);
        *c++ = '\n';
        *c = '\0';
        sh_write0(line);
    }
    c = line;
    sh_hex32(&c, 0xffffffffu);
    put_words(&c, &ekf, sizeof(ekf) / 4u);
    *c++ = '\n';
    *c = '\0';
    sh_write0(line);
    return 0;
}
