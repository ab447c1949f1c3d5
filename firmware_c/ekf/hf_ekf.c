/* hoverfuse runtime: input validation and state handling around the generated EKF kernels. */
#include "hf_ekf.h"

#include <math.h>
#include <string.h>

#include "hf_kernels.h"
#include "hf_macros.h"
#include "hf_trig.h"

/* q and Sigma inside an HfEkfState; y, S and the NIS inside an innovation (see hf_ekf.h). */
#define STATE_Q(s) ((s)->x)
#define STATE_SIGMA(s) ((s)->x + 4)
#define ACCEL_S 3
#define ACCEL_NIS 9
#define HEADING_S 2
#define HEADING_NIS 5

const HfEkfSettings hf_ekf_default_settings = {
    HF_R(1.7e-4), /* gyro_noise_density: ADIS16448-class MEMS gyro */
    HF_R(0.0),    /* gyro_sigma: use the density */
    HF_R(0.5),    /* accel_sigma: covers vibration and small manoeuvres in hover */
    HF_R(0.05),   /* heading_sigma */
    HF_R(9.81),   /* gravity */
    HF_R(0.05),   /* initial_tilt_sigma */
    HF_R(0.05),   /* initial_yaw_sigma */
    HF_R(0.1),    /* dt_max */
    HF_R(35.0),   /* gyro_max: ~2000 deg/s, a MEMS gyro's full scale */
    HF_R(160.0),  /* accel_max: ~16 g */
    HF_R(0.0),    /* accel_norm_gate: off */
    HF_R(0.0),    /* accel_innovation_gate: off */
    HF_R(0.0),    /* heading_innovation_gate: off */
};

static int all_finite(const hf_real *v, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        if (!isfinite(v[i])) {
            return 0;
        }
    }
    return 1;
}

/* firmware_c/binding.py mirrors HfEkfSettings as SETTINGS_FIELDS, in this order; a reordered or inserted
 * field must fail the build here rather than shift every value the binding writes. */
#define HF_SETTINGS_FIELD_AT(field, index) \
    HF_STATIC_ASSERT(field, offsetof(HfEkfSettings, field) == (index) * sizeof(hf_real))
HF_SETTINGS_FIELD_AT(gyro_noise_density, 0);
HF_SETTINGS_FIELD_AT(gyro_sigma, 1);
HF_SETTINGS_FIELD_AT(accel_sigma, 2);
HF_SETTINGS_FIELD_AT(heading_sigma, 3);
HF_SETTINGS_FIELD_AT(gravity, 4);
HF_SETTINGS_FIELD_AT(initial_tilt_sigma, 5);
HF_SETTINGS_FIELD_AT(initial_yaw_sigma, 6);
HF_SETTINGS_FIELD_AT(dt_max, 7);
HF_SETTINGS_FIELD_AT(gyro_max, 8);
HF_SETTINGS_FIELD_AT(accel_max, 9);
HF_SETTINGS_FIELD_AT(accel_norm_gate, 10);
HF_SETTINGS_FIELD_AT(accel_innovation_gate, 11);
HF_SETTINGS_FIELD_AT(heading_innovation_gate, 12);
HF_STATIC_ASSERT(settings_size, sizeof(HfEkfSettings) == 13 * sizeof(hf_real));

/* All n values finite and >= 0, or > 0 when strict. */
static int all_non_negative(const hf_real *v, int n, int strict)
{
    int i;
    for (i = 0; i < n; ++i) {
        if (!isfinite(v[i]) || v[i] < HF_R(0.0) || (strict && v[i] == HF_R(0.0))) {
            return 0;
        }
    }
    return 1;
}

/* The rules of hf_ekf.h, field by field: the sigmas, gravity and the limits > 0, densities and gates >= 0. */
static int settings_in_range(const HfEkfSettings *s)
{
    const hf_real positive[8] = {s->accel_sigma, s->heading_sigma, s->gravity, s->initial_tilt_sigma,
                                 s->initial_yaw_sigma, s->dt_max, s->gyro_max, s->accel_max};
    const hf_real non_negative[5] = {s->gyro_noise_density, s->gyro_sigma, s->accel_norm_gate,
                                     s->accel_innovation_gate, s->heading_innovation_gate};
    return all_non_negative(positive, 8, 1) && all_non_negative(non_negative, 5, 0);
}

