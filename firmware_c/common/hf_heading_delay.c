/* hoverfuse delayed headings: the history of the predictions' yaw increments (hf_heading_delay.h). */
#include "hf_heading_delay.h"

#include <math.h>
#include <stddef.h>

#include "hf_macros.h"

HF_STATIC_ASSERT(capacity_positive, HF_HEADING_DELAY_CAPACITY >= 1);

#define HF_HEADING_DELAY_PI HF_R(3.14159265358979323846)
#define HF_HEADING_DELAY_TWO_PI HF_R(6.28318530717958647692)
/* The largest |yaw| taken (rad): below 2^20 the wrap's whole turns are exact in float (2^20 / 2pi < 2^24). */
#define HF_HEADING_DELAY_YAW_MAX HF_R(1048576.0)

static int is_finite(hf_real x)
{
    return x == x && x - x == HF_R(0.0); /* NaN fails the first, +-Inf the second */
}

/* x in (-pi, pi], for |x| <= HF_HEADING_DELAY_YAW_MAX: whole turns off (truncated), then one more if needed. */
static hf_real wrap(hf_real x)
{
    hf_real turns = (hf_real)(int32_t)(x / HF_HEADING_DELAY_TWO_PI);
    hf_real y = x - turns * HF_HEADING_DELAY_TWO_PI;
    if (y > HF_HEADING_DELAY_PI) {
        y -= HF_HEADING_DELAY_TWO_PI;
    } else if (y <= -HF_HEADING_DELAY_PI) {
        y += HF_HEADING_DELAY_TWO_PI;
    }
    return y;
}

static int yaw_ok(hf_real yaw)
{
    return hf_fabs(yaw) <= HF_HEADING_DELAY_YAW_MAX;
}

HfStatus hf_heading_delay_setup(HfHeadingDelay *h, hf_real gyro_noise)
{
    uint32_t i;
    if (h == NULL || !is_finite(gyro_noise) || gyro_noise < HF_R(0.0)) {
        return HF_ERR_ARG;
    }
    for (i = 0; i < HF_HEADING_DELAY_CAPACITY; ++i) {
        h->increment[i] = HF_R(0.0);
        h->dt[i] = HF_R(0.0);
        h->t_us[i] = 0u;
    }
    h->next = 0u;
    h->count = 0u;
    h->gyro_noise = gyro_noise;
    return HF_OK;
}

HfStatus hf_heading_delay_reset(HfHeadingDelay *h)
{
    if (h == NULL) {
        return HF_ERR_ARG;
    }
    return hf_heading_delay_setup(h, h->gyro_noise);
}

HfStatus hf_heading_delay_push(HfHeadingDelay *h, uint32_t t_us, hf_real dt, hf_real yaw_before,
                               hf_real yaw_after)
{
    if (h == NULL) {
        return HF_ERR_ARG;
    }
    if (!is_finite(dt) || !is_finite(yaw_before) || !is_finite(yaw_after)) {
        return HF_ERR_NONFINITE;
    }
    if (dt <= HF_R(0.0)) {
        return HF_ERR_DT;
    }
    if (!yaw_ok(yaw_before) || !yaw_ok(yaw_after)) {
        return HF_ERR_ARG;
    }
    h->increment[h->next] = wrap(wrap(yaw_after) - wrap(yaw_before));
    h->dt[h->next] = dt;
    h->t_us[h->next] = t_us;
    h->next = (h->next + 1u) % (uint32_t)HF_HEADING_DELAY_CAPACITY;
    if (h->count < (uint32_t)HF_HEADING_DELAY_CAPACITY) {
        h->count += 1u;
    }
    return HF_OK;
}

/* The slot of the prediction `back` pushes before the newest (back 0: the newest); back < count. */
static uint32_t slot(const HfHeadingDelay *h, uint32_t back)
{
    return (h->next + (uint32_t)HF_HEADING_DELAY_CAPACITY - 1u - back) % (uint32_t)HF_HEADING_DELAY_CAPACITY;
}

HfStatus hf_heading_delay_age(const HfHeadingDelay *h, uint32_t t_capture_us, uint32_t *age)
{
    uint32_t n = 0u;
    if (h == NULL || age == NULL) {
        return HF_ERR_ARG;
    }
    /* a prediction ended after the capture when its time is ahead of it (modulo 2^32, as a signed difference) */
    while (n < h->count && (int32_t)(h->t_us[slot(h, n)] - t_capture_us) > 0) {
        ++n;
    }
    if (n == h->count && h->count > 0u) {
        return HF_ERR_RANGE; /* every prediction held ended after the capture: its state is gone */
    }
    *age = n;
    return HF_OK;
}

HfStatus hf_heading_delay_compensate(const HfHeadingDelay *h, uint32_t age, hf_real yaw, hf_real sigma,
                                     hf_real *yaw_now, hf_real *sigma_now)
{
    hf_real sum = HF_R(0.0), elapsed = HF_R(0.0);
    uint32_t n;
    if (h == NULL || yaw_now == NULL || sigma_now == NULL) {
        return HF_ERR_ARG;
    }
    if (!is_finite(yaw) || !is_finite(sigma)) {
        return HF_ERR_NONFINITE;
    }
    if (sigma <= HF_R(0.0) || !yaw_ok(yaw)) {
        return HF_ERR_ARG;
    }
    if (age > h->count) {
        return HF_ERR_RANGE;
    }
    for (n = age; n > 0u; --n) { /* oldest first: the order pyref sums in */
        uint32_t i = slot(h, n - 1u);
        sum += h->increment[i];
        elapsed += h->dt[i];
    }
    *yaw_now = wrap(wrap(yaw) + wrap(sum));
    *sigma_now = hf_sqrt(sigma * sigma + h->gyro_noise * h->gyro_noise * elapsed);
    return HF_OK;
}

HfStatus hf_heading_delay_get_count(const HfHeadingDelay *h, uint32_t *count)
{
    if (h == NULL || count == NULL) {
        return HF_ERR_ARG;
    }
    *count = h->count;
    return HF_OK;
}
