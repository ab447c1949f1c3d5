/*
 * hoverfuse visual module: deterministic robust fits, step for step those of pyref/vision/robust_fit.py
 * (every minimal sample in lexicographic order, the first with the most inliers, then least squares
 * over its inliers; docs/visual_yaw.md). Points are interleaved (x0, y0, x1, y1, ...), k <= HF_ROBUST_MAX.
 */
#ifndef HF_ROBUST_H
#define HF_ROBUST_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define HF_ROBUST_MAX 16

/* Homography u ~ M x (M22 = 1) between normalized points; scale (fu, fv) turns normalized distances into
 * pixels for the threshold and the collinearity test (a 4-subset with a triangle of twice-area below
 * min_cross_px2 is skipped). Writes M (row-major) and inlier[i] (0/1); returns the inlier count, or -1 when
 * no subset is usable or the least squares is singular (M and inlier then undefined). */
int hf_robust_homography(const float *x, const float *u, int k, const float scale[2], float threshold_px,
                  float min_cross_px2, float M[9], uint8_t *inlier);
/* Similarity dst ~ a src + t (a complex) by every pair, threshold in the points' units. A = [[ar, -ai, tx],
 * [ai, ar, ty]]; returns the inlier count, or -1 without a usable pair. */
int hf_robust_similarity(const float *src, const float *dst, int k, float threshold, float A[6], uint8_t *inlier);
/* Least-squares similarity over the points with mask[i] != 0 (mask NULL: all), as complex a and t. */
void hf_robust_fit_similarity(const float *src, const float *dst, int k, const uint8_t *mask, float a[2], float t[2]);

#ifdef __cplusplus
}
#endif

#endif
