/*
 * Hostile frames and arguments for the C keyframe tracker (improved mode), built with
 * -fsanitize=address,undefined by tests/c/visual/test_keyframe_c.py. Prints one line per case:
 * "name status state_unchanged yaw_finite". Frames come from a xorshift generator (texture = smooth
 * patterns plus random bytes, so valid frames exist too).
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hf_keyframe.h"

#define W 752
#define H 480

static uint32_t rng = 2463534242u;
static uint32_t next(void) { rng ^= rng << 13; rng ^= rng >> 17; rng ^= rng << 5; return rng; }

static HfKeyframe k, copy;
static uint8_t frame[H][W + 16], noise[H][W];

static float yaw_of(const HfKeyframe *x)
{
    float yaw = NAN;
    (void)hf_keyframe_get_yaw(x, &yaw);
    return yaw;
}

/* frames that ended with this status; 0 for a status the getter refuses (its output is left untouched) */
static unsigned count_of(const HfKeyframe *x, int status)
{
    uint32_t n = 0u;
    (void)hf_keyframe_get_status_count(x, status, &n);
    return (unsigned)n;
}

static void report(const char *name, int status, int must_keep)
{
    const int same = memcmp(&k, &copy, sizeof k) == 0;
    printf("%s %d %d %d\n", name, status, same, isfinite(yaw_of(&k)) ? 1 : 0);
    if (must_keep && !same) {
        printf("STATE CHANGED %s\n", name);
    }
}

/* A textured floor shifted by (dx, dy) pixels. */
static void texture(int dx, int dy)
{
    int x, y;
    for (y = 0; y < H; ++y)
        for (x = 0; x < W; ++x) {
            const int u = x + dx, w = y + dy;
            frame[y][x] = (uint8_t)(128 + 50 * sin(0.11 * u + 0.3 * sin(0.05 * w)) + 30 * cos(0.07 * w - 0.02 * u) +
                                    (noise[(w + 2 * H) % H][(u + 2 * W) % W] & 31) - 16);
        }
}

static void setup_cases(const HfCamera *cam, uint8_t *buffer, size_t size)
{
    HfKeyframeSettings s = hf_keyframe_default_settings;
    HfCamera bad = *cam;
    const size_t need = hf_keyframe_buffer_bytes(&s, cam);
    bad.fu = 0.0f;
    printf("setup_zero_focal %d 1 1\n", hf_keyframe_setup(&k, &s, &bad, buffer, size, 0.0f));
    bad.fu = -458.0f;
    printf("setup_negative_focal %d 1 1\n", hf_keyframe_setup(&k, &s, &bad, buffer, size, 0.0f));
    bad = *cam; bad.fv = NAN;
    printf("setup_nan_focal %d 1 1\n", hf_keyframe_setup(&k, &s, &bad, buffer, size, 0.0f));
    bad = *cam; bad.width = 60; bad.height = 40;
    printf("setup_image_smaller_than_window %d 1 1\n", hf_keyframe_setup(&k, &s, &bad, buffer, size, 0.0f));
    bad = *cam; bad.width = 3000; bad.height = 2000;  /* more window candidates than hf_texture's table */
    printf("setup_too_many_candidates %d 1 1\n", hf_keyframe_setup(&k, &s, &bad, buffer, size, 0.0f));
    printf("setup_small_buffer %d 1 1\n", hf_keyframe_setup(&k, &s, cam, buffer, need - 9, 0.0f));
    printf("setup_null %d 1 1\n", hf_keyframe_setup(NULL, &s, cam, buffer, size, 0.0f));
    printf("setup_null_buffer %d 1 1\n", hf_keyframe_setup(&k, &s, cam, NULL, size, 0.0f));
    printf("setup_nan_yaw %d 1 1\n", hf_keyframe_setup(&k, &s, cam, buffer, size, NAN));
    s.n_windows = 0;
    printf("setup_bad_settings %d 1 1\n", hf_keyframe_setup(&k, &s, cam, buffer, size, 0.0f));
    s = hf_keyframe_default_settings;
    s.readout_frames = 1.5f;  /* a readout longer than the frame interval */
    printf("setup_long_readout %d 1 1\n", hf_keyframe_setup(&k, &s, cam, buffer, size, 0.0f));
    s.readout_frames = NAN;
    printf("setup_nan_readout %d 1 1\n", hf_keyframe_setup(&k, &s, cam, buffer, size, 0.0f));
    s = hf_keyframe_default_settings;
    s.defer_key = 2;  /* a flag: 0 or 1 */
    printf("setup_bad_defer_key %d 1 1\n", hf_keyframe_setup(&k, &s, cam, buffer, size, 0.0f));
}