HfStatus hf_ekf_settings_check(const HfEkfSettings *s)
{
    if (s == NULL || !settings_in_range(s)) {
        return HF_ERR_ARG;
    }
    if (s->gyro_sigma <= HF_R(0.0) && s->gyro_noise_density <= HF_R(0.0)) {
        return HF_ERR_ARG; /* no process noise: P would collapse and the filter stop listening */
    }
    return HF_OK;
}

HfStatus hf_ekf_setup(HfEkf *ekf, const HfEkfSettings *settings)
{
    const HfEkfSettings *s = settings != NULL ? settings : &hf_ekf_default_settings;
    if (ekf == NULL || hf_ekf_settings_check(s) != HF_OK) {
        return HF_ERR_ARG;
    }
    memset(ekf, 0, sizeof(*ekf));
    ekf->settings = *s;
    return HF_OK;
}

/* Shared checks of an accelerometer sample, in the order the reference implementation applies them. */
static HfStatus check_accel(const HfEkf *ekf, const hf_real acc[3])
{
    const hf_real max = ekf->settings.accel_max;
    int i;
    /* Fast path: in range (false for NaN and Inf) and not all zero. */
    if (hf_fabs(acc[0]) <= max && hf_fabs(acc[1]) <= max && hf_fabs(acc[2]) <= max &&
        (acc[0] != HF_R(0.0) || acc[1] != HF_R(0.0) || acc[2] != HF_R(0.0))) {
        return HF_OK;
    }
    if (!all_finite(acc, 3)) {
        return HF_ERR_NONFINITE;
    }
    for (i = 0; i < 3; ++i) {
        if (hf_fabs(acc[i]) > max) {
            return HF_ERR_RANGE;
        }
    }
    return HF_ERR_ZERO_ACCEL;
}

/* x * 0 is 0 for finite x and NaN for NaN and +-Inf: a branch-free finiteness test of a few values.
 * The accelerometer innovation y = a - h(q) needs none: a is checked and h is bounded for a unit q. */
static int accel_innovation_finite(const HfEkfAccelInnovation *d)
{
    const hf_real *S = d->v + ACCEL_S;
    return (S[0] * HF_R(0.0) + S[1] * HF_R(0.0) + S[2] * HF_R(0.0) + S[3] * HF_R(0.0) + S[4] * HF_R(0.0) +
            S[5] * HF_R(0.0) + S[6] * HF_R(0.0)) == HF_R(0.0); /* S[6] is the NIS */
}

static int heading_innovation_finite(const HfEkfHeadingInnovation *d)
{
    const hf_real *v = d->v;
    return (v[0] * HF_R(0.0) + v[1] * HF_R(0.0) + v[2] * HF_R(0.0) + v[3] * HF_R(0.0) + v[4] * HF_R(0.0) +
            v[5] * HF_R(0.0)) == HF_R(0.0);
}

/*
 * A step's result is kept only if q is unit (|q.q - 1| <= HF_NORM_TOL) and Sigma is safely positive
 * definite: Sigma00 positive and finite, and each further LDL^T pivot d_i (the variance of error i not
 * explained by errors 0..i-1) at least HF_PIVOT_MIN times Sigma_ii. Every entry enters a pivot, so a NaN
 * or Inf anywhere fails too. Sigma - K H Sigma in float can lose definiteness when an update is far more
 * informative than the prior (huge Sigma after large rates and steps); such a step is refused with
 * HF_ERR_NUMERIC instead of leaving an indefinite Sigma that would make the filter diverge. The margin
 * makes the float test trustworthy (a pivot that small would be mostly rounding error);
 * tests/c/ekf/test_ekf_hostile.py drives it to the edge.
 */
static int healthy(const HfEkfState *x)
{
    const hf_real *q = STATE_Q(x), *S = STATE_SIGMA(x);
    const hf_real qq = q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3];
    const hf_real d0 = S[0];
    const hf_real l1 = S[1] / d0, l2 = S[2] / d0;
    const hf_real d1 = S[3] - l1 * S[1];
    const hf_real r12 = S[4] - l1 * S[2];
    const hf_real d2 = S[5] - l2 * S[2] - r12 * r12 / d1;
    /* d_i <= Sigma_ii, so d_i > HF_PIVOT_MIN Sigma_ii also makes Sigma_ii > 0; comparisons with NaN are false. */
    return hf_fabs(qq - HF_R(1.0)) <= HF_NORM_TOL && d0 > HF_R(0.0) && d0 <= HF_MAX &&
           d1 > HF_PIVOT_MIN * S[3] && d2 > HF_PIVOT_MIN * S[5];
}

