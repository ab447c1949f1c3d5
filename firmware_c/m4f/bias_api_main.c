/*
 * Every call of hf_bias.h, once: linked (not run) by tests/m4f/test_bias_m4f.py for the text of a program that
 * uses the whole library (save/restore, restart, the getters), beside the bench program's per-sample calls.
 */
#include <math.h>

#include "hf_bias.h"

static HfBias f;
static HfBiasState st;
static HfBiasCounters counters;
static HfBiasAccelInnovation innovation;

int main(void)
{
    static const float acc[3] = {0.0f, 0.0f, 9.81f}, gyro[3] = {0.0f, 0.0f, 0.0f};
    float q[4], b[3], dt = 0.005f, yaw = NAN;
    uint32_t word;
    int bad = hf_bias_settings_check(&hf_bias_default_settings) != HF_OK;
    bad |= hf_bias_setup(&f, NULL) != HF_OK;
    bad |= hf_bias_init(&f, acc, 0.0f) != HF_OK;
    bad |= hf_bias_predict(&f, gyro, dt) != HF_OK;
    bad |= hf_bias_update_accel(&f, acc) != HF_OK;
    bad |= hf_bias_update_heading(&f, 0.0f) != HF_OK;
    bad |= hf_bias_update_heading_sigma(&f, 0.0f, 0.01f) != HF_OK;
    bad |= hf_bias_run_batch(&f, 1, gyro, acc, &dt, &yaw, NULL, NULL, NULL) != HF_OK;
    bad |= hf_bias_get_quaternion(&f, q) != HF_OK;
    bad |= hf_bias_get_euler(&f, b) != HF_OK;
    bad |= hf_bias_get_gyro_bias(&f, b) != HF_OK;
    bad |= hf_bias_get_accel_bias(&f, b) != HF_OK;
    bad |= hf_bias_get_attitude_sigma(&f, b) != HF_OK;
    bad |= hf_bias_get_rest(&f, &word) != HF_OK;
    bad |= hf_bias_get_accel_bias_learning(&f, &word) != HF_OK;
    bad |= hf_bias_get_counters(&f, &counters) != HF_OK;
    bad |= hf_bias_get_flags(&f, &word) != HF_OK;
    bad |= hf_bias_get_accel_innovation(&f, &innovation) != HF_OK;
    bad |= hf_bias_get_state(&f, &st) != HF_OK;
    bad |= hf_bias_set_state(&f, &st) != HF_OK;
    bad |= hf_bias_restart(&f, acc, 0.0f) != HF_OK;
    return bad;
}
