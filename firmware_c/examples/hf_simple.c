/* The smallest use of the filter: a level IMU turning at a constant rate about body z, sampled at
 * 200 Hz, and a camera yaw every 10th sample. Replace the constants with your sensors' data. */
#include <stdio.h>

#include "hf_ekf.h"

#define SAMPLE_PERIOD 0.005 /* s: the IMU's sample period */
#define YAW_RATE 0.1        /* rad/s */

int main(void)
{
    const hf_real gyro[3] = {0, 0, (hf_real)YAW_RATE}; /* rad/s: the gyroscope sample */
    const hf_real acc[3] = {0, 0, (hf_real)9.81};      /* m/s^2: the accelerometer sample */
    hf_real rpy[3];
    HfEkf ekf;
    int k;
    if (hf_ekf_setup(&ekf, NULL) != HF_OK || hf_ekf_init(&ekf, acc, 0) != HF_OK) {
        return 1;
    }
    for (k = 1; k <= 2000; ++k) { /* each IMU sample: predict with the gyro, correct with gravity */
        if (hf_ekf_predict(&ekf, gyro, (hf_real)SAMPLE_PERIOD) != HF_OK || hf_ekf_update_accel(&ekf, acc) != HF_OK) {
            return 1;
        }
        if (k % 10 == 0 && hf_ekf_update_heading(&ekf, (hf_real)(YAW_RATE * SAMPLE_PERIOD * k)) != HF_OK) {
            return 1; /* each camera frame: its visual yaw (here the true one) */
        }
        if (k % 200 == 0 && hf_ekf_get_euler(&ekf, rpy) == HF_OK) {
            printf("t %.1f s: roll %.6f, pitch %.6f, yaw %.6f rad\n", SAMPLE_PERIOD * k, (double)rpy[0],
                   (double)rpy[1], (double)rpy[2]);
        }
    }
    return 0;
}