/* Copy a finished step into the filter only if it is healthy, so a bad step never corrupts the state. */
static HfStatus commit(HfEkf *ekf, const HfEkfState *x)
{
    if (!healthy(x)) {
        return HF_ERR_NUMERIC;
    }
    ekf->state = *x;
    return HF_OK;
}

HfStatus hf_ekf_init(HfEkf *ekf, const hf_real acc[3], hf_real yaw)
{
    hf_real tilt_var, yaw_var, half[6];
    HfEkfState x;
    HfStatus status;
    if (ekf == NULL || acc == NULL) {
        return HF_ERR_ARG;
    }
    if (!all_finite(acc, 3) || !isfinite(yaw)) {
        return HF_ERR_NONFINITE;
    }
    status = check_accel(ekf, acc);
    if (status != HF_OK) {
        return status;
    }
    /* [cos, sin] of half the roll, pitch and yaw; |acc_i| <= accel_max, so the squares cannot overflow. */
    hf_trig_sincos(HF_R(0.5) * hf_trig_atan2(acc[1], acc[2]), &half[1], &half[0]);
    hf_trig_sincos(HF_R(0.5) * hf_trig_atan2(-acc[0], hf_sqrt(acc[1] * acc[1] + acc[2] * acc[2])), &half[3], &half[2]);
    hf_trig_sincos(HF_R(0.5) * yaw, &half[5], &half[4]);
    tilt_var = ekf->settings.initial_tilt_sigma * ekf->settings.initial_tilt_sigma;
    yaw_var = ekf->settings.initial_yaw_sigma * ekf->settings.initial_yaw_sigma;
    hfk_init(half, tilt_var, yaw_var, x.x);
    status = commit(ekf, &x);
    if (status == HF_OK) {
        ekf->flags = HF_EKF_FLAG_INITIALIZED;
    }
    return status;
}

static int initialized(const HfEkf *ekf) { return (ekf->flags & HF_EKF_FLAG_INITIALIZED) != 0u; }

/* The steps after the NULL and initialization checks, which hf_ekf_run_batch makes once per batch. */
static HfStatus predict(HfEkf *ekf, const hf_real gyro[3], hf_real dt)
{
    hf_real gyro_var, max;
    HfEkfState x;
    int i;
    max = ekf->settings.gyro_max;
    /* Fast path (every comparison is false for NaN; Inf fails the range), else the checks in order. */
    if (!(hf_fabs(gyro[0]) <= max && hf_fabs(gyro[1]) <= max && hf_fabs(gyro[2]) <= max && dt > HF_R(0.0) &&
          dt <= ekf->settings.dt_max)) {
        if (!all_finite(gyro, 3) || !isfinite(dt)) {
            return HF_ERR_NONFINITE;
        }
        if (dt <= HF_R(0.0) || dt > ekf->settings.dt_max) {
            return HF_ERR_DT;
        }
        for (i = 0; i < 3; ++i) {
            if (hf_fabs(gyro[i]) > max) {
                return HF_ERR_RANGE;
            }
        }
    }
    /* White rate noise of density n sampled over dt has variance n^2/dt per sample. */
    gyro_var = ekf->settings.gyro_sigma > HF_R(0.0)
                   ? ekf->settings.gyro_sigma * ekf->settings.gyro_sigma
                   : ekf->settings.gyro_noise_density * ekf->settings.gyro_noise_density / dt;
    hfk_predict(ekf->state.x, gyro, dt, gyro_var, x.x);
    return commit(ekf, &x);
}

HfStatus hf_ekf_predict(HfEkf *ekf, const hf_real gyro[3], hf_real dt)
{
    if (ekf == NULL || gyro == NULL) {
        return HF_ERR_ARG;
    }
    return initialized(ekf) ? predict(ekf, gyro, dt) : HF_ERR_NOT_INITIALIZED;
}

