/* hoverfuse runtime: input validation and state handling around the generated EKF kernels. */
#include "hf_ekf.h"

#include <math.h>
#include <string.h>

#include "hf_kernels.h"

#ifdef HF_DOUBLE
#define HF_R(x) (x)
#define hf_sqrt sqrt
#define hf_fabs fabs
#define hf_cos cos
#define hf_sin sin
#define hf_atan2 atan2
#define hf_asin asin
#else
#define HF_R(x) (x##f)
#define hf_sqrt sqrtf
#define hf_fabs fabsf
#define hf_cos cosf
#define hf_sin sinf
#define hf_atan2 atan2f
#define hf_asin asinf
#endif

const HfSettings hf_default_settings = {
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

static int positive(hf_real x) { return isfinite(x) && x > HF_R(0.0); }
static int non_negative(hf_real x) { return isfinite(x) && x >= HF_R(0.0); }

HfStatus hf_settings_check(const HfSettings *s)
{
    if (s == NULL) {
        return HF_ERR_ARG;
    }
    if (!positive(s->accel_sigma) || !positive(s->heading_sigma) || !positive(s->gravity) ||
        !positive(s->initial_tilt_sigma) || !positive(s->initial_yaw_sigma) || !positive(s->dt_max) ||
        !positive(s->gyro_max) || !positive(s->accel_max) || !non_negative(s->gyro_sigma) ||
        !non_negative(s->gyro_noise_density) || !non_negative(s->accel_norm_gate) ||
        !non_negative(s->accel_innovation_gate) || !non_negative(s->heading_innovation_gate)) {
        return HF_ERR_ARG;
    }
    if (s->gyro_sigma <= HF_R(0.0) && s->gyro_noise_density <= HF_R(0.0)) {
        return HF_ERR_ARG; /* no process noise: P would collapse and the filter stop listening */
    }
    return HF_OK;
}

HfStatus hf_setup(HfEkf *ekf, const HfSettings *settings)
{
    const HfSettings *s = settings != NULL ? settings : &hf_default_settings;
    if (ekf == NULL || hf_settings_check(s) != HF_OK) {
        return HF_ERR_ARG;
    }
    memset(ekf, 0, sizeof(*ekf));
    ekf->settings = *s;
    return HF_OK;
}

/* Shared checks of an accelerometer sample, in the order the reference implementation applies them. */
static HfStatus check_accel(const HfEkf *ekf, const hf_real acc[3])
{
    int i;
    if (!all_finite(acc, 3)) {
        return HF_ERR_NONFINITE;
    }
    for (i = 0; i < 3; ++i) {
        if (hf_fabs(acc[i]) > ekf->settings.accel_max) {
            return HF_ERR_RANGE;
        }
    }
    if (acc[0] == HF_R(0.0) && acc[1] == HF_R(0.0) && acc[2] == HF_R(0.0)) {
        return HF_ERR_ZERO_ACCEL;
    }
    return HF_OK;
}

/* Copy a finished step into the filter only if it is finite, so a bad step never corrupts the state. */
static HfStatus commit(HfEkf *ekf, const hf_real q[4], const hf_real P[10])
{
    if (!all_finite(q, 4) || !all_finite(P, 10)) {
        return HF_ERR_NUMERIC;
    }
    memcpy(ekf->q, q, sizeof(ekf->q));
    memcpy(ekf->P, P, sizeof(ekf->P));
    return HF_OK;
}

HfStatus hf_init(HfEkf *ekf, const hf_real acc[3], hf_real yaw)
{
    hf_real tilt_var, yaw_var, q[4], P[10];
    const hf_real *arg[hfk_init_SZ_ARG];
    hf_real *res[hfk_init_SZ_RES];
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
    tilt_var = ekf->settings.initial_tilt_sigma * ekf->settings.initial_tilt_sigma;
    yaw_var = ekf->settings.initial_yaw_sigma * ekf->settings.initial_yaw_sigma;
    arg[0] = acc;
    arg[1] = &yaw;
    arg[2] = &tilt_var;
    arg[3] = &yaw_var;
    res[0] = q;
    res[1] = P;
    (void)hfk_init(arg, res, NULL, NULL, 0);
    status = commit(ekf, q, P);
    if (status == HF_OK) {
        ekf->flags = HF_FLAG_INITIALIZED;
    }
    return status;
}

static int initialized(const HfEkf *ekf) { return (ekf->flags & HF_FLAG_INITIALIZED) != 0u; }

HfStatus hf_predict(HfEkf *ekf, const hf_real gyro[3], hf_real dt)
{
    hf_real gyro_var, q[4], P[10];
    const hf_real *arg[hfk_predict_SZ_ARG];
    hf_real *res[hfk_predict_SZ_RES];
    int i;
    if (ekf == NULL || gyro == NULL) {
        return HF_ERR_ARG;
    }
    if (!initialized(ekf)) {
        return HF_ERR_NOT_INITIALIZED;
    }
    if (!all_finite(gyro, 3) || !isfinite(dt)) {
        return HF_ERR_NONFINITE;
    }
    if (dt <= HF_R(0.0) || dt > ekf->settings.dt_max) {
        return HF_ERR_DT;
    }
    for (i = 0; i < 3; ++i) {
        if (hf_fabs(gyro[i]) > ekf->settings.gyro_max) {
            return HF_ERR_RANGE;
        }
    }
    /* White rate noise of density n sampled over dt has variance n^2/dt per sample. */
    gyro_var = ekf->settings.gyro_sigma > HF_R(0.0)
                   ? ekf->settings.gyro_sigma * ekf->settings.gyro_sigma
                   : ekf->settings.gyro_noise_density * ekf->settings.gyro_noise_density / dt;
    arg[0] = ekf->q;
    arg[1] = ekf->P;
    arg[2] = gyro;
    arg[3] = &dt;
    arg[4] = &gyro_var;
    res[0] = q;
    res[1] = P;
    (void)hfk_predict(arg, res, NULL, NULL, 0);
    return commit(ekf, q, P);
}

HfStatus hf_update_accel(HfEkf *ekf, const hf_real acc[3])
{
    hf_real accel_var, q[4], P[10], y[3], S[6], nis, norm, deviation;
    const hf_real *arg[hfk_update_accel_SZ_ARG];
    hf_real *res[hfk_update_accel_SZ_RES];
    const HfSettings *s;
    HfStatus status;
    if (ekf == NULL || acc == NULL) {
        return HF_ERR_ARG;
    }
    if (!initialized(ekf)) {
        return HF_ERR_NOT_INITIALIZED;
    }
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
            ekf->flags |= HF_FLAG_ACCEL_SKIPPED;
            ekf->n_accel_skipped++;
            return HF_SKIPPED_DYNAMIC;
        }
    }
    accel_var = s->accel_sigma * s->accel_sigma;
    arg[0] = ekf->q;
    arg[1] = ekf->P;
    arg[2] = acc;
    arg[3] = &accel_var;
    arg[4] = &s->gravity;
    res[0] = q;
    res[1] = P;
    res[2] = y;
    res[3] = S;
    res[4] = &nis;
    (void)hfk_update_accel(arg, res, NULL, NULL, 0);
    if (!all_finite(q, 4) || !all_finite(P, 10) || !all_finite(y, 3) || !all_finite(S, 6) || !isfinite(nis)) {
        return HF_ERR_NUMERIC;
    }
    memcpy(ekf->accel_innovation, y, sizeof(y));
    memcpy(ekf->accel_S, S, sizeof(S));
    ekf->accel_nis = nis;
    ekf->flags &= ~(HF_FLAG_ACCEL_SKIPPED | HF_FLAG_ACCEL_REJECTED);
    if (s->accel_innovation_gate > HF_R(0.0) && nis > s->accel_innovation_gate) {
        ekf->flags |= HF_FLAG_ACCEL_REJECTED;
        ekf->n_accel_rejected++;
        return HF_REJECTED_GATE;
    }
    return commit(ekf, q, P);
}

