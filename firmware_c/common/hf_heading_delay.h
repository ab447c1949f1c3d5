/*
 * hoverfuse delayed headings: a heading measured at a past sample, moved to the filter's present. C99, no heap,
 * no mutable globals; works with every filter (hf_ekf, hf_bias) through its public calls.
 *
 * A camera frame's yaw is ready one processing time after its exposure; meanwhile the IMU loop runs on. The
 * history keeps, for each of the last HF_HEADING_DELAY_CAPACITY predictions, the yaw increment that the
 * prediction alone made (its yaw after minus its yaw before, wrapped), its dt and its time. A heading captured
 * `age` predictions ago becomes the heading now:
 *     yaw_now   = wrap(yaw_meas + sum of the last `age` increments)
 *     sigma_now = sqrt(sigma^2 + gyro_noise^2 * (sum of their dt))
 * which the caller then fuses with the filter's own hf_*_update_heading_sigma. Updates between capture and
 * now (accelerometer, other headings) move the estimate but never enter: only predictions are pushed.
 * The derivation, and why this rather than a delayed fusion horizon: docs/heading_delay.md.
 *
 * Usage (the bias-aware filter; hf_ekf alike):
 *   static HfHeadingDelay h;
 *   hf_heading_delay_setup(&h, s.gyro_noise_density);
 *   every IMU sample:  hf_bias_get_euler(&f, rpy); before = rpy[2];
 *                      if (hf_bias_predict(&f, gyro, dt) == HF_OK) {
 *                          hf_bias_get_euler(&f, rpy); hf_heading_delay_push(&h, t_us, dt, before, rpy[2]); }
 *                      hf_bias_update_accel(&f, acc);
 *   a frame exposed at t_cap_us, its yaw ready now:
 *                      hf_heading_delay_age(&h, t_cap_us, &age);
 *                      if (hf_heading_delay_compensate(&h, age, yaw, sigma, &yaw_now, &sigma_now) == HF_OK)
 *                          hf_bias_update_heading_sigma(&f, yaw_now, sigma_now);
 *
 * Every call returns an HfStatus; an error leaves the history and every output untouched.
 */
#ifndef HF_HEADING_DELAY_H
#define HF_HEADING_DELAY_H

#include <stdint.h>

#include "hf_real.h"
#include "hf_status.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Predictions kept: 64 = 320 ms at 200 Hz; a heading older than the history is refused. Settable at compile
 * time (-DHF_HEADING_DELAY_CAPACITY=N, N >= 1): 12 bytes a prediction in float, 20 in double. */
#ifndef HF_HEADING_DELAY_CAPACITY
#define HF_HEADING_DELAY_CAPACITY 64
#endif

typedef struct {
    hf_real increment[HF_HEADING_DELAY_CAPACITY]; /* rad: the prediction's yaw increment, in (-pi, pi] */
    hf_real dt[HF_HEADING_DELAY_CAPACITY];        /* s: the prediction's dt */
    uint32_t t_us[HF_HEADING_DELAY_CAPACITY];     /* the caller's time at the prediction's end (wraps) */
    uint32_t next;                                /* the slot the next push writes */
    uint32_t count;                               /* predictions held, <= HF_HEADING_DELAY_CAPACITY */
    hf_real gyro_noise;                           /* rad/s/sqrt(Hz): the yaw rate's noise density */
} HfHeadingDelay;

/* An empty history; gyro_noise >= 0 and finite (the filter's gyro noise density; for the paper's filter
 * gyro_sigma * sqrt(dt), its per-sample sigma as a density). HF_ERR_ARG otherwise. */
HfStatus hf_heading_delay_setup(HfHeadingDelay *h, hf_real gyro_noise);
/* Forget every prediction (after a filter init or restart: increments before it no longer apply). */
HfStatus hf_heading_delay_reset(HfHeadingDelay *h);
/* After each accepted prediction: the filter's yaw just before and just after it (rad), its dt (> 0, s) and
 * the time at its end (any monotonic microsecond clock; differences are taken modulo 2^32). The oldest
 * prediction is dropped when the history is full. HF_ERR_NONFINITE, HF_ERR_DT (dt <= 0), HF_ERR_ARG (NULL). */
HfStatus hf_heading_delay_push(HfHeadingDelay *h, uint32_t t_us, hf_real dt, hf_real yaw_before,
                               hf_real yaw_after);
/* The age, in predictions, of a heading captured at t_capture_us: the predictions that ended after it. A capture
 * at or after the newest prediction has age 0; HF_ERR_RANGE when it is before the oldest prediction held. */
HfStatus hf_heading_delay_age(const HfHeadingDelay *h, uint32_t t_capture_us, uint32_t *age);
/* The heading yaw (rad, sigma > 0) captured `age` predictions ago, as the heading now (yaw_now in (-pi, pi],
 * sigma_now inflated by the gyro noise over the age). HF_ERR_RANGE when age exceeds the predictions held
 * (beyond the capacity, or not yet filled), HF_ERR_NONFINITE, HF_ERR_ARG (NULL, sigma <= 0). */
HfStatus hf_heading_delay_compensate(const HfHeadingDelay *h, uint32_t age, hf_real yaw, hf_real sigma,
                                     hf_real *yaw_now, hf_real *sigma_now);
/* The predictions held (0 .. HF_HEADING_DELAY_CAPACITY). */
HfStatus hf_heading_delay_get_count(const HfHeadingDelay *h, uint32_t *count);

#ifdef __cplusplus
}
#endif

#endif /* HF_HEADING_DELAY_H */
