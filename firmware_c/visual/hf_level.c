/* Levelling and the rigid fit between levelled views (see hf_level.h; pyref/vision/levelling.py). */
#include "hf_level.h"

#include <math.h>
#include <stddef.h>

#include "hf_trig.h"

static int finite(float x) { return x - x == 0.0f; }

int hf_level_rotation(const float q[4], float R[9])
{
    const float n2 = q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3];
    float w, x, y, z, inv;
    if (!(n2 > 0.0f) || !finite(n2)) {
        return -1;
    }
    inv = 1.0f / sqrtf(n2);
    w = q[0] * inv; x = q[1] * inv; y = q[2] * inv; z = q[3] * inv;
    R[0] = w * w + x * x - y * y - z * z; R[1] = 2.0f * (x * y - w * z);       R[2] = 2.0f * (x * z + w * y);
    R[3] = 2.0f * (x * y + w * z);       R[4] = w * w - x * x + y * y - z * z; R[5] = 2.0f * (y * z - w * x);
    R[6] = 2.0f * (x * z - w * y);       R[7] = 2.0f * (y * z + w * x);       R[8] = w * w - x * x - y * y + z * z;
    return 0;
}

void hf_level_mul(const float A[9], const float B[9], float C[9])
{
    int r, c;
    for (r = 0; r < 3; ++r) {
        for (c = 0; c < 3; ++c) {
            C[3 * r + c] = A[3 * r] * B[c] + A[3 * r + 1] * B[3 + c] + A[3 * r + 2] * B[6 + c];
        }
    }
}

void hf_level_tilt_matrix(const float R_WB[9], float T[9], float *psi)
{
    const float a = hf_trig_atan2(R_WB[3], R_WB[0]);
    float s, c, Z[9];
    hf_trig_sincos(a, &s, &c);
    Z[0] = c;  Z[1] = s; Z[2] = 0.0f;
    Z[3] = -s; Z[4] = c; Z[5] = 0.0f;
    Z[6] = 0.0f; Z[7] = 0.0f; Z[8] = 1.0f;
    hf_level_mul(Z, R_WB, T);
    if (psi != NULL) {
        *psi = a;
    }
}

int hf_level_tilt_from_up(const float up[3], float T[9])
{
    const float n = sqrtf(up[0] * up[0] + up[1] * up[1] + up[2] * up[2]);
    float u[3], k[2], sk, K[9], K2[9];
    int i;
    if (!(n > 0.0f) || !finite(n)) {
        return -1;
    }
    for (i = 0; i < 3; ++i) {
        u[i] = up[i] / n;
    }
    k[0] = u[1];  /* up x e_z = (u_y, -u_x, 0) */
    k[1] = -u[0];
    sk = sqrtf(k[0] * k[0] + k[1] * k[1]);
    for (i = 0; i < 9; ++i) {
        T[i] = (i % 4 == 0) ? 1.0f : 0.0f;
    }
    if (sk < 1e-12f) {
        return 0;
    }
    k[0] /= sk;
    k[1] /= sk;
    K[0] = 0.0f;  K[1] = 0.0f;   K[2] = k[1];
    K[3] = 0.0f;  K[4] = 0.0f;   K[5] = -k[0];
    K[6] = -k[1]; K[7] = k[0];   K[8] = 0.0f;
    hf_level_mul(K, K, K2);
    for (i = 0; i < 9; ++i) {  /* Rodrigues: I + sin K + (1 - cos) K^2 */
        T[i] += sk * K[i] + (1.0f - u[2]) * K2[i];
    }
    return 0;
}

int hf_level_point(const float M[9], float x, float y, float p[2])
{
    const float rx = M[0] * x + M[1] * y + M[2], ry = M[3] * x + M[4] * y + M[5];
    const float z = -(M[6] * x + M[7] * y + M[8]);
    if (!(z > 1e-6f)) {
        p[0] = p[1] = NAN;
        return 0;
    }
    p[0] = rx / z;
    p[1] = ry / z;
    return 1;
}

int hf_level_unlevel_point(const float M[9], const float p[2], float xn[2])
{
    /* M^T (px, py, -1) */
    const float rx = M[0] * p[0] + M[3] * p[1] - M[6], ry = M[1] * p[0] + M[4] * p[1] - M[7];
    const float rz = M[2] * p[0] + M[5] * p[1] - M[8];
    if (!(rz > 1e-6f)) {
        xn[0] = xn[1] = NAN;
        return 0;
    }
    xn[0] = rx / rz;
    xn[1] = ry / rz;
    return 1;
}

void hf_level_similarity_apply(const HfLevelSimilarity *sim, const float p[2], float out[2])
{
    float sn, c;
    hf_trig_sincos(sim->beta, &sn, &c);
    out[0] = sim->s * (c * p[0] - sn * p[1]) + sim->t[0];
    out[1] = sim->s * (sn * p[0] + c * p[1]) + sim->t[1];
}

