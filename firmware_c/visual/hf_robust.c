/* Deterministic robust fits (see hf_robust.h). */
#include "hf_robust.h"

#include <math.h>
#include <stddef.h>
#include <string.h>

/* The two DLT rows of the pair x -> u, unknowns h00 h01 h02 h10 h11 h12 h20 h21 (h22 = 1). */
static void dlt_rows(const float *x, const float *u, float *r0, float *r1)
{
    const float a = x[0], b = x[1];
    r0[0] = a; r0[1] = b; r0[2] = 1.0f; r0[3] = 0.0f; r0[4] = 0.0f; r0[5] = 0.0f;
    r0[6] = -a * u[0]; r0[7] = -b * u[0]; r0[8] = u[0];
    r1[0] = 0.0f; r1[1] = 0.0f; r1[2] = 0.0f; r1[3] = a; r1[4] = b; r1[5] = 1.0f;
    r1[6] = -a * u[1]; r1[7] = -b * u[1]; r1[8] = u[1];
}

/* Solve the 8x8 system A h = b in place (rows of 9: A | b), partial pivoting; -1 if a pivot is 0. */
static int solve8(float A[8][9], float h[8])
{
    int c, r, j;
    for (c = 0; c < 8; ++c) {
        int p = c;
        for (r = c + 1; r < 8; ++r) {
            if (fabsf(A[r][c]) > fabsf(A[p][c])) {
                p = r;
            }
        }
        if (A[p][c] == 0.0f) {
            return -1;
        }
        if (p != c) {
            float t[9];
            memcpy(t, A[p], sizeof t);
            memcpy(A[p], A[c], sizeof t);
            memcpy(A[c], t, sizeof t);
        }
        for (r = c + 1; r < 8; ++r) {
            const float f = A[r][c] / A[c][c];
            for (j = c; j < 9; ++j) {
                A[r][j] -= f * A[c][j];
            }
        }
    }
    for (c = 7; c >= 0; --c) {
        float s = A[c][8];
        for (j = c + 1; j < 8; ++j) {
            s -= A[c][j] * h[j];
        }
        h[c] = s / A[c][c];
    }
    return 0;
}

/* Least squares min |A h - b| over m rows (of 9: A | b) by Householder QR; -1 if rank deficient. */
static int lstsq8(float A[][9], int m, float h[8])
{
    float rmax = 0.0f;
    int c, r, j;
    for (c = 0; c < 8; ++c) {
        float norm = 0.0f, alpha, vtv;
        for (r = c; r < m; ++r) {
            norm += A[r][c] * A[r][c];
        }
        norm = sqrtf(norm);
        alpha = A[c][c] > 0.0f ? -norm : norm;
        A[c][c] -= alpha;  /* v = column - alpha e_c, stored in place */
        vtv = 0.0f;
        for (r = c; r < m; ++r) {
            vtv += A[r][c] * A[r][c];
        }
        for (j = c + 1; j < 9 && vtv > 0.0f; ++j) {
            float d = 0.0f;
            for (r = c; r < m; ++r) {
                d += A[r][c] * A[r][j];
            }
            d = 2.0f * d / vtv;
            for (r = c; r < m; ++r) {
                A[r][j] -= d * A[r][c];
            }
        }
        A[c][c] = alpha;  /* R's diagonal */
        rmax = fabsf(alpha) > rmax ? fabsf(alpha) : rmax;
    }
    for (c = 7; c >= 0; --c) {
        float s = A[c][8];
        if (!(fabsf(A[c][c]) > 1e-6f * rmax)) {
            return -1;
        }
        for (j = c + 1; j < 8; ++j) {
            s -= A[c][j] * h[j];
        }
        h[c] = s / A[c][c];
    }
    return 0;
}

static int degenerate(const float *x, const int idx[4], const float scale[2], float min_cross)
{
    static const int tri[4][3] = {{0, 1, 2}, {0, 1, 3}, {0, 2, 3}, {1, 2, 3}};
    int t;
    for (t = 0; t < 4; ++t) {
        const float *p = x + 2 * idx[tri[t][0]], *q = x + 2 * idx[tri[t][1]], *s = x + 2 * idx[tri[t][2]];
        const float ax = (q[0] - p[0]) * scale[0], ay = (q[1] - p[1]) * scale[1];
        const float bx = (s[0] - p[0]) * scale[0], by = (s[1] - p[1]) * scale[1];
        if (fabsf(ax * by - ay * bx) < min_cross) {
            return 1;
        }
    }
    return 0;
}

/* Inliers of M: squared pixel distance between M x and u at most thr2 (a non-finite one never is). */
static int count_inliers(const float M[9], const float *x, const float *u, int k, const float scale[2],
                         float thr2, uint8_t *inl)
{
    int i, n = 0;
    for (i = 0; i < k; ++i) {
        const float a = x[2 * i], b = x[2 * i + 1];
        const float w = a * M[6] + b * M[7] + M[8];
        const float ex = ((a * M[0] + b * M[1] + M[2]) / w - u[2 * i]) * scale[0];
        const float ey = ((a * M[3] + b * M[4] + M[5]) / w - u[2 * i + 1]) * scale[1];
        const float e = ex * ex + ey * ey;
        inl[i] = (uint8_t)(e <= thr2);  /* NaN compares false */
        n += inl[i];
    }
    return n;
}