HfStatus hf_update_heading(HfEkf *ekf, hf_real yaw)
{
    hf_real heading_var, z[2], q[4], P[10], y[2], S[3], nis;
    const hf_real *arg[hfk_update_heading_SZ_ARG];
    hf_real *res[hfk_update_heading_SZ_RES];
    const HfSettings *s;
    if (ekf == NULL) {
        return HF_ERR_ARG;
    }
    if (!initialized(ekf)) {
        return HF_ERR_NOT_INITIALIZED;
    }
    if (!isfinite(yaw)) {
        return HF_ERR_NONFINITE;
    }
    s = &ekf->settings;
    /* The yaw enters as a point on the unit circle, so its +-pi wrap never shows in the innovation. */
    z[0] = hf_cos(yaw);
    z[1] = hf_sin(yaw);
    heading_var = s->heading_sigma * s->heading_sigma;
    arg[0] = ekf->q;
    arg[1] = ekf->P;
    arg[2] = z;
    arg[3] = &heading_var;
    res[0] = q;
    res[1] = P;
    res[2] = y;
    res[3] = S;
    res[4] = &nis;
    (void)hfk_update_heading(arg, res, NULL, NULL, 0);
    if (!all_finite(q, 4) || !all_finite(P, 10) || !all_finite(y, 2) || !all_finite(S, 3) || !isfinite(nis)) {
        return HF_ERR_NUMERIC;
    }
    memcpy(ekf->heading_innovation, y, sizeof(y));
    memcpy(ekf->heading_S, S, sizeof(S));
    ekf->heading_nis = nis;
    ekf->flags &= ~HF_FLAG_HEADING_REJECTED;
    if (s->heading_innovation_gate > HF_R(0.0) && nis > s->heading_innovation_gate) {
        ekf->flags |= HF_FLAG_HEADING_REJECTED;
        ekf->n_heading_rejected++;
        return HF_REJECTED_GATE;
    }
    return commit(ekf, q, P);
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

void hf_get_quaternion(const HfEkf *ekf, hf_real q[4])
{
    if (ekf != NULL && q != NULL) {
        memcpy(q, ekf->q, sizeof(ekf->q));
    }
}

void hf_get_covariance(const HfEkf *ekf, hf_real P[16])
{
    if (ekf != NULL && P != NULL) {
        unpack_symmetric(ekf->P, 4, P);
    }
}

void hf_get_euler(const HfEkf *ekf, hf_real rpy[3])
{
    const hf_real *q;
    hf_real sin_pitch;
    if (ekf == NULL || rpy == NULL) {
        return;
    }
    q = ekf->q;
    rpy[0] = hf_atan2(HF_R(2.0) * (q[0] * q[1] + q[2] * q[3]),
                      q[0] * q[0] - q[1] * q[1] - q[2] * q[2] + q[3] * q[3]);
    sin_pitch = HF_R(2.0) * (q[0] * q[2] - q[1] * q[3]);
    /* Rounding can push |sin| a hair past 1 at +-90 deg pitch; asin would return NaN there. */
    sin_pitch = sin_pitch > HF_R(1.0) ? HF_R(1.0) : (sin_pitch < HF_R(-1.0) ? HF_R(-1.0) : sin_pitch);
    rpy[1] = hf_asin(sin_pitch);
    rpy[2] = hf_atan2(HF_R(2.0) * (q[0] * q[3] + q[1] * q[2]),
                      q[0] * q[0] + q[1] * q[1] - q[2] * q[2] - q[3] * q[3]);
}

void hf_get_accel_innovation(const HfEkf *ekf, hf_real y[3], hf_real S[9], hf_real *nis)
{
    if (ekf == NULL) {
        return;
    }
    if (y != NULL) {
        memcpy(y, ekf->accel_innovation, sizeof(ekf->accel_innovation));
    }
    if (S != NULL) {
        unpack_symmetric(ekf->accel_S, 3, S);
    }
    if (nis != NULL) {
        *nis = ekf->accel_nis;
    }
}

void hf_get_heading_innovation(const HfEkf *ekf, hf_real y[2], hf_real S[4], hf_real *nis)
{
    if (ekf == NULL) {
        return;
    }
    if (y != NULL) {
        memcpy(y, ekf->heading_innovation, sizeof(ekf->heading_innovation));
    }
    if (S != NULL) {
        unpack_symmetric(ekf->heading_S, 2, S);
    }
    if (nis != NULL) {
        *nis = ekf->heading_nis;
    }
}

uint32_t hf_get_flags(const HfEkf *ekf) { return ekf != NULL ? ekf->flags : 0u; }

void hf_get_counters(const HfEkf *ekf, uint32_t *accel_skipped, uint32_t *accel_rejected,
                     uint32_t *heading_rejected)
{
    if (ekf == NULL) {
        return;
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
}
