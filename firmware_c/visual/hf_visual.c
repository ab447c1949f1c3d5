/* hoverfuse visual yaw, paper mode (see hf_visual.h; the steps are pyref's VisualYaw, docs/visual_yaw.md). */
#include "hf_visual.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "hf_robust.h"
#include "hf_trig.h"
#include "hf_vmath.h"

const HfVisualSettings hf_visual_default_settings = {
    6, 3, 3, 0, 1, 1, 1.0f / 6.0f, 1.0f, 5, 0.1f, 1.3f, 8.0f, 247.0f, 2.0f, 0.2f, 0.1f, 3.0f, 1,
};

HfStatus hf_visual_settings_check(const HfVisualSettings *s)
{
    const int n = s == NULL ? 0 : s->grid_cols * s->grid_rows;
    if (s == NULL || s->log2_patch < HF_FFT_MIN_LOG2 || s->log2_patch > HF_FFT_MAX_LOG2 || s->grid_cols < 1 ||
        s->grid_rows < 1 || n < 4 || n > HF_VISUAL_MAX_PATCHES || s->margin_px < 0 || s->min_inliers < 4 ||
        s->min_inliers > n || !(s->ransac_threshold_px > 0.0f) || !(s->min_peak >= 0.0f && s->min_peak < 1.0f) ||
        !(s->min_peak_ratio >= 1.0f) || !(s->dark_mean >= 0.0f && s->dark_mean < s->saturated_mean &&
                                          s->saturated_mean <= 255.0f) ||
        !(s->min_std >= 0.0f) || !(s->max_scale_change > 0.0f && s->max_scale_change < 1.0f) ||
        !(s->max_perspective > 0.0f) || !(s->hover_check_px > 0.0f) || s->lowpass != s->lowpass ||
        (s->cache_spectra != 0 && s->cache_spectra != 1)) {
        return HF_ERR_ARG;
    }
    return HF_OK;
}

/* numpy.linspace(lo, lo + span, count).round() (ties to even), exactly, in integers. */
static int grid_origin(int lo, int span, int i, int count)
{
    int q, r, den;
    if (count == 1) {
        return lo + span / 2;
    }
    den = count - 1;
    q = (i * span) / den;
    r = (i * span) % den;
    if (2 * r > den || (2 * r == den && (q & 1))) {
        ++q;
    }
    return lo + q;
}

/* The part [lo, lo + len) of one axis of the reference frame a patch at o may need (refinement reach P/2). */
static void window_axis(int o, int length, int P, int *lo, int *len)
{
    const int max_o = length - P, R = P / 2;
    const int a = max_o - R > 0 ? max_o - R : 0, b = R < max_o ? R : max_o;
    *lo = o < a ? o : a;
    *len = (o > b ? o : b) + P - *lo;
}

/* Grid, windows and the buffer's layout; returns the bytes needed (0: does not fit). */
static size_t layout(HfVisual *v, const HfVisualSettings *s, const HfCamera *cam)
{
    const int P = 1 << s->log2_patch, W = cam->width, H = cam->height;
    const size_t bins = (size_t)HF_FFT_HALF_BINS(P);
    size_t bytes = 0;
    int i;
    if (P + 2 * s->margin_px > (W < H ? W : H)) {
        return 0;
    }
    v->patch = P;
    v->n_patches = s->grid_cols * s->grid_rows;
    /* work: one half spectrum and one real patch; then the phasor bytes (2 a bin) of the reference's and the
     * current frame's patches with the cache, else one re-cut reference's; then the windows */
    bytes = bins * sizeof(HfFftComplex) + (size_t)P * (size_t)P * sizeof(float) +
            (s->cache_spectra ? 2u * (size_t)v->n_patches : 1u) * (size_t)hf_fft_phasor_bytes(s->log2_patch);
    for (i = 0; i < v->n_patches; ++i) {
        const int c = i % s->grid_cols, r = i / s->grid_cols;
        v->origin[i][0] = grid_origin(s->margin_px, W - 2 * s->margin_px - P, c, s->grid_cols);
        v->origin[i][1] = grid_origin(s->margin_px, H - 2 * s->margin_px - P, r, s->grid_rows);
        window_axis(v->origin[i][0], W, P, &v->win[i][0], &v->win[i][2]);
        window_axis(v->origin[i][1], H, P, &v->win[i][1], &v->win[i][3]);
        v->win_offset[i] = bytes;
        /* with the cache, a window no larger than its patch (one the refinement never re-cuts) is not kept */
        v->kept[i] = !s->cache_spectra || v->win[i][2] > P || v->win[i][3] > P;
        bytes += v->kept[i] ? (size_t)v->win[i][2] * (size_t)v->win[i][3] : 0u;
    }
    return bytes + 8u;  /* + alignment slack */
}

