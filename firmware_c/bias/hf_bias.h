/*
 * hoverfuse bias-aware filter: q, gyro bias and optionally accelerometer bias, with rest
 * detection, a zero-rate update and a pre-filtered gravity measurement. C99, no heap, no mutable globals.
 * Conventions as hf_ekf.h; the paper's 4-state filter (hf_ekf.h) is unchanged and stays available.
 *
 * Usage:
 *   HfBias f;
 *   HfBiasSettings s = hf_bias_default_settings;  s.model = HF_BIAS_MODEL_GYRO_ACCEL_BIAS;  // optional
 *   hf_bias_setup(&f, &s);
 *   hf_bias_init(&f, acc, 0.0f);   (then level_time seconds of accel samples level it: their mean)
 *   every IMU sample:   hf_bias_run_batch(&f, 1, gyro, acc, &dt, &yaw, NULL, NULL, NULL);
 *                       (yaw NaN when no camera frame came: then no heading update)
 *   or, the flexible path (a heading with its own sigma, other rates), the separate calls:
 *                       hf_bias_predict(&f, gyro, dt); hf_bias_update_accel(&f, acc);
 *                       every camera frame: hf_bias_update_heading(&f, yaw);
 *   the one-sample batch costs fewer M4F instructions than the separate calls (each call runs its own
 *   health test); the counts (tests/m4f/test_bias_m4f.py) are in docs/figures.md.
 *   hf_bias_get_quaternion(&f, q); hf_bias_get_euler(&f, rpy); hf_bias_get_gyro_bias(&f, bg);
 *   hf_bias_get_rest(&f, &at_rest); ...
 *   save the learnt state: hf_bias_get_state(&f, &st); at the next boot hf_bias_set_state(&f, &st)
 *   (validated like every step), or hf_bias_restart(&f, acc, yaw) to re-level keeping the biases.
 *
 * Every call returns an HfStatus (hf_status.h). An error (HF_ERR_*) leaves the struct bit-identical but for
 * its scratch (the kernels' results before the health test); HF_REJECTED_GATE keeps q, the biases and P,
 * and records the innovation, the pre-filter, the rest detector and the counters.
 */
#ifndef HF_BIAS_H
#define HF_BIAS_H

#include <stddef.h>
#include <stdint.h>

#include "hf_real.h"
#include "hf_status.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef enum {
    HF_BIAS_MODEL_GYRO_BIAS = 0,      /* error state [dtheta, db_g]: n = 6 */
    HF_BIAS_MODEL_GYRO_ACCEL_BIAS = 1 /* error state [dtheta, db_g, db_a]: n = 9 */
} HfBiasModel;

typedef struct {
    int32_t model; /* an HfBiasModel (fixed width: the struct has the same layout on every ABI) */
    hf_real gyro_noise_density;   /* rad/s/sqrt(Hz): per-sample rate variance density^2/dt */
    hf_real gyro_random_walk;     /* rad/s^2/sqrt(Hz) (sensor.yaml gyroscope_random_walk) */
    hf_real gyro_bias_sigma;      /* rad/s: prior sigma of b_g and the ceiling of its walk */
    hf_real accel_random_walk;    /* m/s^3/sqrt(Hz) (sensor.yaml accelerometer_random_walk) */
    hf_real accel_bias_sigma;     /* m/s^2: prior sigma of b_a and its ceiling */
    hf_real accel_sigma;          /* m/s^2: sigma of the pre-filtered gravity measurement */
    hf_real accel_tau;            /* s: time constant of the gravity pre-filter */
    hf_real dynamic_sigma;        /* m/s^2: R_a grows by ((|v| - g) / dynamic_sigma)^2 (sustained acceleration) */
    hf_real dynamic_threshold;    /* m/s^2: d above it sets HF_BIAS_FLAG_DYNAMIC and counts */
    hf_real heading_sigma;        /* rad */
    hf_real rest_tau;             /* s: low-pass of the rest detector */
    hf_real rest_gyro_threshold;  /* rad/s: |w - lp(w)| and |lp(w)| below it (w bias-corrected) */
    hf_real rest_accel_threshold; /* m/s^2: |a - lp(a)| below it */
    hf_real rest_time;            /* s: both below threshold this long means rest */
    hf_real rest_sigma;           /* rad/s: sigma of the zero-rate measurement per sample */
    hf_real gravity;              /* m/s^2 */
    hf_real initial_tilt_sigma;   /* rad */
    hf_real initial_yaw_sigma;    /* rad */
    hf_real dt_max;               /* s */
    hf_real gyro_max;             /* rad/s per axis */
    hf_real accel_max;            /* m/s^2 per axis */
    hf_real accel_innovation_gate;   /* chi-square (3 dof) on the accel NIS; 0 = off */
    hf_real heading_innovation_gate; /* chi-square (2 dof) on the heading NIS; 0 = off */
    hf_real spread_tau;           /* s: low-pass of |a_k - a_k-1|^2/6 and |w_k - 2 w_k-1 + w_k-2|^2/18, the measured
                                     spreads R_a and the rate variance add (vibration) */
    hf_real level_time;           /* s: after init, level from the mean of this window (0: the one sample) */
    hf_real accel_bias_yaw_rate;  /* rad/s, HF_BIAS_MODEL_GYRO_ACCEL_BIAS: a b_a axis is learnt only while the
                                     force is steady and it is within 15 deg of the vertical, or the yaw rate
                                     (low-passed over accel_tau) is at least this (docs/bias_filter.md
                                     "Learning b_a") */
} HfBiasSettings;

