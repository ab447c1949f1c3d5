/*
 * hoverfuse: quaternion EKF fusing a gyro, an accelerometer and a visual yaw
 * (Araguás et al., J Intell Robot Syst 2014). C99, no heap, no mutable globals.
 *
 * Conventions: q = [q0 q1 q2 q3], scalar first, Hamilton, body-to-world, world z up; SI units and
 * radians; the accelerometer reads +g on body z when level and still.
 *
 * Usage:
 *   HfEkf ekf;
 *   hf_ekf_setup(&ekf, NULL);                 // NULL: hf_ekf_default_settings
 *   hf_ekf_init(&ekf, acc, 0.0f);             // first accelerometer sample, initial yaw
 *   every IMU sample:   hf_ekf_predict(&ekf, gyro, dt); hf_ekf_update_accel(&ekf, acc);
 *   every camera frame: hf_ekf_update_heading(&ekf, visual_yaw);
 *   hf_ekf_get_quaternion(&ekf, q); hf_ekf_get_euler(&ekf, rpy);
 *
 *   or a whole buffer of samples at once: hf_ekf_run_batch(&ekf, n, gyro, acc, dt, yaw, q_out, NULL, status);
 *
 * Every call returns an HfStatus. Anything but HF_OK leaves the state (q and Sigma, so
 * P) bit-identical (a gated update also records its innovation, flags and counters); an error (HF_ERR_*)
 * leaves the whole struct bit-identical.
 * Build with -DHF_DOUBLE for the double-precision variant (against ekf/generated/double).
 */
#ifndef HF_EKF_H
#define HF_EKF_H

#include <stddef.h>
#include <stdint.h>

#include "hf_real.h"
#include "hf_status.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct {
    hf_real gyro_noise_density;      /* rad/s/sqrt(Hz); per-sample variance density^2/dt */
    hf_real gyro_sigma;              /* rad/s per sample; > 0 overrides the density */
    hf_real accel_sigma;             /* m/s^2 per sample: R_a = sigma^2 I3 */
    hf_real heading_sigma;           /* rad: R_h = sigma^2 I2 on [cos psi, sin psi] */
    hf_real gravity;                 /* m/s^2 */
    hf_real initial_tilt_sigma;      /* rad, roll and pitch at hf_ekf_init */
    hf_real initial_yaw_sigma;       /* rad, yaw at hf_ekf_init */
    hf_real dt_max;                  /* s: larger steps are rejected */
    hf_real gyro_max;                /* rad/s per axis */
    hf_real accel_max;               /* m/s^2 per axis */
    hf_real accel_norm_gate;         /* skip accel update if | |a|/g - 1 | > gate; 0 = off */
    hf_real accel_innovation_gate;   /* chi-square (3 dof) gate on the accel NIS; 0 = off */
    hf_real heading_innovation_gate; /* chi-square (2 dof) gate on the heading NIS; 0 = off */
} HfEkfSettings;

extern const HfEkfSettings hf_ekf_default_settings;

/* Status flags of the most recent calls (hf_ekf_get_flags). */
#define HF_EKF_FLAG_INITIALIZED       0x01u
#define HF_EKF_FLAG_ACCEL_SKIPPED     0x02u /* last accel update skipped: dynamic acceleration */
#define HF_EKF_FLAG_ACCEL_REJECTED    0x04u /* last accel update failed its gate */
#define HF_EKF_FLAG_HEADING_REJECTED  0x08u /* last heading update failed its gate */

/* The filter. Treat the members as private: use the functions below. Each group is one array because
 * the generated kernels take it as one pointer (fewer arguments, none on an MCU's stack). */
/* The state: q and Sigma, the covariance of the world-frame attitude error delta (q + E(q) delta, a
 * rotation by 2 delta, E(q) = [e1 x q, e2 x q, e3 x q]). The paper's 4x4 P is E Sigma E^T + 1e-6 q q^T
 * (hf_ekf_get_covariance): every step of the 4-state filter keeps P of that form, so 6 numbers carry it. */
typedef struct {
    hf_real x[10]; /* q (4), then Sigma's upper triangle row by row: S00 S01 S02 S11 S12 S22 */
} HfEkfState;

typedef struct { /* the last accelerometer update's innovation y (3), its covariance S (upper, 6), NIS */
    hf_real v[10];
} HfEkfAccelInnovation;

typedef struct { /* the same for the heading: y (2), S (3), NIS */
    hf_real v[6];
} HfEkfHeadingInnovation;