static HfStatus update_accel(HfEkf *ekf, const hf_real acc[3])
{
    hf_real accel_var, norm, deviation;
    HfEkfState x;
    HfEkfAccelInnovation d;
    const HfEkfSettings *s;
    HfStatus status;
    status = check_accel(ekf, acc);
    if (status != HF_OK) {
        return status;
    }
    s = &ekf->settings;
    if (s->accel_norm_gate > HF_R(0.0)) {
        /* |acc_i| <= accel_max was checked, so the squares cannot overflow. */
        norm = hf_sqrt(acc[0] * acc[0] + acc[1] * acc[1] + acc[2] * acc[2]);
        deviation = hf_fabs(norm / s->gravity - HF_R(1.0));
        if (deviation > s->accel_norm_gate) {
            ekf->flags |= HF_EKF_FLAG_ACCEL_SKIPPED;
            ekf->n_accel_skipped++;
            return HF_SKIPPED_DYNAMIC;
        }
    }
    accel_var = s->accel_sigma * s->accel_sigma;
    hfk_update_accel(ekf->state.x, acc, accel_var, s->gravity, x.x, d.v);
    if (!healthy(&x) || !accel_innovation_finite(&d)) {
        return HF_ERR_NUMERIC;
    }
    ekf->accel = d;
    ekf->flags &= ~(HF_EKF_FLAG_ACCEL_SKIPPED | HF_EKF_FLAG_ACCEL_REJECTED);
    if (s->accel_innovation_gate > HF_R(0.0) && d.v[ACCEL_NIS] > s->accel_innovation_gate) {
        ekf->flags |= HF_EKF_FLAG_ACCEL_REJECTED;
        ekf->n_accel_rejected++;
        return HF_REJECTED_GATE;
    }
    ekf->state = x;
    return HF_OK;
}

HfStatus hf_ekf_update_accel(HfEkf *ekf, const hf_real acc[3])
{
    if (ekf == NULL || acc == NULL) {
        return HF_ERR_ARG;
    }
    return initialized(ekf) ? update_accel(ekf, acc) : HF_ERR_NOT_INITIALIZED;
}

static HfStatus update_heading(HfEkf *ekf, hf_real yaw, hf_real sigma)
{
    hf_real heading_var, z[2];
    HfEkfState x;
    HfEkfHeadingInnovation d;
    const HfEkfSettings *s;
    if (!isfinite(yaw) || !isfinite(sigma)) {
        return HF_ERR_NONFINITE;
    }
    if (sigma <= HF_R(0.0)) {
        return HF_ERR_RANGE;
    }
    s = &ekf->settings;
    /* The yaw enters as a point on the unit circle, so its +-pi wrap never shows in the innovation. */
    hf_trig_sincos(yaw, &z[1], &z[0]);
    heading_var = sigma * sigma;
    hfk_update_heading(ekf->state.x, z, heading_var, x.x, d.v);
    if (!healthy(&x) || !heading_innovation_finite(&d)) {
        return HF_ERR_NUMERIC;
    }
    ekf->heading = d;
    ekf->flags &= ~HF_EKF_FLAG_HEADING_REJECTED;
    if (s->heading_innovation_gate > HF_R(0.0) && d.v[HEADING_NIS] > s->heading_innovation_gate) {
        ekf->flags |= HF_EKF_FLAG_HEADING_REJECTED;
        ekf->n_heading_rejected++;
        return HF_REJECTED_GATE;
    }
    ekf->state = x;
    return HF_OK;
}

HfStatus hf_ekf_update_heading(HfEkf *ekf, hf_real yaw)
{
    if (ekf == NULL) {
        return HF_ERR_ARG;
    }
    return initialized(ekf) ? update_heading(ekf, yaw, ekf->settings.heading_sigma) : HF_ERR_NOT_INITIALIZED;
}

HfStatus hf_ekf_update_heading_sigma(HfEkf *ekf, hf_real yaw, hf_real sigma)
{
    if (ekf == NULL) {
        return HF_ERR_ARG;
    }
    return initialized(ekf) ? update_heading(ekf, yaw, sigma) : HF_ERR_NOT_INITIALIZED;
}

/* Expand an upper triangle of an n x n symmetric matrix (row by row) to a full row-major matrix. */
static void unpack_symmetric(const hf_real *upper, int n, hf_real *full)
{
    int i, j, k = 0;
    for (i = 0; i < n; ++i) {
        for (j = i; j < n; ++j) {
            full[i * n + j] = upper[k];
            full[j * n + i] = upper[k];
            ++k;
        }
    }
}

HfStatus hf_ekf_get_quaternion(const HfEkf *ekf, hf_real q[4])
{
    if (ekf == NULL || q == NULL) {
        return HF_ERR_ARG;
    }
    memcpy(q, STATE_Q(&ekf->state), 4 * sizeof(hf_real));
    return HF_OK;
}

HfStatus hf_ekf_get_covariance(const HfEkf *ekf, hf_real P[16])
{
    hf_real upper[10];
    if (ekf == NULL || P == NULL) {
        return HF_ERR_ARG;
    }
    hfk_covariance(ekf->state.x, upper);
    unpack_symmetric(upper, 4, P);
    return HF_OK;
}