extern const HfBiasSettings hf_bias_default_settings;

#define HF_BIAS_N_MAX 9
#define HF_BIAS_P_MAX 45 /* upper triangle of the 9x9 error covariance */

/* The largest |word| of a state hf_bias_set_state adopts. No step of such a state overflows: a prediction is
 * linear in P (F P F^T, |F| <= 1 + 3 dt: 1e12 (1 + 3 dt)^2 < 3.4e38 for any dt_max below 6e12 s), an update
 * moves a word by at most sqrt(P_ii / r) |nu| (P positive definite; tests/c/bias/test_bias_hostile.py runs the worst
 * state). A running filter stays far below: its variances (rad^2, (rad/s)^2, (m/s^2)^2) start at the priors,
 * the biases' stay under their sigma^2 ceiling, a yaw's without headings grows ~5e-4 rad^2 an hour at rest
 * (the zero-rate update holds b_z) and 5-21 rad^2 an hour hovering. */
#ifdef HF_DOUBLE
#define HF_BIAS_STATE_MAX 1e12
#else
#define HF_BIAS_STATE_MAX 1e12f
#endif

/* The state, laid out as the generated kernels' x vector (hf_bias.c asserts the offsets). P is the
 * covariance of the error [dtheta (world-frame rotation vector, q_true = exp(dtheta) x q), db_g, db_a],
 * upper triangle row by row: 21 entries for HF_BIAS_MODEL_GYRO_BIAS (the rest 0), 45 with the accel bias. */
typedef struct {
    hf_real q[4];          /* body to world, scalar first */
    hf_real gyro_bias[3];  /* rad/s, body frame */
    hf_real gravity_lp[3]; /* m/s^2, body frame: the pre-filtered specific force */
    hf_real accel_bias[3]; /* m/s^2, body frame; 0 for HF_BIAS_MODEL_GYRO_BIAS */
    hf_real P[HF_BIAS_P_MAX];
} HfBiasState;

typedef struct {             /* laid out as the kernels' d output */
    hf_real y[3];            /* m/s^2: world axes for HF_BIAS_MODEL_GYRO_BIAS, body axes with the accel bias */
    hf_real S[6];            /* upper triangle */
    hf_real nis;
} HfBiasAccelInnovation;

typedef struct {
    hf_real y[2];
    hf_real S[3];
    hf_real nis;
} HfBiasHeadingInnovation;

typedef struct {
    hf_real gyro_lp[3];  /* rad/s */
    hf_real accel_lp[3]; /* m/s^2 */
    hf_real still_time;  /* s, saturates at rest_time */
    uint32_t at_rest;    /* 0 or 1 */
} HfBiasRest;

typedef struct {
    uint32_t dynamic;          /* accel updates with dynamic acceleration detected */
    uint32_t rest_updates;     /* zero-rate updates */
    uint32_t accel_rejected;   /* accel updates refused by the gate */
    uint32_t heading_rejected; /* heading updates refused by the gate */
} HfBiasCounters;