typedef struct {
    HfEkfSettings settings;
    HfEkfState state;
    HfEkfAccelInnovation accel;
    HfEkfHeadingInnovation heading;
    uint32_t flags;
    uint32_t n_accel_skipped;
    uint32_t n_accel_rejected;
    uint32_t n_heading_rejected;
} HfEkf;

/* Check settings: every sigma, gravity, dt_max, gyro_max and accel_max finite and > 0, gates >= 0. */
HfStatus hf_ekf_settings_check(const HfEkfSettings *settings);

/* Store the settings (NULL: defaults) and clear the state; the filter is not yet initialized. */
HfStatus hf_ekf_setup(HfEkf *ekf, const HfEkfSettings *settings);

/* Initialize q from one accelerometer sample (roll, pitch) and a yaw; P from the initial sigmas. */
HfStatus hf_ekf_init(HfEkf *ekf, const hf_real acc[3], hf_real yaw);

/* Propagate by one gyro sample (rad/s, body frame) over dt seconds. */
HfStatus hf_ekf_predict(HfEkf *ekf, const hf_real gyro[3], hf_real dt);

/* Correct with one accelerometer sample (m/s^2, body frame) as a gravity measurement. */
HfStatus hf_ekf_update_accel(HfEkf *ekf, const hf_real acc[3]);

/* Correct with a measured yaw (rad, any range: it enters as [cos yaw, sin yaw]). */
HfStatus hf_ekf_update_heading(HfEkf *ekf, hf_real yaw);

/* The same with this measurement's own sigma (rad, finite and > 0; else HF_ERR_NONFINITE / HF_ERR_RANGE),
 * e.g. from the visual fit's quality. */
HfStatus hf_ekf_update_heading_sigma(HfEkf *ekf, hf_real yaw, hf_real sigma);

/*
 * Run n IMU samples in one call: per sample k, hf_ekf_predict(gyro[3k..], dt[k]), hf_ekf_update_accel(acc[3k..])
 * and, when yaw is not NULL and yaw[k] is not NaN, hf_ekf_update_heading(yaw[k]). Each call runs even if an
 * earlier one of the sample failed (a failed call leaves the state untouched). Outputs, each optional
 * (NULL): q after the sample (n x 4), P's upper triangle after it (n x 10), and the sample's first
 * non-OK status (n). Returns HF_ERR_ARG for a NULL filter or input, else the batch's first non-OK status.
 */
HfStatus hf_ekf_run_batch(HfEkf *ekf, size_t n, const hf_real *gyro, const hf_real *acc, const hf_real *dt,
                      const hf_real *yaw, hf_real *q_out, hf_real *P_out, uint8_t *status_out);

/* The getters return HF_ERR_ARG for a NULL filter or a NULL required output, else HF_OK. */
HfStatus hf_ekf_get_quaternion(const HfEkf *ekf, hf_real q[4]);
HfStatus hf_ekf_get_covariance(const HfEkf *ekf, hf_real P[16]); /* the paper's 4x4 P, row-major */
/* Sigma (3x3 row-major): covariance of the world-frame rotation error, in (half-angle) radians^2:
 * 4 Sigma is the covariance of the rotation vector; its last diagonal entry is about the vertical. */
HfStatus hf_ekf_get_error_covariance(const HfEkf *ekf, hf_real Sigma[9]);
HfStatus hf_ekf_get_euler(const HfEkf *ekf, hf_real rpy[3]); /* roll, pitch, yaw (Z-Y-X) */
/* Last accel innovation y (3), its covariance S (3x3 row-major) and NIS; the outputs are optional (NULL). */
HfStatus hf_ekf_get_accel_innovation(const HfEkf *ekf, hf_real y[3], hf_real S[9], hf_real *nis);
HfStatus hf_ekf_get_heading_innovation(const HfEkf *ekf, hf_real y[2], hf_real S[4], hf_real *nis);
/* The HF_EKF_FLAG_* bits. */
HfStatus hf_ekf_get_flags(const HfEkf *ekf, uint32_t *flags);
/* Updates skipped (dynamic acceleration) or rejected by the gates since hf_ekf_setup; outputs optional. */
HfStatus hf_ekf_get_counters(const HfEkf *ekf, uint32_t *accel_skipped, uint32_t *accel_rejected,
                         uint32_t *heading_rejected);

#ifdef __cplusplus
}
#endif

#endif /* HF_EKF_H */