HfStatus hf_ekf_get_error_covariance(const HfEkf *ekf, hf_real Sigma[9])
{
    if (ekf == NULL || Sigma == NULL) {
        return HF_ERR_ARG;
    }
    unpack_symmetric(STATE_SIGMA(&ekf->state), 3, Sigma);
    return HF_OK;
}

HfStatus hf_ekf_get_euler(const HfEkf *ekf, hf_real rpy[3])
{
    if (ekf == NULL || rpy == NULL) {
        return HF_ERR_ARG;
    }
    hf_trig_euler(STATE_Q(&ekf->state), rpy);
    return HF_OK;
}

/* y (m), S (m x m, from its upper triangle) and the NIS of an innovation array laid out as in hf_ekf.h. */
static void get_innovation(const hf_real *v, int m, hf_real *y, hf_real *S, hf_real *nis)
{
    if (y != NULL) {
        memcpy(y, v, (size_t)m * sizeof(hf_real));
    }
    if (S != NULL) {
        unpack_symmetric(v + m, m, S);
    }
    if (nis != NULL) {
        *nis = v[m + m * (m + 1) / 2];
    }
}

HfStatus hf_ekf_get_accel_innovation(const HfEkf *ekf, hf_real y[3], hf_real S[9], hf_real *nis)
{
    if (ekf == NULL) {
        return HF_ERR_ARG;
    }
    get_innovation(ekf->accel.v, 3, y, S, nis);
    return HF_OK;
}

HfStatus hf_ekf_get_heading_innovation(const HfEkf *ekf, hf_real y[2], hf_real S[4], hf_real *nis)
{
    if (ekf == NULL) {
        return HF_ERR_ARG;
    }
    get_innovation(ekf->heading.v, 2, y, S, nis);
    return HF_OK;
}

HfStatus hf_ekf_get_flags(const HfEkf *ekf, uint32_t *flags)
{
    if (ekf == NULL || flags == NULL) {
        return HF_ERR_ARG;
    }
    *flags = ekf->flags;
    return HF_OK;
}

HfStatus hf_ekf_get_counters(const HfEkf *ekf, uint32_t *accel_skipped, uint32_t *accel_rejected,
                         uint32_t *heading_rejected)
{
    if (ekf == NULL) {
        return HF_ERR_ARG;
    }
    if (accel_skipped != NULL) {
        *accel_skipped = ekf->n_accel_skipped;
    }
    if (accel_rejected != NULL) {
        *accel_rejected = ekf->n_accel_rejected;
    }
    if (heading_rejected != NULL) {
        *heading_rejected = ekf->n_heading_rejected;
    }
    return HF_OK;
}

HfStatus hf_ekf_run_batch(HfEkf *ekf, size_t n, const hf_real *gyro, const hf_real *acc, const hf_real *dt,
                      const hf_real *yaw, hf_real *q_out, hf_real *P_out, uint8_t *status_out)
{
    HfStatus first = HF_OK;
    if (ekf == NULL || (n > 0u && (gyro == NULL || acc == NULL || dt == NULL))) {
        return HF_ERR_ARG;
    }
    /* Pointers that advance, and the initialized flag read from ekf (no call clears it): fewer values
     * live across the calls, so this frame, the base of the deepest stack chain, stays small. */
    for (; n > 0u; --n, gyro += 3, acc += 3, ++dt) {
        HfStatus status = HF_ERR_NOT_INITIALIZED;
        if (initialized(ekf)) {
            HfStatus s;
            status = predict(ekf, gyro, *dt);
            s = update_accel(ekf, acc);
            status = status != HF_OK ? status : s;
            if (yaw != NULL && !isnan(*yaw)) {
                s = update_heading(ekf, *yaw, ekf->settings.heading_sigma);
                status = status != HF_OK ? status : s;
            }
        }
        first = first != HF_OK ? first : status;
        if (yaw != NULL) {
            ++yaw;
        }
        if (q_out != NULL) {
            memcpy(q_out, STATE_Q(&ekf->state), 4 * sizeof(hf_real));
            q_out += 4;
        }
        if (P_out != NULL) {
            hfk_covariance(ekf->state.x, P_out);
            P_out += 10;
        }
        if (status_out != NULL) {
            *status_out++ = (uint8_t)status;
        }
    }
    return first;
}