size_t hf_visual_buffer_bytes(const HfVisualSettings *s, const HfCamera *cam)
{
    HfVisual tmp;
    if (hf_visual_settings_check(s) != HF_OK || hf_camera_check(cam) != HF_OK) {
        return 0;
    }
    return layout(&tmp, s, cam);
}

HfVisualStatus hf_visual_setup(HfVisual *v, const HfVisualSettings *s, const HfCamera *cam, void *buffer,
                               size_t bytes, float initial_yaw)
{
    HfVisual t;
    size_t need, bins;
    uint8_t *base;
    int i;
    if (s == NULL) {
        s = &hf_visual_default_settings;
    }
    if (v == NULL || buffer == NULL || hf_visual_settings_check(s) != HF_OK || hf_camera_check(cam) != HF_OK ||
        initial_yaw - initial_yaw != 0.0f) {
        return HF_VISUAL_ERR_ARG;
    }
    memset(&t, 0, sizeof t);
    need = layout(&t, s, cam);
    if (need == 0 || bytes < need || hf_fft_setup(&t.fft, s->log2_patch) != 0) {
        return HF_VISUAL_ERR_ARG;
    }
    t.settings = *s;
    t.cam = *cam;
    hf_phasecorr_hann(t.patch, t.hann);
    hf_phasecorr_weight(t.patch, s->lowpass, t.weight);
    for (i = 0; i < t.patch; ++i) {
        t.weight[i] *= t.weight[i];  /* the product's weight: g^2 */
    }
    t.axis_z = cam->R_BS[8];
    t.yaw = initial_yaw;
    t.delta = NAN;
    t.status = -1;
    base = (uint8_t *)buffer + ((8u - ((uintptr_t)buffer & 7u)) & 7u);
    bins = (size_t)HF_FFT_HALF_BINS(t.patch);
    t.work = (HfFftComplex *)(void *)base;
    t.work_real = (float *)(void *)(t.work + bins);
    t.q = (uint8_t *)(void *)(t.work_real + (size_t)t.patch * (size_t)t.patch);
    t.ref_pixels = base;  /* win_offset[] count from the start of the buffer */
    for (i = 0; i < HF_VISUAL_MAX_PATCHES; ++i) {
        t.peaks[i].d[0] = t.peaks[i].d[1] = t.peaks[i].peak = t.peaks[i].ratio = 0.0f;
    }
    *v = t;
    return HF_VISUAL_OK;
}

void hf_visual_reset(HfVisual *v, float yaw)
{
    if (v != NULL) {
        v->have_ref = 0;
        if (yaw - yaw == 0.0f) {
            v->yaw = yaw;
            v->yaw_lo = 0.0f;
        }
    }
}

/* The first byte in memory of a word read with memcpy. */
#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ == __ORDER_BIG_ENDIAN__
#define HF_LOW_BYTE(w) ((w) >> 24)
#else
#define HF_LOW_BYTE(w) ((w) & 0xffu)
#endif

