/* hoverfuse's status codes, shared by every module (ekf, bias, visual). HF_OK is 0; HF_ERR_* are errors
 * that leave the called module's struct as its header promises; the last two are outcomes of an update
 * that ran but changed nothing. */
#ifndef HF_STATUS_H
#define HF_STATUS_H

#ifdef __cplusplus
extern "C" {
#endif

typedef enum {
    HF_OK = 0,
    HF_ERR_ARG = 1,             /* NULL pointer or invalid settings */
    HF_ERR_NOT_INITIALIZED = 2, /* the filter's init has not succeeded yet */
    HF_ERR_NONFINITE = 3,       /* NaN or Inf in an argument */
    HF_ERR_DT = 4,              /* dt <= 0 or dt > settings.dt_max */
    HF_ERR_RANGE = 5,           /* |gyro_i| > gyro_max or |acc_i| > accel_max; a heading older than the
                                   delayed-heading history */
    HF_ERR_ZERO_ACCEL = 6,      /* acceleration (0, 0, 0): no direction */
    HF_ERR_NUMERIC = 7,         /* the step's result is not finite, q not unit or Sigma not positive definite */
    HF_SKIPPED_DYNAMIC = 8,     /* |a| too far from g: dynamic acceleration, update skipped */
    HF_REJECTED_GATE = 9        /* innovation failed the chi-square gate, update rejected */
} HfStatus;

#ifdef __cplusplus
}
#endif

#endif /* HF_STATUS_H */
