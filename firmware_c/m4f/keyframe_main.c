/*
 * The C keyframe tracker (improved mode) on QEMU's mps2-an386 (Cortex-M4F): a short frame sequence linked in
 * as a raw dump (objcopy -I binary: HF_KF_N frames of HF_KF_W x HF_KF_H bytes) with one attitude quaternion
 * per frame, processed frame by frame. Prints per frame its status, the bits of yaw, delta and sigma, the
 * counts, the switch flag and the bits of every key window's peak and ratio (semihosting), for the
 * comparison with the host float build (visual_binding.keyframe_host_lines). hf_bench_mark() runs before and
 * after every hf_keyframe_process, so instructions per frame are counted with m4f/qemu_insn_count.c
 * (bench/keyframe_m4f.py). Inputs: hf_keyframe_inputs.h (visual_binding.write_keyframe_arm_inputs) gives
 * HF_KF_N, HF_KF_W, HF_KF_H, HF_KF_BUFFER, hf_kf_camera, hf_kf_settings and hf_kf_attitudes.
 */
#include <math.h>
#include <stdint.h>
#include <string.h>

#include "hf_keyframe.h"
#include "hf_keyframe_inputs.h"
#include "semihost.h"

extern const uint8_t _binary_hf_keyframe_frames_raw_start[];

__attribute__((noinline)) void hf_bench_mark(void) { __asm__ volatile("" ::: "memory"); }

static uint8_t buffer[HF_KF_BUFFER];
static HfKeyframe k;
static char line[64 + 18 * HF_KEYFRAME_MAX_WINDOWS + 64];
static const float attitudes[HF_KF_N][4] = hf_kf_attitudes;

static void put(char **c, float f)
{
    uint32_t u;
    memcpy(&u, &f, sizeof u);
    *(*c)++ = ' ';
    sh_hex32(c, u);
}

int main(void)
{
    const HfCamera cam = hf_kf_camera;
    const HfKeyframeSettings s = hf_kf_settings;
    float peaks[HF_KEYFRAME_MAX_WINDOWS], ratios[HF_KEYFRAME_MAX_WINDOWS];
    float yaw, delta, sigma;
    int f, i, n, n_used, n_inl, st, switched;
    if (hf_keyframe_setup(&k, &s, &cam, buffer, sizeof buffer, 0.0f) != HF_VISUAL_OK) {
        sh_write0("setup failed\n");
        return 1;
    }
    for (f = 0; f < HF_KF_N; ++f) {
        const uint8_t *frame = _binary_hf_keyframe_frames_raw_start + (size_t)f * HF_KF_W * HF_KF_H;
        char *c = line;
        hf_bench_mark();
        st = (int)hf_keyframe_process(&k, frame, HF_KF_W, HF_KF_H, HF_KF_W, attitudes[f], NULL, NAN);
        hf_bench_mark();
        (void)hf_keyframe_get_counts(&k, &n_used, &n_inl, peaks, ratios, &n);
        (void)hf_keyframe_get_yaw(&k, &yaw);
        (void)hf_keyframe_get_delta(&k, &delta);
        (void)hf_keyframe_get_sigma(&k, &sigma);
        (void)hf_keyframe_get_switched(&k, &switched);
        sh_hex32(&c, (uint32_t)st);
        put(&c, yaw);
        put(&c, delta);
        put(&c, sigma);
        *c++ = ' ';
        sh_hex32(&c, (uint32_t)(n_used * 256 + n_inl + 65536 * switched));
        for (i = 0; i < n; ++i) {
            put(&c, peaks[i]);
            put(&c, ratios[i]);
        }
        *c++ = '\n';
        *c = '\0';
        sh_write0(line);
    }
    return 0;
}