#if defined(__GNUC__) && (defined(__SSE2__) || defined(__ARM_NEON)) && !defined(HF_FFT_PORTABLE)
#define HF_VISUAL_VEC 1  /* a host's integer vectors (GCC and clang) for the frame gate */
typedef uint32_t HfVu __attribute__((vector_size(32)));
#endif

/* Exact integer sums on every 4th pixel of every 4th row, then the mean and std (both modes' gates). */
int hf_visual_frame_gate(const uint8_t *img, int W, int H, int stride, float dark_mean, float saturated_mean,
                         float min_std)
{
    uint64_t sum = 0, sq = 0, cnt = 0;
    float mean, var;
    int x, y;
    for (y = 0; y < H; y += 4) {
        const uint8_t *row = img + (size_t)y * (size_t)stride;
        for (x = 0; x < W;) {  /* 32-bit partial sums (4,096 squares < 2^32) */
            const int end = W - x > 4 * 4096 ? x + 4 * 4096 : W;
            uint32_t s1 = 0, s2 = 0;
#ifdef HF_VISUAL_VEC
            {  /* the first bytes of eight words a step, in lanes (each a part of the 4,096 samples); the next
                * sampled row's lines are fetched meanwhile (the gate waits for memory more than it adds) */
                const uint8_t *next = y + 4 < H ? row + 4 * (size_t)stride : row;
                HfVu w, v1 = {0}, v2 = {0};
                uint32_t l1[8], l2[8], l;
                for (; x + 32 <= end; x += 32) {
                    __builtin_prefetch(next + x);
                    memcpy(&w, row + x, sizeof w);
                    w = HF_LOW_BYTE(w);
                    v1 += w;
                    v2 += w * w;
                    cnt += 8;
                }
                memcpy(l1, &v1, sizeof l1);
                memcpy(l2, &v2, sizeof l2);
                for (l = 0; l < 8; ++l) {
                    s1 += l1[l];
                    s2 += l2[l];
                }
            }
#endif
            for (; x + 12 < end; x += 16) {
                const uint32_t a = row[x], b = row[x + 4], c = row[x + 8], d = row[x + 12];
                s1 += a + b + c + d;
                s2 += a * a + b * b + c * c + d * d;
                cnt += 4;
            }
            for (; x < end; x += 4) {
                s1 += row[x];
                s2 += (uint32_t)row[x] * row[x];
                ++cnt;
            }
            sum += s1;
            sq += s2;
        }
    }
    mean = (float)sum / (float)cnt;
    var = (float)(sq * cnt - sum * sum) / ((float)cnt * (float)cnt);
    if (mean < dark_mean) {
        return HF_VISUAL_DARK;
    }
    if (mean > saturated_mean) {
        return HF_VISUAL_SATURATED;
    }
    return sqrtf(var) < min_std ? HF_VISUAL_TEXTURELESS : HF_VISUAL_OK;
}

static HfVisualStatus record(HfVisual *v, int status, float delta)
{
    v->status = status;
    v->delta = status == HF_VISUAL_OK ? delta : NAN;
    v->counts[status] += 1u;
    return (HfVisualStatus)status;
}

static const uint8_t *ref_at(const HfVisual *v, int i, int x, int y)
{
    return v->ref_pixels + v->win_offset[i] + (size_t)(y - v->win[i][1]) * (size_t)v->win[i][2] +
           (size_t)(x - v->win[i][0]);
}

static const uint8_t *cur_at(const uint8_t *img, int stride, int x, int y)
{
    return img + (size_t)y * (size_t)stride + (size_t)x;
}

/* Patch i's phasor bytes in set 0 or 1 (the reference's is set ref_set; without the cache, one slot). */
static uint8_t *q_of(const HfVisual *v, int set, int i)
{
    const size_t slot = (size_t)v->fft.phasor_bytes;
    return v->settings.cache_spectra ? v->q + ((size_t)set * (size_t)v->n_patches + (size_t)i) * slot : v->q;
}

static uint8_t *ref_q(const HfVisual *v, int i) { return q_of(v, v->ref_set, i); }

