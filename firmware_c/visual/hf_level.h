/*
 * hoverfuse visual module: IMU levelling of floor correspondences and the rigid (similarity) fit between two
 * levelled views, step for step pyref/vision/levelling.py (float here, double there).
 *
 * A pixel's bearing ray, rotated camera -> body (R_BS) -> gravity-aligned with the body's heading (the tilt
 * T = Rz(-psi) R_WB), and scaled onto the plane z = -1 is a floor point; two views of the same floor then
 * differ by a 2-D similarity p_B = s R(beta) p_A + t whose beta is the body-yaw change psi_A - psi_B.
 * Matrices are row-major 3x3 (float[9]); points are interleaved (x0, y0, x1, y1, ...).
 */
#ifndef HF_LEVEL_H
#define HF_LEVEL_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define HF_LEVEL_MAX_POINTS 16

/* p_B = s R(beta) p_A + t */
typedef struct {
    float s, beta, t[2];
} HfLevelSimilarity;

typedef struct {
    HfLevelSimilarity sim;
    uint8_t inliers[HF_LEVEL_MAX_POINTS];
    int n_inliers;
    float rms;         /* residual rms over the inliers (levelled-plane units) */
    float sigma_beta;  /* standard error of the rotation, rad */
} HfLevelRigidFit;

/* R(q), body-to-world, of the quaternion q = (w, x, y, z) normalized first; -1 (R untouched) if q is zero or
 * not finite. */
int hf_level_rotation(const float q[4], float R[9]);
/* T = Rz(-psi) R_WB with psi = atan2(R10, R00) (the heading, also returned in *psi if not NULL). */
void hf_level_tilt_matrix(const float R_WB[9], float T[9], float *psi);
/* The smallest rotation taking the body-frame up vector to e_z; -1 (T untouched) if up is zero or not finite. */
int hf_level_tilt_from_up(const float up[3], float T[9]);
/* C = A B (3x3). */
void hf_level_mul(const float A[9], const float B[9], float C[9]);
/* Normalized camera coordinates (x, y) -> levelled floor point p with M = T R_BS; 0 if the ray points above
 * the horizon (p NaN), else 1. */
int hf_level_point(const float M[9], float x, float y, float p[2]);
/* Inverse: floor point p -> normalized camera coordinates; 0 if behind the camera (NaN), else 1. */
int hf_level_unlevel_point(const float M[9], const float p[2], float xn[2]);
/* out = s R(beta) p + t */
void hf_level_similarity_apply(const HfLevelSimilarity *sim, const float p[2], float out[2]);
/* Least-squares similarity b ~ s R a + t over the points with mask[i] != 0 (mask NULL: all), as pyref's
 * fit_similarity (closed form, complex numbers). */
void hf_level_fit_similarity(const float *a, const float *b, int n, const uint8_t *mask, HfLevelSimilarity *out);
/* Consensus over every point pair (lexicographic, the first with the most inliers), least squares on its
 * inliers twice, then rms and sigma_beta, as pyref's robust_fit; n <= HF_LEVEL_MAX_POINTS. Returns the
 * inlier count, or 0 (fit undefined) when fewer than max(2, min_inliers) points or inliers remain. */
int hf_level_robust_fit(const float *a, const float *b, int n, float threshold, int min_inliers,
                        float sigma_floor, HfLevelRigidFit *fit);

#ifdef __cplusplus
}
#endif

#endif
