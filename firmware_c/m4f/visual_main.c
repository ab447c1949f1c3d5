/*
 * The C visual yaw on QEMU's mps2-an386 (Cortex-M4F): a short frame sequence linked in as a raw dump
 * (objcopy -I binary: HF_VIS_N frames of HF_VIS_W x HF_VIS_H bytes), processed frame by frame. Prints per
 * frame its status, the bits of yaw and delta, the counts and the bits of every patch's peak and ratio
 * (semihosting); tests/m4f/test_visual_m4f.py compares the text with the host float build. hf_bench_mark()
 * runs before and after every hf_visual_process, so bench/visual_c.py counts instructions per frame with
 * bench/qemu_insn_count.c. Inputs: hf_visual_inputs.h (written by the test or bench) gives HF_VIS_N, W, H,
 * hf_vis_camera (HfCamera initializer) and hf_vis_settings (HfVisualSettings initializer).
 */
#include <stdint.h>
#include <string.h>

#include "hf_visual.h"
#include "hf_visual_inputs.h"
#include "semihost.h"

extern const uint8_t _binary_hf_visual_frames_raw_start[];

__attribute__((noinline)) void hf_bench_mark(void) { __asm__ volatile("" ::: "memory"); }

static uint8_t buffer[HF_VIS_BUFFER];
static HfVisual v;
static char line[32 + 18 * HF_VISUAL_MAX_PATCHES + 64];

static void put(char **c, float f)
{
    uint32_t u;
    memcpy(&u, &f, sizeof u);
    *(*c)++ = ' ';
    sh_hex32(c, u);
}

int main(void)
{
    const HfCamera cam = hf_vis_camera;
    const HfVisualSettings s = hf_vis_settings;
    float peaks[HF_VISUAL_MAX_PATCHES], ratios[HF_VISUAL_MAX_PATCHES];
    float yaw, delta;
    int k, i, n_used, n_inl, st;
    if (hf_visual_setup(&v, &s, &cam, buffer, sizeof buffer, 0.0f) != HF_VISUAL_OK) {
        sh_write0("setup failed\n");
        return 1;
    }
    for (k = 0; k < HF_VIS_N; ++k) {
        const uint8_t *frame = _binary_hf_visual_frames_raw_start + (size_t)k * HF_VIS_W * HF_VIS_H;
        char *c = line;
        hf_bench_mark();
        st = (int)hf_visual_process(&v, frame, HF_VIS_W, HF_VIS_H, HF_VIS_W, HF_VIS_FALLBACK);
        hf_bench_mark();
        (void)hf_visual_get_counts(&v, &n_used, &n_inl, peaks, ratios);
        (void)hf_visual_get_yaw(&v, &yaw);
        (void)hf_visual_get_delta(&v, &delta);
        sh_hex32(&c, (uint32_t)st);
        put(&c, yaw);
        put(&c, delta);
        *c++ = ' ';
        sh_hex32(&c, (uint32_t)(n_used * 256 + n_inl));
        for (i = 0; i < v.n_patches; ++i) {
            put(&c, peaks[i]);
            put(&c, ratios[i]);
        }
        *c++ = '\n';
        *c = '\0';
        sh_write0(line);
    }
    return 0;
}