/* The phasors of the n x n patch at (x, y) of the reference's window i into work and q. */
static void ref_phasors(HfVisual *v, int i, int x, int y, uint8_t *q)
{
    hf_phasecorr_phasors(&v->fft, ref_at(v, i, x, y), v->win[i][2], v->hann, v->work_real, v->work, q);
}

/* First pass: the current frame's phasors at the grid against the reference's: the cached ones (kept for the
 * second pass; the current ones go to cur_q, the next reference), or recomputed from its windows. */
static void first_pass(HfVisual *v, const uint8_t *img, int stride)
{
    int i;
    for (i = 0; i < v->n_patches; ++i) {
        const uint8_t *at = cur_at(img, stride, v->origin[i][0], v->origin[i][1]);
        if (!v->settings.cache_spectra && !v->have_ref) {
            continue;  /* the first frame: only its windows are kept */
        }
        if (!v->settings.cache_spectra) {
            ref_phasors(v, i, v->origin[i][0], v->origin[i][1], ref_q(v, i));
        }
        if (v->have_ref) {
            hf_phasecorr_phasors_correlate(&v->fft, at, stride, v->hann, v->weight, ref_q(v, i), v->work_real, v->work,
                                    v->settings.cache_spectra ? q_of(v, 1 - v->ref_set, i) : NULL, v->settings.subpixel,
                                    &v->peaks[i]);
        } else {  /* the first frame (with the cache): only its bytes */
            hf_phasecorr_phasors(&v->fft, at, stride, v->hann, v->work_real, v->work, q_of(v, 1 - v->ref_set, i));
        }
    }
}

/* The current phasors become the reference's (cache_spectra). */
static void keep_current_spectra(HfVisual *v)
{
    v->ref_set = 1 - v->ref_set;
}

/* A patch's centre (the Hann window's peak), as pyref's: origin + (P - 1) / 2. */
static float centre(const HfVisual *v, int i, int axis)
{
    return (float)v->origin[i][axis] + 0.5f * (float)(v->patch - 1);
}

/* The refinement's guide: per-patch shifts predicted by a similarity (every pair, 3 px) of the first-pass
 * points with peak >= min_peak; 0 if fewer than 3 such points or inliers. */
static int guide(const HfVisual *v, float pred[][2])
{
    float src[2 * HF_VISUAL_MAX_PATCHES], dst[2 * HF_VISUAL_MAX_PATCHES], A[6];
    uint8_t inl[HF_VISUAL_MAX_PATCHES];
    int i, k = 0;
    for (i = 0; i < v->n_patches; ++i) {
        if (v->peaks[i].peak >= v->settings.min_peak) {
            src[2 * k] = centre(v, i, 0);
            src[2 * k + 1] = centre(v, i, 1);
            dst[2 * k] = src[2 * k] + v->peaks[i].d[0];
            dst[2 * k + 1] = src[2 * k + 1] + v->peaks[i].d[1];
            ++k;
        }
    }
    if (k < 3 || hf_robust_similarity(src, dst, k, 3.0f, A, inl) < 3) {
        return 0;
    }
    for (i = 0; i < v->n_patches; ++i) {
        const float x = centre(v, i, 0), y = centre(v, i, 1);
        pred[i][0] = A[0] * x + A[1] * y + A[2] - x;
        pred[i][1] = A[3] * x + A[4] * y + A[5] - y;
    }
    return 1;
}

static int clampi(int x, int lo, int hi) { return x < lo ? lo : (x > hi ? hi : x); }