#define HF_BIAS_FLAG_INITIALIZED      0x01u
#define HF_BIAS_FLAG_DYNAMIC          0x02u /* last accel update saw dynamic acceleration (R_a inflated) */
#define HF_BIAS_FLAG_ACCEL_REJECTED   0x04u
#define HF_BIAS_FLAG_HEADING_REJECTED 0x08u
#define HF_BIAS_FLAG_REST             0x10u /* the rest detector says still */
#define HF_BIAS_FLAG_LEVELLING        0x20u /* inside the levelling window: the accel updates average */

/* Where the kernels write a step's result before the health test decides whether it is adopted: in the
 * struct rather than on the stack (an MCU's stack budget). Meaningless between calls, but for par (below). */
typedef struct {
    HfBiasState x;     /* the prediction, or a heading update's or an initial state */
    HfBiasState spare; /* at rest the zero-rate update's result (the prediction's input); then an accel
                          update's result */
    hf_real d[10];     /* an update's innovation (y, S upper, nis) */
    hf_real dynamic2;  /* the accel update's d^2 */
    HfBiasRest detector; /* the rest detector after this sample */
    hf_real par[4];    /* the accel kernel's parameters (here, not on the stack: the deepest call chain);
                          par[2] and par[3] set by hf_bias_setup and kept between calls */
    hf_real spread2;   /* the accel update's new spread */
    hf_real accel_prev[3]; /* its bias-corrected sample */
    hf_real gyro_spread2;  /* the prediction's new gyro spread */
    hf_real yaw_excitation; /* the accel update's new yaw excitation */
    uint32_t accel_bias_learning; /* and the b_a axes it learnt */
} HfBiasScratch;

/* The per-sample path's constants, derived from the settings by hf_bias_setup (once, by the expressions
 * they replace: the results are bit-identical). Change the settings through hf_bias_setup only. */
typedef struct {
    hf_real noise[4];        /* the prediction's: gyro_random_walk^2, that / (2 gyro_bias_sigma^2) (the walk's
                                mean reversion), the same two for the accel bias */
    hf_real gyro_density2;   /* gyro_noise_density^2: the rate variance is this / dt */
    hf_real rest_var;        /* rest_sigma^2 */
    hf_real rest_gyro2;      /* rest_gyro_threshold^2 */
    hf_real rest_accel2;     /* rest_accel_threshold^2 */
    hf_real accel_var;       /* accel_sigma^2 */
    hf_real dynamic_weight;  /* 1 / dynamic_sigma^2 */
    hf_real dynamic2_threshold; /* dynamic_threshold^2 */
} HfBiasConstants;

typedef struct {
    HfBiasSettings settings;     /* read-only after hf_bias_setup */
    HfBiasConstants constants;
    HfBiasState state;
    HfBiasRest rest;
    HfBiasAccelInnovation accel;
    HfBiasHeadingInnovation heading;
    hf_real last_dt;   /* s, of the last prediction: the accel update's filter step */
    hf_real dynamic2;  /* d^2 of the last accel update, (m/s^2)^2 */
    hf_real spread2;   /* (m/s^2)^2 per axis: low-passed |a_k - a_k-1|^2/6, added to accel_sigma^2 in R_a */
    hf_real accel_prev[3]; /* m/s^2: the last bias-corrected accel sample */
    hf_real gyro_spread2;  /* (rad/s)^2 per axis: low-passed |w_k - 2 w_k-1 + w_k-2|^2/18, added to the rate
                              variance */
    hf_real gyro_prev[3];  /* rad/s: the last gyro sample */
    hf_real gyro_prev2[3]; /* rad/s: the one before */
    uint32_t gyro_count;   /* gyro samples since init, up to 2 */
    hf_real level_elapsed; /* s of the levelling window so far */
    hf_real level_sum2;    /* sum of the window's d^2/3 */
    uint32_t level_count;  /* samples averaged in the levelling window; 0 once levelled */
    hf_real yaw_excitation; /* rad/s, with b_a: |yaw rate| (the rest detector's low-pass) low-passed over accel_tau */
    uint32_t accel_bias_learning; /* with b_a: bit i set when the last accel update learnt b_a axis i */
    uint32_t flags;
    HfBiasCounters counters;
    HfBiasScratch scratch; /* last: an error may change it, and only it */
} HfBias;

