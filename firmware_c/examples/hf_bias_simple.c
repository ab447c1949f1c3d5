/* The bias-aware filter, the recommended one, at its smallest: a level IMU turning at a constant rate
 * about body z with a constant gyro bias, sampled at 200 Hz, and a camera yaw every 10th sample. The filter
 * learns the bias; replace the constants with your sensors' data. */
#include <stdio.h>

#include "hf_bias.h"

#define SAMPLE_PERIOD 0.005 /* s: the IMU's sample period */
#define YAW_RATE 0.1        /* rad/s */

int main(void)
{
    const hf_real bias[3] = {(hf_real)0.004, (hf_real)-0.003, (hf_real)0.002}; /* rad/s, unknown to the filter */
    const hf_real gyro[3] = {bias[0], bias[1], (hf_real)YAW_RATE + bias[2]};    /* rad/s: the gyroscope sample */
    const hf_real acc[3] = {0, 0, (hf_real)9.81};                              /* m/s^2: the accelerometer */
    hf_real q[4], rpy[3], bg[3];
    HfBias f;
    int k;
    if (hf_bias_setup(&f, NULL) != HF_OK || hf_bias_init(&f, acc, 0) != HF_OK) {
        return 1; /* NULL: hf_bias_default_settings */
    }
    for (k = 1; k <= 2000; ++k) { /* each IMU sample: predict with the gyro, correct with gravity */
        if (hf_bias_predict(&f, gyro, (hf_real)SAMPLE_PERIOD) != HF_OK || hf_bias_update_accel(&f, acc) != HF_OK) {
            return 1;
        }
        if (k % 10 == 0 && hf_bias_update_heading(&f, (hf_real)(YAW_RATE * SAMPLE_PERIOD * k)) != HF_OK) {
            return 1; /* each camera frame: its visual yaw (here the true one) */
        }
        if (k % 200 == 0 && hf_bias_get_quaternion(&f, q) == HF_OK && hf_bias_get_euler(&f, rpy) == HF_OK &&
            hf_bias_get_gyro_bias(&f, bg) == HF_OK) {
            printf("t %.1f s: roll %.6f, pitch %.6f, yaw %.6f rad; q0 %.6f; gyro bias %.5f %.5f %.5f rad/s\n",
                   SAMPLE_PERIOD * k, (double)rpy[0], (double)rpy[1], (double)rpy[2], (double)q[0], (double)bg[0],
                   (double)bg[1], (double)bg[2]);
        }
    }
    return 0;
}