/* Second pass of patch i with the windows moved by the integer shift n (pyref's _refine); 1 if it is used. */
static int second_pass(HfVisual *v, const uint8_t *img, int stride, int i, const int n[2], int guided,
                       float prev_pt[2], float d[2])
{
    const int P = v->patch, R = P / 2;
    const int reach = abs(n[0]) > abs(n[1]) ? abs(n[0]) : abs(n[1]);
    int cur_o[2], prev_o[2], a;
    HfPhasecorrPeak pk;
    if (reach == 0 || reach > R) {
        return 0;
    }
    for (a = 0; a < 2; ++a) {
        cur_o[a] = clampi(v->origin[i][a] + n[a], 0, (a ? v->cam.height : v->cam.width) - P);
        prev_o[a] = cur_o[a] - n[a];
        if (prev_o[a] < v->win[i][a] || prev_o[a] + P > v->win[i][a] + v->win[i][a + 2]) {
            return 0;  /* outside the kept window (cannot happen with the layout's reach) */
        }
    }
    if (!v->settings.cache_spectra || prev_o[0] != v->origin[i][0] || prev_o[1] != v->origin[i][1]) {
        ref_phasors(v, i, prev_o[0], prev_o[1], ref_q(v, i));  /* re-cut (the cached one is not needed after) */
    }
    hf_phasecorr_phasors_correlate(&v->fft, cur_at(img, stride, cur_o[0], cur_o[1]), stride, v->hann, v->weight,
                            ref_q(v, i), v->work_real, v->work, NULL, v->settings.subpixel, &pk);
    if (!(fabsf(pk.d[0]) <= 3.0f && fabsf(pk.d[1]) <= 3.0f) || (!guided && !(pk.peak >= v->peaks[i].peak))) {
        return 0;
    }
    for (a = 0; a < 2; ++a) {
        prev_pt[a] = (float)prev_o[a] + 0.5f * (float)(P - 1);
        d[a] = (float)n[a] + pk.d[a];
    }
    v->peaks[i] = pk;
    return 1;
}

/* Reference points and displacements of every patch, after the refinement if it is on. */
static void correspondences(HfVisual *v, const uint8_t *img, int stride, float prev_pt[][2], float d[][2])
{
    float pred[HF_VISUAL_MAX_PATCHES][2];
    const int guided = v->settings.refine ? guide(v, pred) : 0;
    int i, a;
    for (i = 0; i < v->n_patches; ++i) {
        int n[2];
        for (a = 0; a < 2; ++a) {
            prev_pt[i][a] = centre(v, i, a);
            d[i][a] = v->peaks[i].d[a];
            float p = guided ? pred[i][a] : d[i][a];
            p = fabsf(p) <= (float)(2 * v->patch) ? p : (float)(2 * v->patch);  /* beyond reach, also NaN */
            n[a] = (int)hf_vmath_rintf(p);
        }
        if (v->settings.refine) {
            (void)second_pass(v, img, stride, i, n, guided, prev_pt[i], d[i]);
        }
    }
}

/* Is M (normalized coordinates, M22 = 1) near a rotation about the optical axis, and do the inlier pairs
 * (undistorted pixels) fit a similarity within hover_check_px (pyref's _hovering)? */
static int hovering(const HfVisualSettings *s, const float M[9], const float *prev, const float *cur, int k)
{
    /* singular values of the 2x2 block in closed form */
    const float e = 0.5f * (M[0] + M[4]), f = 0.5f * (M[0] - M[4]);
    const float g = 0.5f * (M[3] + M[1]), h = 0.5f * (M[3] - M[1]);
    const float q = sqrtf(e * e + h * h), r = sqrtf(f * f + g * g);
    const float s1 = q + r, s2 = fabsf(q - r);
    float a[2], t[2];
    int i;
    if (!(fabsf(s1 * s2 - 1.0f) <= s->max_scale_change && s1 / s2 - 1.0f <= s->max_scale_change &&
          sqrtf(M[6] * M[6] + M[7] * M[7]) <= s->max_perspective)) {
        return 0;
    }
    hf_robust_fit_similarity(prev, cur, k, NULL, a, t);
    for (i = 0; i < k; ++i) {
        const float x = prev[2 * i], y = prev[2 * i + 1];
        const float ex = a[0] * x - a[1] * y + t[0] - cur[2 * i];
        const float ey = a[1] * x + a[0] * y + t[1] - cur[2 * i + 1];
        if (!(sqrtf(ex * ex + ey * ey) <= s->hover_check_px)) {
            return 0;
        }
    }
    return 1;
}

