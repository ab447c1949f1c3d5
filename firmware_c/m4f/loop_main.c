/*
 * The whole loop on QEMU's mps2-an386 (Cortex-M4F) as a firmware runs it, and the same source on the host
 * (bench/m4f_loop.py builds both; tests/m4f/test_loop_m4f.py compares their output bit for bit).
 *
 * A cooperative scheduler over the IMU ticks (200 Hz): every tick reads one IMU record by semihosting (the
 * timer's sample), runs the filter task (hf_bias with hf_bias_default_settings: predict, push the yaw increment
 * into hf_heading_delay, accelerometer update) and then, on the tick whose heading has become available, fuses
 * that heading at its real age. A record that carries a frame index is the tick at which a camera frame was
 * exposed: the frame is read by semihosting (the camera's DMA) and the visual task (hf_visual, paper mode)
 * measures its yaw. The result is held back and released HF_LOOP_LATENCY_TICKS ticks after the capture, when a
 * background task running behind the IMU interrupt would have finished it (the visual yaw does not depend on
 * the filter's later state, so processing it at once and releasing it late gives the same numbers). At the
 * release, hf_heading_delay_age finds the age from the capture time, and hf_heading_delay_compensate moves the
 * heading to the present before hf_bias_update_heading_sigma.
 *
 * Output (semihosting), one line per IMU tick, 32-bit words in hex: the tick, the quaternion (w x y z) and the
 * gyro bias as float bits, the filter word (predict status | accel status << 8), the heading word (fuse status
 * | age << 8, or ffffffff when no heading was released) and the visual word (the frame's HfVisualStatus, or
 * ffffffff when no frame was exposed) with the frame's yaw bits.
 * Marks (hf_bench_mark, counted by firmware_c/measure.py): before and after every tick's filter task (heading
 * fusion included), and before and after every hf_visual_process.
 *
 * Inputs: hf_loop_inputs.h gives HF_LOOP_IMU_PATH, HF_LOOP_FRAMES_PATH and HF_LOOP_LATENCY_TICKS, and
 * includes hf_visual_inputs.h (visual_binding.write_arm_inputs: HF_VIS_W, HF_VIS_H, HF_VIS_BUFFER,
 * hf_vis_camera, hf_vis_settings). The IMU file holds 32-byte little-endian records: t_us (uint32, since the
 * first sample), gyro[3] (rad/s) and acc[3] (m/s^2) as float, and the index of the frame exposed at this
 * sample or ffffffff; the frames file holds the exposed frames in order, HF_VIS_W x HF_VIS_H bytes each.
 */
#include <stdint.h>
#include <string.h>

#include "hf_bias.h"
#include "hf_heading_delay.h"
#include "hf_loop_inputs.h"
#include "hf_visual.h"
#include "semihost.h"

#define NOINLINE __attribute__((noinline))
NOINLINE void hf_bench_mark(void);
NOINLINE void hf_bench_mark(void) { __asm__ volatile("" ::: "memory"); }

#define HF_LOOP_NONE 0xffffffffu

typedef struct {
    uint32_t t_us;
    float gyro[3];
    float acc[3];
    uint32_t frame;
} ImuRecord;

typedef struct {
    uint32_t ready_tick; /* HF_LOOP_NONE: no heading waiting */
    uint32_t t_capture_us;
    float yaw;
} Pending;

static HfBias f;
static HfHeadingDelay h;
static HfVisual v;
static int filter_ready, visual_ready;
static uint8_t vis_buffer[HF_VIS_BUFFER];
static uint8_t frame[HF_VIS_W * HF_VIS_H];

static uint32_t bits(float x)
{
    uint32_t u;
    memcpy(&u, &x, sizeof u);
    return u;
}

/* The filter task of one tick: init on the first sample, then predict, push, accelerometer update. */
static uint32_t imu_task(const ImuRecord *r, uint32_t *prev_t_us)
{
    float rpy[3], before, dt;
    HfStatus st, st_acc;
    if (!filter_ready) {
        st = hf_bias_init(&f, r->acc, 0.0f);
        filter_ready = st == HF_OK;
        *prev_t_us = r->t_us;
        return (uint32_t)st;
    }
    dt = (float)(r->t_us - *prev_t_us) * 1e-6f;
    *prev_t_us = r->t_us;
    (void)hf_bias_get_euler(&f, rpy);
    before = rpy[2];
    st = hf_bias_predict(&f, r->gyro, dt);
    if (st == HF_OK) {
        (void)hf_bias_get_euler(&f, rpy);
        (void)hf_heading_delay_push(&h, r->t_us, dt, before, rpy[2]);
    }
    st_acc = hf_bias_update_accel(&f, r->acc);
    return (uint32_t)st | (uint32_t)st_acc << 8;
}