static void argument_cases(void)
{
    const float q_nan[4] = {NAN, 0.0f, 0.0f, 0.0f}, q_zero[4] = {0.0f, 0.0f, 0.0f, 0.0f};
    const float up_inf[3] = {0.0f, INFINITY, 1.0f}, up_zero[3] = {0.0f, 0.0f, 0.0f};
    memcpy(&copy, &k, sizeof k);
    report("null_frame", hf_keyframe_process(&k, NULL, W, H, W, NULL, NULL, 0.0f), 1);
    report("null_state", hf_keyframe_process(NULL, &frame[0][0], W, H, W, NULL, NULL, 0.0f), 1);
    report("zero_size", hf_keyframe_process(&k, &frame[0][0], 0, 0, W, NULL, NULL, 0.0f), 1);
    report("stride_below_width", hf_keyframe_process(&k, &frame[0][0], W, H, W - 1, NULL, NULL, 0.0f), 1);
    report("frame_smaller_than_windows", hf_keyframe_process(&k, &frame[0][0], 48, 40, 48, NULL, NULL, 0.0f), 1);
    report("negative_size", hf_keyframe_process(&k, &frame[0][0], -W, H, W, NULL, NULL, 0.0f), 1);
    report("nan_attitude", hf_keyframe_process(&k, &frame[0][0], W, H, W + 16, q_nan, NULL, 0.0f), 1);
    report("zero_attitude", hf_keyframe_process(&k, &frame[0][0], W, H, W + 16, q_zero, NULL, 0.0f), 1);
    report("inf_up", hf_keyframe_process(&k, &frame[0][0], W, H, W + 16, NULL, up_inf, 0.0f), 1);
    report("zero_up", hf_keyframe_process(&k, &frame[0][0], W, H, W + 16, NULL, up_zero, 0.0f), 1);
}

static void random_frame(void)
{
    int x, y;
    for (y = 0; y < H; ++y)
        for (x = 0; x < W; ++x) frame[y][x] = (uint8_t)next();
}

int main(void)
{
    static uint8_t buffer[300000];
    const HfCamera cam = {W, H, 458.0f, 458.0f, 367.0f, 248.0f, HF_CAMERA_RADTAN, {0}, {1, 0, 0, 0, -1, 0, 0, 0, -1}};
    const float level_q[4] = {1.0f, 0.0f, 0.0f, 0.0f}, tilted_q[4] = {0.99f, 0.05f, -0.03f, 0.1f};
    int x, y, i;
    for (y = 0; y < H; ++y)
        for (x = 0; x < W; ++x) noise[y][x] = (uint8_t)next();
    printf("buffer_bytes %lu 1 1\n", (unsigned long)hf_keyframe_buffer_bytes(&hf_keyframe_default_settings, &cam));
    setup_cases(&cam, buffer, sizeof buffer);
    if (hf_keyframe_setup(&k, NULL, &cam, buffer, sizeof buffer, 0.5f) != HF_VISUAL_OK) {
        return 1;
    }
    texture(0, 0);
    argument_cases();  /* before any key */
    report("first_frame", hf_keyframe_process(&k, &frame[0][0], W, H, W + 16, level_q, NULL, NAN), 0);
    argument_cases();  /* with a key */
    texture(2, 1);
    report("textured_moved", hf_keyframe_process(&k, &frame[0][0], W, H, W + 16, level_q, NULL, NAN), 0);
    memset(frame, 0, sizeof frame);
    report("all_black", hf_keyframe_process(&k, &frame[0][0], W, H, W + 16, level_q, NULL, 0.0f), 0);
    memset(frame, 255, sizeof frame);
    report("all_white", hf_keyframe_process(&k, &frame[0][0], W, H, W + 16, NULL, NULL, 0.0f), 0);
    for (y = 0; y < H; ++y)
        for (x = 0; x < W; ++x) frame[y][x] = (uint8_t)(128 + (int)(next() % 7u) - 3);
    report("pure_noise", hf_keyframe_process(&k, &frame[0][0], W, H, W + 16, tilted_q, NULL, 2.0f), 0);
    for (i = 0; i < 12; ++i) {  /* past max_failures: re-keys on noise, if it finds texture there */
        const float up[3] = {0.1f * (float)(i % 3), -0.05f, 1.0f};
        random_frame();
        report("random_bytes", hf_keyframe_process(&k, &frame[0][0], W, H, W + 16, i % 2 ? tilted_q : NULL,
                                                   i % 2 ? NULL : up, NAN), 0);
    }
    texture(0, 0);
    hf_keyframe_reset(&k, 1.0f);
    report("after_reset", hf_keyframe_process(&k, &frame[0][0], W, H, W + 16, NULL, NULL, NAN), 0);
    texture(-3, 2);
    report("after_reset_moved", hf_keyframe_process(&k, &frame[0][0], W, H, W + 16, NULL, NULL, NAN), 0);
    printf("counts %u %u %u\n", count_of(&k, HF_VISUAL_OK),
           count_of(&k, HF_VISUAL_DARK), count_of(&k, 99));
    return 0;
}
