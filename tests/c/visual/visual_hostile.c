/*
 * Hostile frames and arguments for the C visual yaw, built with -fsanitize=address,undefined by
 * tests/c/visual/test_visual_hostile.py. Prints one line per case: "name status state_unchanged yaw_finite".
 * Frames come from a xorshift generator (texture = smoothed random bytes, so valid frames exist too).
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hf_visual.h"

#define W 752
#define H 480

static uint32_t rng = 88172645u;
static uint32_t next(void) { rng ^= rng << 13; rng ^= rng >> 17; rng ^= rng << 5; return rng; }

static HfVisual v, copy;
static uint8_t frame[H][W + 16], noise[H][W];

static float yaw_of(const HfVisual *x)
{
    float yaw = NAN;
    (void)hf_visual_get_yaw(x, &yaw);
    return yaw;
}

/* frames that ended with this status; 0 for a status the getter refuses (its output is left untouched) */
static unsigned count_of(const HfVisual *x, int status)
{
    uint32_t n = 0u;
    (void)hf_visual_get_status_count(x, status, &n);
    return (unsigned)n;
}

static void report(const char *name, int status, int must_keep)
{
    const int same = memcmp(&v, &copy, sizeof v) == 0;
    printf("%s %d %d %d\n", name, status, same, isfinite(yaw_of(&v)) ? 1 : 0);
    if (must_keep && !same) {
        printf("STATE CHANGED %s\n", name);
    }
}

/* A smooth texture shifted by (dx, dy) pixels: moving content for valid frames. */
static void texture(int dx, int dy)
{
    int x, y;
    for (y = 0; y < H; ++y)
        for (x = 0; x < W; ++x) {
            const int u = x + dx, w = y + dy;
            frame[y][x] = (uint8_t)(128 + 60 * sin(0.11 * u + 0.3 * sin(0.05 * w)) + 40 * cos(0.07 * w - 0.02 * u) +
                                    (noise[(w + H) % H][(u + W) % W] & 15));
        }
}

int main(void)
{
    static uint8_t buffer[400000];
    HfCamera cam = {W, H, 458.0f, 458.0f, 367.0f, 248.0f, HF_CAMERA_RADTAN, {0}, {1, 0, 0, 0, -1, 0, 0, 0, -1}};
    HfCamera bad = cam;
    HfVisualSettings s = hf_visual_default_settings;
    int x, y, st;
    size_t need = hf_visual_buffer_bytes(&s, &cam);
    for (y = 0; y < H; ++y)
        for (x = 0; x < W; ++x) noise[y][x] = (uint8_t)next();
    printf("buffer_bytes %lu 1 1\n", (unsigned long)need);
    bad.fu = 0.0f;
    printf("setup_zero_focal %d 1 1\n", hf_visual_setup(&v, &s, &bad, buffer, sizeof buffer, 0.0f));
    bad.fu = -458.0f;
    printf("setup_negative_focal %d 1 1\n", hf_visual_setup(&v, &s, &bad, buffer, sizeof buffer, 0.0f));
    bad = cam; bad.fv = NAN;
    printf("setup_nan_focal %d 1 1\n", hf_visual_setup(&v, &s, &bad, buffer, sizeof buffer, 0.0f));
    bad = cam; bad.width = 40; bad.height = 30;
    printf("setup_image_smaller_than_patch %d 1 1\n", hf_visual_setup(&v, &s, &bad, buffer, sizeof buffer, 0.0f));
    printf("setup_small_buffer %d 1 1\n", hf_visual_setup(&v, &s, &cam, buffer, need - 9, 0.0f));
    printf("setup_null %d 1 1\n", hf_visual_setup(NULL, &s, &cam, buffer, sizeof buffer, 0.0f));
    if (hf_visual_setup(&v, NULL, &cam, buffer, sizeof buffer, 0.5f) != HF_VISUAL_OK) {
        return 1;
    }
    texture(0, 0);
    memcpy(&copy, &v, sizeof v);
    report("null_frame", hf_visual_process(&v, NULL, W, H, W, 0.0f), 1);
    report("null_state", hf_visual_process(NULL, &frame[0][0], W, H, W, 0.0f), 1);
    report("zero_size", hf_visual_process(&v, &frame[0][0], 0, 0, W, 0.0f), 1);
    report("stride_below_width", hf_visual_process(&v, &frame[0][0], W, H, W - 1, 0.0f), 1);
    report("frame_smaller_than_grid", hf_visual_process(&v, &frame[0][0], 48, 40, 48, 0.0f), 1);
    report("negative_size", hf_visual_process(&v, &frame[0][0], -W, H, W, 0.0f), 1);
    st = hf_visual_process(&v, &frame[0][0], W, H, W + 16, NAN);  /* padded rows */
    memcpy(&copy, &v, sizeof v);
    report("first_frame", st, 0);
    texture(2, 1);
    st = hf_visual_process(&v, &frame[0][0], W, H, W + 16, NAN);
    report("textured_moved", st, 0);
    memset(frame, 0, sizeof frame);
    report("all_black", hf_visual_process(&v, &frame[0][0], W, H, W + 16, 0.0f), 0);
    memset(frame, 255, sizeof frame);
    report("all_white", hf_visual_process(&v, &frame[0][0], W, H, W + 16, 0.0f), 0);
    for (y = 0; y < H; ++y)
        for (x = 0; x < W; ++x) frame[y][x] = (uint8_t)(128 + (int)(next() % 7u) - 3);
    report("pure_noise", hf_visual_process(&v, &frame[0][0], W, H, W + 16, 2.0f), 0);
    for (st = 0; st < 5; ++st) {
        for (y = 0; y < H; ++y)
            for (x = 0; x < W; ++x) frame[y][x] = (uint8_t)next();
        report("random_bytes", hf_visual_process(&v, &frame[0][0], W, H, W + 16, NAN), 0);
    }
    printf("counts %u %u %u\n", count_of(&v, HF_VISUAL_OK),
           count_of(&v, HF_VISUAL_WEAK_PEAKS), count_of(&v, 99));
    /* the lean configuration (no spectra cache) in a buffer of exactly its size */
    s.cache_spectra = 0;
    need = hf_visual_buffer_bytes(&s, &cam);
    if (hf_visual_setup(&v, &s, &cam, buffer + sizeof buffer - need, need, 0.0f) != HF_VISUAL_OK) {
        return 1;
    }
    texture(0, 0);
    report("lean_first_frame", hf_visual_process(&v, &frame[0][0], W, H, W + 16, NAN), 0);
    texture(-2, 1);
    report("lean_textured_moved", hf_visual_process(&v, &frame[0][0], W, H, W + 16, NAN), 0);
    for (y = 0; y < H; ++y)
        for (x = 0; x < W; ++x) frame[y][x] = (uint8_t)next();
    report("lean_random_bytes", hf_visual_process(&v, &frame[0][0], W, H, W + 16, NAN), 0);
    s.cache_spectra = 2;
    printf("setup_bad_cache_flag %d 1 1\n", hf_visual_setup(&v, &s, &cam, buffer, sizeof buffer, 0.0f));
    return 0;
}