HfStatus hf_bias_settings_check(const HfBiasSettings *settings);
HfStatus hf_bias_setup(HfBias *f, const HfBiasSettings *settings); /* NULL: defaults */
HfStatus hf_bias_init(HfBias *f, const hf_real acc[3], hf_real yaw);
/* Re-level from acc and yaw like hf_bias_init, keeping the learnt biases and their covariance. */
HfStatus hf_bias_restart(HfBias *f, const hf_real acc[3], hf_real yaw);
HfStatus hf_bias_predict(HfBias *f, const hf_real gyro[3], hf_real dt);
HfStatus hf_bias_update_accel(HfBias *f, const hf_real acc[3]);
HfStatus hf_bias_update_heading(HfBias *f, hf_real yaw);
HfStatus hf_bias_update_heading_sigma(HfBias *f, hf_real yaw, hf_real sigma);
/* n samples: predict, accel, and a heading when yaw != NULL and yaw[k] is not NaN. Outputs optional:
 * q (n x 4), the state after each sample (n x sizeof(HfBiasState)/sizeof(hf_real)), first non-OK status.
 * Cheaper than the separate calls: the accel update corrects the prediction before any health test, and
 * only the state adopted is tested (when that fails, the sample runs as the separate calls). The one
 * case where the two differ: a finite prediction the health test would refuse whose accel update passes
 * it; the batch adopts that update (HF_OK), the separate calls refuse the prediction (HF_ERR_NUMERIC) and
 * update the previous state (docs/bias_filter.md "Cost on the M4F"). */
HfStatus hf_bias_run_batch(HfBias *f, size_t n, const hf_real *gyro, const hf_real *acc, const hf_real *dt,
                           const hf_real *yaw, hf_real *q_out, hf_real *state_out, uint8_t *status_out);

HfStatus hf_bias_get_quaternion(const HfBias *f, hf_real q[4]);
HfStatus hf_bias_get_euler(const HfBias *f, hf_real rpy[3]); /* roll, pitch, yaw (Z-Y-X), rad */
HfStatus hf_bias_get_gyro_bias(const HfBias *f, hf_real b[3]);
HfStatus hf_bias_get_accel_bias(const HfBias *f, hf_real b[3]); /* zeros for HF_BIAS_MODEL_GYRO_BIAS */
/* sigma of the world-frame rotation-vector error, per axis (rad); for HF_BIAS_MODEL_GYRO_BIAS the x and y
 * include the tilt an unestimated accelerometer bias leaves, accel_bias_sigma / gravity */
HfStatus hf_bias_get_attitude_sigma(const HfBias *f, hf_real sigma[3]);
HfStatus hf_bias_get_state(const HfBias *f, HfBiasState *state);
/* Adopt a saved state only if every word is within +-HF_BIAS_STATE_MAX, it passes the step health check
 * (q unit, P positive definite), its biases and pre-filter are within the sensor ranges and, for
 * HF_BIAS_MODEL_GYRO_BIAS, b_a and the unused P entries are 0; else HF_ERR_NUMERIC (HF_ERR_ARG for NULL) and
 * nothing changes. The state is levelled (no window follows) and the measured spreads start again at 0. */
HfStatus hf_bias_set_state(HfBias *f, const HfBiasState *state);
HfStatus hf_bias_get_rest(const HfBias *f, uint32_t *at_rest);
/* The b_a axes the last accel update learnt (bit i: body axis i); 0 for HF_BIAS_MODEL_GYRO_BIAS. */
HfStatus hf_bias_get_accel_bias_learning(const HfBias *f, uint32_t *axes);
/* 1 inside the levelling window that follows init and restart (level_time), else 0 */
HfStatus hf_bias_get_levelling(const HfBias *f, uint32_t *levelling);
HfStatus hf_bias_get_counters(const HfBias *f, HfBiasCounters *counters);
HfStatus hf_bias_get_flags(const HfBias *f, uint32_t *flags);
HfStatus hf_bias_get_accel_innovation(const HfBias *f, HfBiasAccelInnovation *d);

#ifdef __cplusplus
}
#endif

#endif /* HF_BIAS_H */