static int minimal_homography(const float *x, const float *u, const int idx[4], float M[9])
{
    float A[8][9], h[8];
    int i;
    for (i = 0; i < 4; ++i) {
        dlt_rows(x + 2 * idx[i], u + 2 * idx[i], A[2 * i], A[2 * i + 1]);
    }
    if (solve8(A, h) != 0) {
        return -1;
    }
    memcpy(M, h, sizeof h);
    M[8] = 1.0f;
    return 0;
}

int hf_robust_homography(const float *x, const float *u, int k, const float scale[2], float threshold_px,
                  float min_cross_px2, float M[9], uint8_t *inlier)
{
    const float thr2 = threshold_px * threshold_px;
    uint8_t inl[HF_ROBUST_MAX];
    float A[2 * HF_ROBUST_MAX][9], h[8], Mi[9];
    int idx[4], best = 0, i, m = 0;
    if (k < 4 || k > HF_ROBUST_MAX) {
        return -1;
    }
    /* best < k: once every point is an inlier no later subset can have more, so the search stops there */
    for (idx[0] = 0; idx[0] < k && best < k; ++idx[0])
        for (idx[1] = idx[0] + 1; idx[1] < k && best < k; ++idx[1])
            for (idx[2] = idx[1] + 1; idx[2] < k && best < k; ++idx[2])
                for (idx[3] = idx[2] + 1; idx[3] < k && best < k; ++idx[3]) {
                    int n;
                    if (degenerate(x, idx, scale, min_cross_px2) || minimal_homography(x, u, idx, Mi) != 0) {
                        continue;
                    }
                    n = count_inliers(Mi, x, u, k, scale, thr2, inl);
                    if (n > best) {
                        best = n;
                        memcpy(inlier, inl, (size_t)k);
                    }
                }
    if (best == 0) {
        return -1;
    }
    for (i = 0; i < k; ++i) {
        if (inlier[i]) {
            dlt_rows(x + 2 * i, u + 2 * i, A[m], A[m + 1]);
            m += 2;
        }
    }
    if (m < 8 || lstsq8(A, m, h) != 0) {
        return -1;
    }
    memcpy(M, h, sizeof h);
    M[8] = 1.0f;
    return best;
}

void hf_robust_fit_similarity(const float *src, const float *dst, int k, const uint8_t *mask, float a[2], float t[2])
{
    float zx = 0.0f, zy = 0.0f, wx = 0.0f, wy = 0.0f, q = 0.0f, sr = 0.0f, si = 0.0f;
    int i, n = 0;
    for (i = 0; i < k; ++i) {
        if (mask == NULL || mask[i]) {
            zx += src[2 * i]; zy += src[2 * i + 1]; wx += dst[2 * i]; wy += dst[2 * i + 1];
            ++n;
        }
    }
    zx /= (float)n; zy /= (float)n; wx /= (float)n; wy /= (float)n;
    for (i = 0; i < k; ++i) {
        if (mask == NULL || mask[i]) {
            const float ax = src[2 * i] - zx, ay = src[2 * i + 1] - zy;
            const float bx = dst[2 * i] - wx, by = dst[2 * i + 1] - wy;
            q += ax * ax + ay * ay;
            sr += ax * bx + ay * by;  /* conj(z) w */
            si += ax * by - ay * bx;
        }
    }
    a[0] = q > 0.0f ? sr / q : 0.0f;
    a[1] = q > 0.0f ? si / q : 0.0f;
    t[0] = wx - (a[0] * zx - a[1] * zy);
    t[1] = wy - (a[0] * zy + a[1] * zx);
}

int hf_robust_similarity(const float *src, const float *dst, int k, float threshold, float A[6], uint8_t *inlier)
{
    const float thr2 = threshold * threshold;
    int i, j, l, best = 0;
    uint8_t inl[HF_ROBUST_MAX];
    float a[2], t[2];
    if (k < 2 || k > HF_ROBUST_MAX) {
        return -1;
    }
    for (i = 0; i < k && best < k; ++i) {  /* best < k: as hf_robust_homography's search */
        for (j = i + 1; j < k && best < k; ++j) {
            const float dzx = src[2 * j] - src[2 * i], dzy = src[2 * j + 1] - src[2 * i + 1];
            const float dwx = dst[2 * j] - dst[2 * i], dwy = dst[2 * j + 1] - dst[2 * i + 1];
            const float den = dzx * dzx + dzy * dzy;
            float ar, ai;
            int n = 0;
            if (dzx == 0.0f && dzy == 0.0f) {
                continue;
            }
            ar = (dwx * dzx + dwy * dzy) / den;  /* (w_j - w_i) / (z_j - z_i) */
            ai = (dwy * dzx - dwx * dzy) / den;
            for (l = 0; l < k; ++l) {
                const float zx = src[2 * l] - src[2 * i], zy = src[2 * l + 1] - src[2 * i + 1];
                const float ex = ar * zx - ai * zy + dst[2 * i] - dst[2 * l];
                const float ey = ar * zy + ai * zx + dst[2 * i + 1] - dst[2 * l + 1];
                inl[l] = (uint8_t)(ex * ex + ey * ey <= thr2);
                n += inl[l];
            }
            if (n > best) {
                best = n;
                memcpy(inlier, inl, (size_t)k);
            }
        }
    }
    if (best == 0) {
        return -1;
    }
    hf_robust_fit_similarity(src, dst, k, inlier, a, t);
    A[0] = a[0]; A[1] = -a[1]; A[2] = t[0];
    A[3] = a[1]; A[4] = a[0]; A[5] = t[1];
    return best;
}