/* Peak gates, undistortion, homography and the hovering gates; the body yaw change in *delta when HF_VISUAL_OK. */
static int register_frame(HfVisual *v, float prev_pt[][2], float d[][2], float *delta)
{
    const HfVisualSettings *s = &v->settings;
    const float scale[2] = {v->cam.fu, v->cam.fv};
    float x[2 * HF_VISUAL_MAX_PATCHES], u[2 * HF_VISUAL_MAX_PATCHES], M[9];
    float px[2 * HF_VISUAL_MAX_PATCHES], pu[2 * HF_VISUAL_MAX_PATCHES];
    uint8_t inl[HF_VISUAL_MAX_PATCHES];
    int i, k = 0, m = 0;
    for (i = 0; i < v->n_patches; ++i) {
        if (v->peaks[i].peak >= s->min_peak && v->peaks[i].ratio >= s->min_peak_ratio) {
            hf_camera_normalize(&v->cam, prev_pt[i][0], prev_pt[i][1], &x[2 * k], &x[2 * k + 1]);
            hf_camera_normalize(&v->cam, prev_pt[i][0] + d[i][0], prev_pt[i][1] + d[i][1], &u[2 * k], &u[2 * k + 1]);
            ++k;
        }
    }
    v->n_used = k;
    v->n_inliers = 0;
    if (k < 4 || k < s->min_inliers) {
        return HF_VISUAL_WEAK_PEAKS;
    }
    v->n_inliers = hf_robust_homography(x, u, k, scale, s->ransac_threshold_px, 0.25f * (float)(v->patch * v->patch), M, inl);
    if (v->n_inliers < 0) {
        v->n_inliers = 0;
        return HF_VISUAL_NOT_ROTATION;
    }
    for (i = 0; i < 9; ++i) {
        if (M[i] - M[i] != 0.0f) {
            v->n_inliers = 0;
            return HF_VISUAL_NOT_ROTATION;
        }
    }
    if (v->n_inliers < s->min_inliers) {
        return HF_VISUAL_TOO_FEW_INLIERS;
    }
    for (i = 0; i < k; ++i) {
        if (inl[i]) {
            px[2 * m] = x[2 * i] * scale[0] + v->cam.cu;
            px[2 * m + 1] = x[2 * i + 1] * scale[1] + v->cam.cv;
            pu[2 * m] = u[2 * i] * scale[0] + v->cam.cu;
            pu[2 * m + 1] = u[2 * i + 1] * scale[1] + v->cam.cv;
            ++m;
        }
    }
    if (!hovering(s, M, px, pu, m)) {
        return HF_VISUAL_NOT_ROTATION;
    }
    /* Eq. 8 / 15: the content's rotation alpha, then through the mounting: dpsi = -alpha / w */
    *delta = -hf_trig_atan2(M[3] - M[1], M[0] + M[4]) / v->axis_z;
    return *delta - *delta == 0.0f ? HF_VISUAL_OK : HF_VISUAL_NOT_ROTATION;
}

static void save_windows(HfVisual *v, const uint8_t *img, int stride)
{
    int i, y;
    for (i = 0; i < v->n_patches; ++i) {
        for (y = 0; v->kept[i] && y < v->win[i][3]; ++y) {
            memcpy(v->ref_pixels + v->win_offset[i] + (size_t)y * (size_t)v->win[i][2],
                   img + (size_t)(v->win[i][1] + y) * (size_t)stride + (size_t)v->win[i][0], (size_t)v->win[i][2]);
        }
    }
}