void hf_level_fit_similarity(const float *a, const float *b, int n, const uint8_t *mask, HfLevelSimilarity *out)
{
    float ma[2] = {0.0f, 0.0f}, mb[2] = {0.0f, 0.0f}, num[2] = {0.0f, 0.0f}, den = 0.0f, k[2];
    int i, m = 0;
    for (i = 0; i < n; ++i) {
        if (mask == NULL || mask[i]) {
            ma[0] += a[2 * i]; ma[1] += a[2 * i + 1];
            mb[0] += b[2 * i]; mb[1] += b[2 * i + 1];
            ++m;
        }
    }
    if (m > 0) {
        ma[0] /= (float)m; ma[1] /= (float)m; mb[0] /= (float)m; mb[1] /= (float)m;
    }
    for (i = 0; i < n; ++i) {
        if (mask == NULL || mask[i]) {  /* conj(za - ma) (zb - mb) */
            const float ax = a[2 * i] - ma[0], ay = a[2 * i + 1] - ma[1];
            const float bx = b[2 * i] - mb[0], by = b[2 * i + 1] - mb[1];
            num[0] += ax * bx + ay * by;
            num[1] += ax * by - ay * bx;
            den += ax * ax + ay * ay;
        }
    }
    den = den > 1e-30f ? den : 1e-30f;
    k[0] = num[0] / den;
    k[1] = num[1] / den;
    out->s = sqrtf(k[0] * k[0] + k[1] * k[1]);
    out->beta = hf_trig_atan2(k[1], k[0]);
    out->t[0] = mb[0] - (k[0] * ma[0] - k[1] * ma[1]);
    out->t[1] = mb[1] - (k[0] * ma[1] + k[1] * ma[0]);
}

/* Inliers of the exact similarity through points i and j (k = db / da); -1 if they coincide. */
static int pair_inliers(const float *a, const float *b, int n, int i, int j, float threshold, uint8_t *inl)
{
    const float dax = a[2 * j] - a[2 * i], day = a[2 * j + 1] - a[2 * i + 1];
    const float dbx = b[2 * j] - b[2 * i], dby = b[2 * j + 1] - b[2 * i + 1];
    const float q = dax * dax + day * day;
    float kr, ki;
    int m, cnt = 0;
    if (!(q > 0.0f)) {
        return -1;
    }
    kr = (dbx * dax + dby * day) / q;
    ki = (dby * dax - dbx * day) / q;
    for (m = 0; m < n; ++m) {  /* |k (a_m - a_i) - (b_m - b_i)| */
        const float ux = a[2 * m] - a[2 * i], uy = a[2 * m + 1] - a[2 * i + 1];
        const float ex = kr * ux - ki * uy - (b[2 * m] - b[2 * i]);
        const float ey = kr * uy + ki * ux - (b[2 * m + 1] - b[2 * i + 1]);
        inl[m] = (uint8_t)(sqrtf(ex * ex + ey * ey) <= threshold);
        cnt += inl[m];
    }
    return cnt;
}

static int refit(const float *a, const float *b, int n, float threshold, HfLevelSimilarity *sim, uint8_t *inl)
{
    int i, cnt = 0;
    hf_level_fit_similarity(a, b, n, inl, sim);
    for (i = 0; i < n; ++i) {
        float p[2], ex, ey;
        hf_level_similarity_apply(sim, &a[2 * i], p);
        ex = p[0] - b[2 * i];
        ey = p[1] - b[2 * i + 1];
        inl[i] = (uint8_t)(sqrtf(ex * ex + ey * ey) <= threshold);
        cnt += inl[i];
    }
    return cnt;
}

int hf_level_robust_fit(const float *a, const float *b, int n, float threshold, int min_inliers,
                        float sigma_floor, HfLevelRigidFit *fit)
{
    const int need = min_inliers > 2 ? min_inliers : 2;
    uint8_t best[HF_LEVEL_MAX_POINTS], cur[HF_LEVEL_MAX_POINTS];
    float ma[2] = {0.0f, 0.0f}, sq = 0.0f, spread = 0.0f, sigma_pt;
    int i, j, cnt, most = -1, pass;
    if (n < need || n > HF_LEVEL_MAX_POINTS) {
        return 0;
    }
    for (i = 0; i < n; ++i) {
        for (j = i + 1; j < n; ++j) {
            cnt = pair_inliers(a, b, n, i, j, threshold, cur);
            if (cnt > most) {
                most = cnt;
                for (cnt = 0; cnt < n; ++cnt) {
                    best[cnt] = cur[cnt];
                }
            }
        }
    }
    cnt = most;
    for (pass = 0; pass < 2; ++pass) {
        if (cnt < need) {
            return 0;
        }
        cnt = refit(a, b, n, threshold, &fit->sim, best);
    }
    if (cnt < need) {
        return 0;
    }
    hf_level_fit_similarity(a, b, n, best, &fit->sim);
    for (i = 0; i < n; ++i) {
        fit->inliers[i] = best[i];
        if (best[i]) {
            float p[2], ex, ey;
            hf_level_similarity_apply(&fit->sim, &a[2 * i], p);
            ex = p[0] - b[2 * i];
            ey = p[1] - b[2 * i + 1];
            sq += ex * ex + ey * ey;
            ma[0] += a[2 * i];
            ma[1] += a[2 * i + 1];
        }
    }
    ma[0] /= (float)cnt;
    ma[1] /= (float)cnt;
    for (i = 0; i < n; ++i) {
        if (best[i]) {
            const float dx = a[2 * i] - ma[0], dy = a[2 * i + 1] - ma[1];
            spread += dx * dx + dy * dy;
        }
    }
    fit->n_inliers = cnt;
    fit->rms = sqrtf(sq / (float)cnt);
    sigma_pt = cnt > 2 ? sqrtf(sq / (float)(2 * cnt - 4)) : 0.0f;
    sigma_pt = sigma_pt > sigma_floor ? sigma_pt : sigma_floor;
    fit->sigma_beta = sigma_pt / (fit->sim.s * sqrtf(spread > 1e-30f ? spread : 1e-30f));
    return cnt;
}