/* The released heading, moved from its capture to the present and fused. */
static uint32_t fuse_heading(const Pending *p)
{
    uint32_t age = 0;
    float yaw_now = 0.0f, sigma_now = 0.0f;
    HfStatus st = hf_heading_delay_age(&h, p->t_capture_us, &age);
    if (st == HF_OK) {
        st = hf_heading_delay_compensate(&h, age, p->yaw, f.settings.heading_sigma, &yaw_now, &sigma_now);
    }
    if (st == HF_OK) {
        st = hf_bias_update_heading_sigma(&f, yaw_now, sigma_now);
    }
    return (uint32_t)st | age << 8;
}

/* The visual task of a frame exposed at tick k: its yaw, held back until tick k + HF_LOOP_LATENCY_TICKS. */
static uint32_t visual_task(const ImuRecord *r, uint32_t k, Pending *p, float *yaw)
{
    const HfCamera cam = hf_vis_camera;
    const HfVisualSettings s = hf_vis_settings;
    float rpy[3] = {0.0f, 0.0f, 0.0f};
    int st;
    (void)hf_bias_get_euler(&f, rpy); /* the filter's yaw: the chain's start and its fallback */
    if (!visual_ready) {
        if (hf_visual_setup(&v, &s, &cam, vis_buffer, sizeof vis_buffer, rpy[2]) != HF_VISUAL_OK) {
            return HF_VISUAL_ERR_ARG;
        }
        visual_ready = 1;
    }
    hf_bench_mark();
    st = (int)hf_visual_process(&v, frame, HF_VIS_W, HF_VIS_H, HF_VIS_W, rpy[2]);
    hf_bench_mark();
    (void)hf_visual_get_yaw(&v, yaw);
    if (st == HF_VISUAL_OK) {
        p->ready_tick = k + HF_LOOP_LATENCY_TICKS;
        p->t_capture_us = r->t_us;
        p->yaw = *yaw;
    }
    return (uint32_t)st;
}

static void print_tick(uint32_t k, uint32_t filter_word, uint32_t heading_word, uint32_t visual_word, float vis_yaw)
{
    char line[16 * 9 + 2], *c = line;
    float q[4], bg[3];
    uint32_t words[12];
    int i;
    (void)hf_bias_get_quaternion(&f, q);
    (void)hf_bias_get_gyro_bias(&f, bg);
    words[0] = k;
    for (i = 0; i < 4; ++i) words[1 + i] = bits(q[i]);
    for (i = 0; i < 3; ++i) words[5 + i] = bits(bg[i]);
    words[8] = filter_word;
    words[9] = heading_word;
    words[10] = visual_word;
    words[11] = bits(vis_yaw);
    for (i = 0; i < 12; ++i) {
        sh_hex32(&c, words[i]);
        *c++ = i == 11 ? '\n' : ' ';
    }
    *c = '\0';
    sh_write0(line);
}

int main(void)
{
    ImuRecord r;
    Pending p = {HF_LOOP_NONE, 0u, 0.0f};
    uint32_t k, prev_t_us = 0u;
    int imu = sh_open(HF_LOOP_IMU_PATH), frames = sh_open(HF_LOOP_FRAMES_PATH);
    if (imu < 0 || frames < 0) {
        sh_write0("cannot open the inputs\n");
        return 1;
    }
    if (hf_bias_setup(&f, &hf_bias_default_settings) != HF_OK ||
        hf_heading_delay_setup(&h, hf_bias_default_settings.gyro_noise_density) != HF_OK) {
        return 2;
    }
    for (k = 0u; sh_read(imu, &r, (uint32_t)sizeof r) == 0u; ++k) {
        uint32_t filter_word, heading_word = HF_LOOP_NONE, visual_word = HF_LOOP_NONE;
        float vis_yaw = 0.0f;
        hf_bench_mark();
        filter_word = imu_task(&r, &prev_t_us);
        if (p.ready_tick == k) {
            heading_word = fuse_heading(&p);
            p.ready_tick = HF_LOOP_NONE;
        }
        hf_bench_mark();
        if (r.frame != HF_LOOP_NONE) {
            if (sh_read(frames, frame, (uint32_t)sizeof frame) != 0u) return 3;
            visual_word = visual_task(&r, k, &p, &vis_yaw);
        }
        print_tick(k, filter_word, heading_word, visual_word, vis_yaw);
    }
    sh_close(imu);
    sh_close(frames);
    return 0;
}