HfVisualStatus hf_visual_process(HfVisual *v, const uint8_t *frame, int width, int height, int stride,
                                 float fallback_yaw)
{
    float prev_pt[HF_VISUAL_MAX_PATCHES][2], d[HF_VISUAL_MAX_PATCHES][2], delta = 0.0f;
    int st, i;
    if (v == NULL || frame == NULL || v->patch == 0 || width != v->cam.width || height != v->cam.height ||
        stride < width) {
        return HF_VISUAL_ERR_ARG;
    }
    v->n_used = v->n_inliers = 0;
    st = hf_visual_frame_gate(frame, width, height, stride, v->settings.dark_mean, v->settings.saturated_mean, v->settings.min_std);
    if (st != HF_VISUAL_OK) {  /* a bad frame gives no measurement and keeps the reference */
        return record(v, st, delta);
    }
    first_pass(v, frame, stride);
    if (!v->have_ref) {
        save_windows(v, frame, stride);
        if (v->settings.cache_spectra) {
            keep_current_spectra(v);
        }
        v->have_ref = 1;
        for (i = 0; i < v->n_patches; ++i) {
            v->peaks[i].d[0] = v->peaks[i].d[1] = v->peaks[i].peak = v->peaks[i].ratio = 0.0f;
        }
        return record(v, HF_VISUAL_FIRST_FRAME, delta);
    }
    correspondences(v, frame, stride, prev_pt, d);
    st = register_frame(v, prev_pt, d, &delta);
    save_windows(v, frame, stride);  /* this frame is the next reference, whatever the outcome */
    if (v->settings.cache_spectra) {
        keep_current_spectra(v);
    }
    if (st == HF_VISUAL_OK) {
        const float y = delta - v->yaw_lo, t = v->yaw + y;  /* compensated sum */
        v->yaw_lo = (t - v->yaw) - y;
        v->yaw = t;
    } else if (fallback_yaw - fallback_yaw == 0.0f) {  /* chain broken: re-anchor */
        v->yaw = fallback_yaw;
        v->yaw_lo = 0.0f;
    }
    return record(v, st, delta);
}

HfStatus hf_visual_get_yaw(const HfVisual *v, float *yaw)
{
    if (v == NULL || yaw == NULL) {
        return HF_ERR_ARG;
    }
    *yaw = v->yaw - v->yaw_lo;
    return HF_OK;
}

HfStatus hf_visual_get_delta(const HfVisual *v, float *delta)
{
    if (v == NULL || delta == NULL) {
        return HF_ERR_ARG;
    }
    *delta = v->delta;
    return HF_OK;
}

HfStatus hf_visual_get_sigma(const HfVisual *v, float *sigma)
{
    if (v == NULL || sigma == NULL) {
        return HF_ERR_ARG;
    }
    *sigma = NAN;
    return HF_OK;
}

HfStatus hf_visual_get_status(const HfVisual *v, int *status)
{
    if (v == NULL || status == NULL) {
        return HF_ERR_ARG;
    }
    *status = v->status;
    return HF_OK;
}

size_t hf_visual_sizeof(void) { return sizeof(HfVisual); }

HfStatus hf_visual_get_counts(const HfVisual *v, int *n_used, int *n_inliers, float *peaks, float *ratios)
{
    int i;
    if (v == NULL) {
        return HF_ERR_ARG;
    }
    if (n_used != NULL) {
        *n_used = v->n_used;
    }
    if (n_inliers != NULL) {
        *n_inliers = v->n_inliers;
    }
    for (i = 0; i < v->n_patches; ++i) {
        if (peaks != NULL) {
            peaks[i] = v->peaks[i].peak;
        }
        if (ratios != NULL) {
            ratios[i] = v->peaks[i].ratio;
        }
    }
    return HF_OK;
}

HfStatus hf_visual_get_status_count(const HfVisual *v, int status, uint32_t *count)
{
    if (v == NULL || count == NULL || status < 0 || status >= HF_VISUAL_N_STATUS) {
        return HF_ERR_ARG;
    }
    *count = v->counts[status];
    return HF_OK;
}
