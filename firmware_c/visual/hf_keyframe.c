/* hoverfuse visual yaw, improved mode (see hf_keyframe.h; the steps are pyref/vision/keyframe.py's). */
#include "hf_keyframe.h"

#include <math.h>
#include <string.h>

#include "hf_texture.h"
#include "hf_trig.h"
#include "hf_warp.h"

#define JACOBIAN_STEP 8.0f  /* px: the finite difference of the local affine map (pyref's h) */
#define PI_F 3.14159265f
#define PENDING_SWITCH 1  /* HfKeyframe.pending: a switch's key, the flow carried over */
#define PENDING_REKEY 2   /* a re-key after failures or out of view */

const HfKeyframeSettings hf_keyframe_default_settings = {
    6, 9, 7, 3, 1.0f, 0.25f, 2.0f, 0.1f, 0.1f, 10, 0.3f, 0.03f, 2e-4f, 0.003f, 4.0f, 0.1f, 1.0f / 6.0f,
    8.0f, 247.0f, 2.0f, 1, HF_KEYFRAME_MAX_WINDOWS, 0.0f, 0,
};

static int finite(float x) { return x - x == 0.0f; }

HfStatus hf_keyframe_settings_check(const HfKeyframeSettings *s)
{
    if (s == NULL || s->log2_patch < HF_FFT_MIN_LOG2 || s->log2_patch > HF_FFT_MAX_LOG2 || s->n_windows < 2 ||
        s->n_windows > HF_KEYFRAME_MAX_WINDOWS || s->min_inliers < 2 || s->min_inliers > s->n_windows ||
        s->min_in_view < 1 || s->max_failures < 1 || !(s->threshold_px > 0.0f) ||
        !(s->min_peak >= 0.0f && s->min_peak < 1.0f) || !(s->min_peak_ratio >= 1.0f) ||
        !(s->max_scale_change > 0.0f && s->max_scale_change < 0.5f) || !(s->max_innovation > 0.0f) ||
        !(s->second_pass_px >= 0.0f) || !(s->sigma_floor_px >= 0.0f) || !(s->sigma_model >= 0.0f) ||
        !(s->sigma_rekey >= 0.0f) || !(s->min_score >= 0.0f) || !(s->rel_score >= 0.0f) || !finite(s->lowpass) ||
        !(s->dark_mean >= 0.0f && s->dark_mean < s->saturated_mean && s->saturated_mean <= 255.0f) ||
        !(s->min_std >= 0.0f) || !finite(s->sigma_model) || !finite(s->sigma_rekey) || !finite(s->min_score) ||
        !finite(s->rel_score) || (s->cache_spectra != 0 && s->cache_spectra != 1) || s->second_pass_windows < 1 ||
        !(s->readout_frames >= 0.0f && s->readout_frames <= 1.0f) || (s->defer_key != 0 && s->defer_key != 1)) {
        return HF_ERR_ARG;
    }
    return HF_OK;
}

size_t hf_keyframe_buffer_bytes(const HfKeyframeSettings *s, const HfCamera *cam)
{
    size_t P, bins, key, candidates;
    if (hf_keyframe_settings_check(s) != HF_OK || hf_camera_check(cam) != HF_OK) {
        return 0;
    }
    P = (size_t)1 << s->log2_patch;
    if (P + P / 2 > (size_t)(cam->width < cam->height ? cam->width : cam->height)) {
        return 0;  /* no window with its P/4 margins fits */
    }
    /* hf_texture_select's candidates (corners P/4 + i P/2 <= size - 5P/4) must fit its fixed table, and be
     * enough to make a key (fewer than min_inliers could never key: every frame would be weak peaks) */
    candidates = (((size_t)cam->width - 3u * P / 2u) / (P / 2u) + 1u) *
                 (((size_t)cam->height - 3u * P / 2u) / (P / 2u) + 1u);
    if (candidates > (size_t)HF_TEXTURE_MAX_CANDIDATES || candidates < (size_t)s->min_inliers) {
        return 0;
    }
    bins = (size_t)HF_FFT_HALF_BINS(P);
    /* the key windows as whitened spectra, or as pixels (then their spectra are recomputed every pass) */
    key = s->cache_spectra ? bins * sizeof(HfFftComplex) : P * P;
    /* work: the frame window (its pixels, then its spectrum, then the product), a scratch; and without the
     * cache the key window's recomputed spectrum */
    return (size_t)s->n_windows * key + (s->cache_spectra ? 1u : 2u) * bins * sizeof(HfFftComplex) +
           P * P * sizeof(float) + 8u;
}

HfVisualStatus hf_keyframe_setup(HfKeyframe *k, const HfKeyframeSettings *s, const HfCamera *cam, void *buffer,
                                 size_t bytes, float initial_yaw)
{
    HfKeyframe t;
    size_t need, bins;
    uint8_t *base;
    if (s == NULL) {
        s = &hf_keyframe_default_settings;
    }
    need = hf_keyframe_buffer_bytes(s, cam);
    if (k == NULL || buffer == NULL || need == 0 || bytes < need || !finite(initial_yaw)) {
        return HF_VISUAL_ERR_ARG;
    }
    memset(&t, 0, sizeof t);
    if (hf_fft_setup(&t.fft, s->log2_patch) != 0) {
        return HF_VISUAL_ERR_ARG;
    }
    t.settings = *s;
    t.cam = *cam;
    t.patch = 1 << s->log2_patch;
    t.f = 0.5f * (cam->fu + cam->fv);
    hf_phasecorr_hann(t.patch, t.hann);
    hf_phasecorr_weight(t.patch, s->lowpass, t.weight);
    t.yaw = t.last_yaw = initial_yaw;
    t.delta = t.sigma = NAN;
    t.status = -1;
    base = (uint8_t *)buffer + ((8u - ((uintptr_t)buffer & 7u)) & 7u);
    bins = (size_t)HF_FFT_HALF_BINS(t.patch);
    t.work_cur = (HfFftComplex *)(void *)base;
    t.work_ref = s->cache_spectra ? NULL : t.work_cur + bins;  /* the cached spectrum is read in place */
    t.work_scratch = (float *)(void *)(t.work_cur + (s->cache_spectra ? 1u : 2u) * bins);
    t.spectra = (HfFftComplex *)(void *)(t.work_scratch + (size_t)t.patch * (size_t)t.patch);  /* cache_spectra */
    t.key_pixels = (uint8_t *)(void *)t.spectra;                                         /* or not */
    *k = t;
    return HF_VISUAL_OK;
}

void hf_keyframe_reset(HfKeyframe *k, float yaw)
{
    if (k != NULL) {
        k->have_key = 0;
        k->pending = 0;
        if (finite(yaw)) {
            k->yaw = yaw;
        }
    }
}

/* (a + pi) mod 2 pi - pi, Python's modulo (result in [-pi, pi)), without libm. */
static float wrap(float a)
{
    const float two_pi = 2.0f * PI_F;
    float r;
    if (!finite(a)) {
        return a;
    }
    r = a + PI_F;
    r -= two_pi * (float)(long)(r / two_pi);
    if (r < 0.0f) {
        r += two_pi;
    }
    return r - PI_F;
}

/* Pixel -> levelled floor point through the camera's undistortion and M = T R_BS. */
static void level_pixel(const HfKeyframe *k, const float M[9], float u, float v, float p[2])
{
    float x, y;
    hf_camera_normalize(&k->cam, u, v, &x, &y);
    (void)hf_level_point(M, x, y, p);
}

/* Levelled floor point -> pixel in the view with M (NaN behind the camera or above its horizon). */
static void pixel_of(const HfKeyframe *k, const float M[9], const float p[2], float px[2])
{
    float xn[2];
    if (!hf_level_unlevel_point(M, p, xn) || !finite(xn[0]) || !finite(xn[1])) {
        px[0] = px[1] = NAN;
        return;
    }
    hf_camera_distort(&k->cam, xn[0], xn[1], &px[0], &px[1]);
}

/* On a Cortex-M4F float_features' loops are written out in assembly, with the C's float operations in the C's
 * order (the same bits as the host's C; tests/c/visual/test_keyframe_c.py's QEMU run compares them). */
#if defined(__ARM_ARCH_7EM__) && defined(__ARM_FP) && defined(__thumb2__) && !defined(HF_FFT_PORTABLE) && \
    defined(__OPTIMIZE__)
#define HF_KEYFRAME_ASM 1
#endif

/* The sum of the patch, row by row, each row's values in order (n a multiple of 4). */
static float patch_total(const float *patch, int n)
{
    float total = 0.0f;
    int y;
    for (y = 0; y < n; ++y) {
        const float *p = patch + (size_t)y * (size_t)n;
        float row = 0.0f;
#ifdef HF_KEYFRAME_ASM
        int c = n / 4;
        __asm__ volatile(
            "1:\n\t"
            "vldmia %[p]!, {s0-s3}\n\t"
            "vadd.f32 %[row], %[row], s0\n\t"
            "vadd.f32 %[row], %[row], s1\n\t"
            "vadd.f32 %[row], %[row], s2\n\t"
            "vadd.f32 %[row], %[row], s3\n\t"
            "subs %[c], %[c], #1\n\t"
            "bne 1b\n\t"
            : [p] "+r"(p), [row] "+t"(row), [c] "+r"(c)
            :
            : "s0", "s1", "s2", "s3", "memory", "cc");
#else
        int x;
        for (x = 0; x < n; ++x) {
            row += p[x];
        }
#endif
        total += row;
    }
    return total;
}

/* Columns x, x + 1 mean-removed and windowed into packed row z (hf_fft_rfft2_packed's layout). */
static void pack_pair(const float *p, const float *hann, int n, float mean, float h0, float h1, HfFftComplex *z)
{
#ifdef HF_KEYFRAME_ASM
    const int stride = n * (int)sizeof(float);
    int y = n;
    __asm__ volatile(
        "1:\n\t"
        "vldmia %[hy]!, {s4}\n\t"
        "vldmia %[p], {s0-s1}\n\t"
        "vsub.f32 s0, s0, %[mean]\n\t"
        "vsub.f32 s1, s1, %[mean]\n\t"
        "vmul.f32 s2, s4, %[h0]\n\t"
        "vmul.f32 s3, s4, %[h1]\n\t"
        "vmul.f32 s0, s0, s2\n\t"
        "vmul.f32 s1, s1, s3\n\t"
        "vstmia %[z]!, {s0-s1}\n\t"
        "add %[p], %[p], %[stride]\n\t"
        "subs %[y], %[y], #1\n\t"
        "bne 1b\n\t"
        : [p] "+r"(p), [hy] "+r"(hann), [z] "+r"(z), [y] "+r"(y)
        : [stride] "r"(stride), [mean] "t"(mean), [h0] "t"(h0), [h1] "t"(h1)
        : "s0", "s1", "s2", "s3", "s4", "memory", "cc");
#else
    int y;
    for (y = 0; y < n; ++y, p += n) {
        z[y].re = (p[0] - mean) * (hann[y] * h0);
        z[y].im = (p[1] - mean) * (hann[y] * h1);
    }
#endif
}

/* |F| of every bin into mag; returns their sum, in order (bins a multiple of 4). */
static float magnitudes(const HfFftComplex *F, int bins, float *mag)
{
    float msum = 0.0f;
#ifdef HF_KEYFRAME_ASM
    int c = bins / 4;
    __asm__ volatile(
        "1:\n\t"
        "vldmia %[F]!, {s0-s7}\n\t"
        "vmul.f32 s8, s0, s0\n\t"
        "vmla.f32 s8, s1, s1\n\t"
        "vsqrt.f32 s8, s8\n\t"
        "vadd.f32 %[ms], %[ms], s8\n\t"
        "vmul.f32 s9, s2, s2\n\t"
        "vmla.f32 s9, s3, s3\n\t"
        "vsqrt.f32 s9, s9\n\t"
        "vadd.f32 %[ms], %[ms], s9\n\t"
        "vmul.f32 s10, s4, s4\n\t"
        "vmla.f32 s10, s5, s5\n\t"
        "vsqrt.f32 s10, s10\n\t"
        "vadd.f32 %[ms], %[ms], s10\n\t"
        "vmul.f32 s11, s6, s6\n\t"
        "vmla.f32 s11, s7, s7\n\t"
        "vsqrt.f32 s11, s11\n\t"
        "vadd.f32 %[ms], %[ms], s11\n\t"
        "vstmia %[mag]!, {s8-s11}\n\t"
        "subs %[c], %[c], #1\n\t"
        "bne 1b\n\t"
        : [F] "+r"(F), [mag] "+r"(mag), [ms] "+t"(msum), [c] "+r"(c)
        :
        : "s0", "s1", "s2", "s3", "s4", "s5", "s6", "s7", "s8", "s9", "s10", "s11", "memory", "cc");
#else
    int x;
    for (x = 0; x < bins; ++x) {
        mag[x] = sqrtf(F[x].re * F[x].re + F[x].im * F[x].im);
        msum += mag[x];
    }
#endif
    return msum;
}

/* One spectrum row whitened: o[x] *= (1 / (mag[x] + add)) (gy w[x]). */
static void whiten_row(HfFftComplex *o, const float *mag, const float *w, int h, float gy, float add)
{
#ifdef HF_KEYFRAME_ASM
    const float one = 1.0f;
    __asm__ volatile(
        "1:\n\t"
        "vldmia %[mag]!, {s0}\n\t"
        "vldmia %[w]!, {s1}\n\t"
        "vadd.f32 s0, s0, %[add]\n\t"
        "vdiv.f32 s0, %[one], s0\n\t"
        "vmul.f32 s1, %[gy], s1\n\t"
        "vmul.f32 s0, s0, s1\n\t"
        "vldmia %[o], {s2-s3}\n\t"
        "vmul.f32 s2, s2, s0\n\t"
        "vmul.f32 s3, s3, s0\n\t"
        "vstmia %[o]!, {s2-s3}\n\t"
        "subs %[h], %[h], #1\n\t"
        "bne 1b\n\t"
        : [o] "+r"(o), [mag] "+r"(mag), [w] "+r"(w), [h] "+r"(h)
        : [add] "t"(add), [one] "t"(one), [gy] "t"(gy)
        : "s0", "s1", "s2", "s3", "memory", "cc");
#else
    int x;
    for (x = 0; x < h; ++x) {
        const float sc = (1.0f / (mag[x] + add)) * (gy * w[x]);
        o[x].re *= sc;
        o[x].im *= sc;
    }
#endif
}

/* Whitened half spectrum of a float P x P patch, as hf_phasecorr_features does for 8-bit patches: mean removed,
 * Hann-windowed, rfft2, F / (|F| + 1e-6 mean|F| + 1e-30) * sqrt(w) / P (pyref's _spectra). The patch may lie
 * over out (it is read whole before the transform writes out); the scratch holds the packed rows, then |F|.
 * The row sums first: a pairwise-like order keeps the mean close to numpy's. */
static void float_features(HfKeyframe *k, const float *patch, HfFftComplex *out)
{
    const int n = k->patch, h = n / 2 + 1, bins = n * h;
    HfFftComplex *packed = (HfFftComplex *)(void *)k->work_scratch;
    float *mag = k->work_scratch, mean, add;
    int x, y;
    mean = patch_total(patch, n) / (float)(n * n);
    for (x = 0; x < n; x += 2) {  /* windowed, straight into hf_fft_rfft2_packed's layout (hf_fft_rfft2_pack's, fused) */
        pack_pair(patch + x, k->hann, n, mean, k->hann[x], k->hann[x + 1],
                  packed + (size_t)(k->fft.rev[x / 2] >> 1) * (size_t)n);
    }
    hf_fft_rfft2_packed(&k->fft, packed, out);
    add = 1e-6f * (magnitudes(out, bins, mag) / (float)bins) + 1e-30f;  /* |F| in the spent scratch */
    for (y = 0; y < n; ++y) {
        whiten_row(out + y * h, mag + y * h, k->weight, h, k->weight[y] * (1.0f / (float)n), add);
    }
}

static void copy_window(uint8_t *dst, const uint8_t *img, int stride, int P)
{
    int y;
    for (y = 0; y < P; ++y) {
        memcpy(dst + (size_t)y * (size_t)P, img + (size_t)y * (size_t)stride, (size_t)P);
    }
}

/* A levelled point p seen at image row `row`, moved to the frame's time (its middle row's) along the flow:
 * p - delta V(p), delta = (row / H - 1/2) readout_frames (pyref's _unroll); p itself with a global shutter. */
static void unroll(const HfKeyframe *k, float row, float p[2])
{
    float delta, v0, v1;
    if (k->settings.readout_frames == 0.0f) {
        return;
    }
    delta = (row / (float)k->cam.height - 0.5f) * k->settings.readout_frames;
    v0 = k->flow_w * -p[1] + k->flow_c[0];
    v1 = k->flow_w * p[0] + k->flow_c[1];
    p[0] -= delta * v0;
    p[1] -= delta * v1;
}

/* A new key on this frame (pyref's _make_key); 0 (nothing changed) if fewer than min_inliers windows have
 * texture. carry_flow: the image motion measured up to it stays (a switch); else it is forgotten (a first key,
 * or a re-key after failures, when it is not known). */
static int make_key(HfKeyframe *k, const uint8_t *img, int stride, const float M[9], float yaw, float filter_yaw,
                    float var, int carry_flow)
{
    const int P = k->patch;
    const float half = 0.5f * (float)(P - 1);
    const size_t bins = (size_t)HF_FFT_HALF_BINS(P);
    int origins[HF_KEYFRAME_MAX_WINDOWS][2], n, i;
    n = hf_texture_select(img, k->cam.width, k->cam.height, stride, P, k->settings.n_windows, k->settings.min_score,
                          k->settings.rel_score, origins);
    if (n < k->settings.min_inliers || n > k->settings.n_windows) {
        return 0;
    }
    if (!carry_flow) {
        k->flow_w = k->flow_c[0] = k->flow_c[1] = 0.0f;
    }
    for (i = 0; i < n; ++i) {
        const float cx = (float)origins[i][0] + half, cy = (float)origins[i][1] + half;
        k->origin[i][0] = origins[i][0];
        k->origin[i][1] = origins[i][1];
        const uint8_t *win = img + (size_t)origins[i][1] * (size_t)stride + (size_t)origins[i][0];
        if (k->settings.cache_spectra) {
            hf_phasecorr_features(&k->fft, win, stride, k->hann, k->weight, k->work_scratch,
                                  k->spectra + (size_t)i * bins);
        } else {
            copy_window(k->key_pixels + (size_t)i * (size_t)P * (size_t)P, win, stride, P);
        }
        level_pixel(k, M, cx, cy, k->p[i][0]);
        level_pixel(k, M, cx + JACOBIAN_STEP, cy, k->p[i][1]);
        level_pixel(k, M, cx, cy + JACOBIAN_STEP, k->p[i][2]);
        k->p_fit[i][0] = k->p[i][0][0];
        k->p_fit[i][1] = k->p[i][0][1];
        unroll(k, cy, k->p_fit[i]);
    }
    k->have_key = 1;
    k->n_key = n;
    k->key_yaw = yaw;
    k->key_filter_yaw = filter_yaw;
    k->key_var = var;
    k->have_last = 0;
    k->vel_beta = k->vel_t[0] = k->vel_t[1] = 0.0f;
    k->gap = k->failures = 0;
    k->n_keys += 1u;
    return 1;
}

/* The predicted key -> frame similarity (pyref's _predict). */
static HfLevelSimilarity predict(const HfKeyframe *k, float filter_yaw)
{
    const float g = (float)(k->gap + 1);
    HfLevelSimilarity sim = {1.0f, 0.0f, {0.0f, 0.0f}};
    if (k->have_last) {
        sim.s = k->last.s;
        sim.beta = k->last.beta + k->vel_beta * g;
        sim.t[0] = k->last.t[0] + k->vel_t[0] * g;
        sim.t[1] = k->last.t[1] + k->vel_t[1] * g;
    }
    if (finite(filter_yaw) && finite(k->key_filter_yaw)) {
        sim.beta = -wrap(filter_yaw - k->key_filter_yaw);
    }
    return sim;
}

/* A key window's predicted frame centre m and local Jacobian J (J[r][c] = d pixel_r / d key_c). */
typedef struct {
    float m[2], J[2][2];
} WindowMap;

static void maps(const HfKeyframe *k, const HfLevelSimilarity *sim, const float M[9], WindowMap *w)
{
    int i, a;
    for (i = 0; i < k->n_key; ++i) {
        float q[3][2], px[3][2];
        for (a = 0; a < 3; ++a) {
            hf_level_similarity_apply(sim, k->p[i][a], q[a]);
            pixel_of(k, M, q[a], px[a]);
        }
        for (a = 0; a < 2; ++a) {
            w[i].m[a] = px[0][a];
            w[i].J[a][0] = (px[1][a] - px[0][a]) / JACOBIAN_STEP;
            w[i].J[a][1] = (px[2][a] - px[0][a]) / JACOBIAN_STEP;
        }
    }
}

/* Does window i's re-sampled footprint (plus the cubic kernel) lie inside the frame? */
static int in_view(const HfKeyframe *k, const WindowMap *w)
{
    const float half = 0.5f * (float)k->patch, W = (float)k->cam.width, H = (float)k->cam.height;
    int c;
    for (c = 0; c < 4; ++c) {
        const float ox = (c & 1) ? half : -half, oy = (c & 2) ? half : -half;
        const float x = w->m[0] + (w->J[0][0] * ox + w->J[0][1] * oy);
        const float y = w->m[1] + (w->J[1][0] * ox + w->J[1][1] * oy);
        if (!(x >= 2.0f && x <= W - 3.0f && y >= 2.0f && y <= H - 3.0f)) {
            return 0;  /* also NaN */
        }
    }
    return 1;
}

static int count_in_view(const HfKeyframe *k, const HfLevelSimilarity *sim, const float M[9])
{
    WindowMap w[HF_KEYFRAME_MAX_WINDOWS];
    int i, n = 0;
    maps(k, sim, M, w);
    for (i = 0; i < k->n_key; ++i) {
        n += in_view(k, &w[i]);
    }
    return n;
}

typedef struct {
    int status, n_used, have_fit, correlated;
    HfLevelRigidFit fit;
    float moved;
    HfPhasecorrPeak peaks[HF_KEYFRAME_MAX_WINDOWS];
} Pass;

/* Re-sample window i from the frame under its local map and phase-correlate it against the key: the patch,
 * its spectrum and the product all in work_cur (P^2 floats fit in its bins), the key's spectrum read where it
 * is cached (or recomputed into work_ref from the key's pixels). */
static void correlate_window(HfKeyframe *k, const uint8_t *img, int stride, int i, const WindowMap *w,
                             HfPhasecorrPeak *out)
{
    const float o = -0.5f * (float)(k->patch - 1);  /* window pixel (0, 0) relative to its centre */
    const size_t bins = (size_t)HF_FFT_HALF_BINS(k->patch);
    const HfFftComplex *ref;
    float A[6];
    A[0] = w->J[0][0]; A[1] = w->J[0][1]; A[2] = (w->J[0][0] * o + w->J[0][1] * o) + w->m[0];
    A[3] = w->J[1][0]; A[4] = w->J[1][1]; A[5] = (w->J[1][0] * o + w->J[1][1] * o) + w->m[1];
    (void)hf_warp_cubic(img, k->cam.width, k->cam.height, stride, A, k->patch, (float *)(void *)k->work_cur);
    float_features(k, (const float *)(const void *)k->work_cur, k->work_cur);
    if (k->settings.cache_spectra) {
        ref = k->spectra + (size_t)i * bins;
    } else {  /* the same function on the same pixels: the same bits as the cached spectrum */
        hf_phasecorr_features(&k->fft, k->key_pixels + (size_t)i * (size_t)k->patch * (size_t)k->patch, k->patch,
                              k->hann, k->weight, k->work_scratch, k->work_ref);
        ref = k->work_ref;
    }
    hf_phasecorr_correlate_into(&k->fft, ref, k->work_cur, k->work_cur, k->work_scratch, 1, out);
}

/* The levelled fit of the strong windows' corrected correspondences; the pass's status. */
static int fit_pass(HfKeyframe *k, const float M[9], const WindowMap *w, Pass *ps)
{
    float a[2 * HF_KEYFRAME_MAX_WINDOWS], b[2 * HF_KEYFRAME_MAX_WINDOWS], dmax[HF_KEYFRAME_MAX_WINDOWS];
    int i, n = 0;
    for (i = 0; i < k->n_key; ++i) {
        const HfPhasecorrPeak *pk = &ps->peaks[i];
        float px, py, p[2];
        if (!(pk->peak >= k->settings.min_peak && pk->ratio >= k->settings.min_peak_ratio)) {
            continue;
        }
        px = w[i].m[0] + (w[i].J[0][0] * pk->d[0] + w[i].J[0][1] * pk->d[1]);  /* key(x) = frame(A(x + d)) */
        py = w[i].m[1] + (w[i].J[1][0] * pk->d[0] + w[i].J[1][1] * pk->d[1]);
        level_pixel(k, M, px, py, p);
        unroll(k, py, p);
        if (!finite(p[0]) || !finite(p[1]) || !finite(k->p_fit[i][0]) || !finite(k->p_fit[i][1])) {
            continue;
        }
        a[2 * n] = k->p_fit[i][0];
        a[2 * n + 1] = k->p_fit[i][1];
        b[2 * n] = p[0];
        b[2 * n + 1] = p[1];
        dmax[n] = fabsf(pk->d[0]) > fabsf(pk->d[1]) ? fabsf(pk->d[0]) : fabsf(pk->d[1]);
        ++n;
    }
    if (hf_level_robust_fit(a, b, n, k->settings.threshold_px / k->f, k->settings.min_inliers, k->settings.sigma_floor_px / k->f,
                            &ps->fit) == 0) {
        return HF_VISUAL_TOO_FEW_INLIERS;
    }
    ps->have_fit = 1;
    ps->moved = 0.0f;
    for (i = 0; i < n; ++i) {
        if (ps->fit.inliers[i] && dmax[i] > ps->moved) {
            ps->moved = dmax[i];
        }
    }
    return HF_VISUAL_OK;
}

/* One pass (pyref's _measure) with the key -> frame similarity sim; the windows' maps into w. */
static void measure(HfKeyframe *k, const uint8_t *img, int stride, const HfLevelSimilarity *sim, const float M[9],
                    Pass *ps, WindowMap *w)
{
    uint8_t view[HF_KEYFRAME_MAX_WINDOWS];
    int i, n_view = 0;
    memset(ps, 0, sizeof *ps);
    maps(k, sim, M, w);
    for (i = 0; i < k->n_key; ++i) {
        view[i] = (uint8_t)in_view(k, &w[i]);
        n_view += view[i];
    }
    if (n_view < k->settings.min_inliers) {
        ps->status = HF_VISUAL_OUT_OF_VIEW;
        return;
    }
    ps->correlated = 1;
    for (i = 0; i < k->n_key; ++i) {
        if (view[i]) {
            correlate_window(k, img, stride, i, &w[i], &ps->peaks[i]);
            ps->n_used += ps->peaks[i].peak >= k->settings.min_peak && ps->peaks[i].ratio >= k->settings.min_peak_ratio;
        }
    }
    ps->status = ps->n_used < k->settings.min_inliers ? HF_VISUAL_WEAK_PEAKS : fit_pass(k, M, w, ps);
}

static int strong(const HfKeyframe *k, const HfPhasecorrPeak *pk)
{
    return pk->peak >= k->settings.min_peak && pk->ratio >= k->settings.min_peak_ratio;
}

static float shift(const HfPhasecorrPeak *pk) { return fabsf(pk->d[0]) > fabsf(pk->d[1]) ? fabsf(pk->d[0]) : fabsf(pk->d[1]); }

/* The windows a partial second pass re-samples (pyref's _chosen): of the strong first-pass windows whose
 * shift exceeded second_pass_px, the second_pass_windows largest (ties: the lower index). */
static void choose(const HfKeyframe *k, const Pass *first, uint8_t chosen[HF_KEYFRAME_MAX_WINDOWS])
{
    int i, n;
    memset(chosen, 0, HF_KEYFRAME_MAX_WINDOWS);
    for (n = 0; n < k->settings.second_pass_windows; ++n) {
        int best = -1;
        for (i = 0; i < k->n_key; ++i) {
            const HfPhasecorrPeak *pk = &first->peaks[i];
            if (chosen[i] || !strong(k, pk) || !(shift(pk) > k->settings.second_pass_px)) {
                continue;
            }
            if (best < 0 || shift(pk) > shift(&first->peaks[best])) {
                best = i;
            }
        }
        if (best < 0) {
            return;
        }
        chosen[best] = 1;
    }
}

/* The second pass with the first pass's fit sim, re-sampling only the chosen windows (those still in view
 * under sim); every other window keeps its first-pass map and peak (pyref's _measure with prev). */
static void measure_again(HfKeyframe *k, const uint8_t *img, int stride, const HfLevelSimilarity *sim,
                          const float M[9], const Pass *first, const WindowMap *w1, Pass *ps)
{
    WindowMap w[HF_KEYFRAME_MAX_WINDOWS];
    uint8_t chosen[HF_KEYFRAME_MAX_WINDOWS];
    int i;
    choose(k, first, chosen);
    *ps = *first;
    ps->have_fit = 0;
    ps->n_used = 0;
    maps(k, sim, M, w);
    for (i = 0; i < k->n_key; ++i) {
        if (chosen[i] && in_view(k, &w[i])) {
            correlate_window(k, img, stride, i, &w[i], &ps->peaks[i]);
        } else {
            w[i] = w1[i];
        }
        ps->n_used += strong(k, &ps->peaks[i]);
    }
    ps->status = ps->n_used < k->settings.min_inliers ? HF_VISUAL_WEAK_PEAKS : fit_pass(k, M, w, ps);
}

static HfVisualStatus record(HfKeyframe *k, int status, const Pass *ps)
{
    int i;
    k->status = status;
    k->n_used = ps != NULL ? ps->n_used : 0;
    k->n_peaks = ps != NULL && ps->correlated ? k->n_key : 0;
    for (i = 0; i < k->n_peaks; ++i) {
        k->peaks[i] = ps->peaks[i];
    }
    if (status != HF_VISUAL_OK) {
        k->n_inliers = k->switched = 0;
        k->delta = k->sigma = NAN;
    }
    k->counts[status] += 1u;
    return (HfVisualStatus)status;
}

/* The yaw bridged from from_yaw (a key's, or a switching frame's): by the filter's yaw change since, else the
 * fallback (NaN: none), else hold (pyref's _bridged). */
static float bridged(float from_yaw, float from_filter_yaw, float filter_yaw, float fallback_yaw, float hold)
{
    if (finite(filter_yaw) && finite(from_filter_yaw)) {
        return from_yaw + wrap(filter_yaw - from_filter_yaw);  /* bridged by the gyro */
    }
    return finite(fallback_yaw) ? fallback_yaw : hold;
}

/* defer_key: the key to make on the next frame, its yaw bridged from yaw (pyref's PendingKey). */
static void defer(HfKeyframe *k, int kind, float yaw, float filter_yaw, float hold_yaw, float var)
{
    k->pending = kind;
    k->pend_yaw = yaw;
    k->pend_filter_yaw = filter_yaw;
    k->pend_hold_yaw = hold_yaw;
    k->pend_var = var;
}

/* The deferred key, made on this frame without measuring it (pyref's _make_pending): the yaw bridged by the
 * filter's yaw change, else a re-key's fallback, else held; with nothing to key on the old key stays. */
static HfVisualStatus make_pending(HfKeyframe *k, const uint8_t *img, int stride, const float M[9], float filter_yaw,
                                   float fallback_yaw)
{
    const int is_switch = k->pending == PENDING_SWITCH;
    k->pending = 0;
    k->yaw = bridged(k->pend_yaw, k->pend_filter_yaw, filter_yaw, is_switch ? NAN : fallback_yaw, k->pend_hold_yaw);
    if (make_key(k, img, stride, M, k->yaw, filter_yaw, k->pend_var, is_switch)) {
        k->last_yaw = k->yaw;  /* a first frame's: delta counts from the key (pyref's VisualYaw) */
        return record(k, HF_VISUAL_FIRST_FRAME, NULL);
    }
    k->gap += 1;
    return record(k, HF_VISUAL_WEAK_PEAKS, NULL);
}

/* A rejected frame (pyref's _failed): keep the key, or re-key after max_failures or out of view. */
static HfVisualStatus failed(HfKeyframe *k, const uint8_t *img, int stride, const float M[9], float filter_yaw,
                             float fallback_yaw, const Pass *ps)
{
    const float var_rekey = k->key_var + k->settings.sigma_rekey * k->settings.sigma_rekey;
    int rekey;
    k->failures += 1;
    k->gap += 1;
    rekey = ps->status == HF_VISUAL_OUT_OF_VIEW || k->failures >= k->settings.max_failures;
    if (rekey && k->settings.defer_key) {
        defer(k, PENDING_REKEY, k->key_yaw, k->key_filter_yaw, k->yaw, var_rekey);
        return record(k, ps->status, ps);
    }
    if (rekey) {
        k->yaw = bridged(k->key_yaw, k->key_filter_yaw, filter_yaw, fallback_yaw, k->yaw);
    }
    record(k, ps->status, ps);  /* the peaks of the old key's windows, before a new key replaces them */
    if (rekey) {
        (void)make_key(k, img, stride, M, k->yaw, filter_yaw, var_rekey, 0);
    }
    return (HfVisualStatus)ps->status;
}

/* An accepted frame: the yaw, its sigma, the velocity, and a key switch if the key is about to leave. */
static HfVisualStatus accepted(HfKeyframe *k, const uint8_t *img, int stride, const float M[9], float filter_yaw,
                               const Pass *ps)
{
    const HfLevelSimilarity *sim = &ps->fit.sim;
    const float var_fit = ps->fit.sigma_beta * ps->fit.sigma_beta;
    const int by_share = (k->settings.min_in_view * k->n_key + 8) / 9;  /* ceil(min_in_view / 9 * n) */
    const int need0 = k->settings.min_inliers > by_share ? k->settings.min_inliers : by_share;
    const int need = k->settings.min_in_view < need0 ? k->settings.min_in_view : need0;
    const float key_var = k->key_var;
    HfLevelSimilarity nxt;
    k->yaw = k->key_yaw - sim->beta;
    k->sigma = sqrtf(key_var + var_fit + k->settings.sigma_model * k->settings.sigma_model);
    k->delta = k->yaw - k->last_yaw;
    k->last_yaw = k->yaw;
    k->n_inliers = ps->fit.n_inliers;
    if (k->have_last) {
        const float g = (float)(k->gap + 1);
        k->vel_beta = (sim->beta - k->last.beta) / g;
        k->vel_t[0] = (sim->t[0] - k->last.t[0]) / g;
        k->vel_t[1] = (sim->t[1] - k->last.t[1]) / g;
        /* V(x) = w J (x - t) + dt/dn: c = dt/dn - w J t (pyref's _update_flow) */
        k->flow_w = k->vel_beta;
        k->flow_c[0] = k->vel_t[0] + k->vel_beta * sim->t[1];
        k->flow_c[1] = k->vel_t[1] - k->vel_beta * sim->t[0];
    }
    k->last = *sim;
    k->have_last = 1;
    k->gap = k->failures = 0;
    nxt = *sim;
    nxt.beta += k->vel_beta;
    nxt.t[0] += k->vel_t[0];
    nxt.t[1] += k->vel_t[1];
    record(k, HF_VISUAL_OK, ps);  /* the peaks of this frame's windows, before a new key replaces them */
    k->switched = 0;
    if (count_in_view(k, &nxt, M) < need || fabsf(sim->s - 1.0f) > k->settings.max_scale_change) {
        if (k->settings.defer_key) {  /* yaw = key yaw - beta: a frame's yaw change is -vel_beta */
            defer(k, PENDING_SWITCH, k->yaw, filter_yaw, k->yaw - k->vel_beta, key_var + var_fit);
            return HF_VISUAL_OK;
        }
        /* switch now, while this frame still registers well; no texture here: keep the old key */
        k->switched = make_key(k, img, stride, M, k->yaw, filter_yaw, key_var + var_fit, 1);
    }
    return HF_VISUAL_OK;
}

/* M = T R_BS and the filter's heading (NaN without an attitude); -1 for a bad attitude or up vector. */
static int levelling(const HfKeyframe *k, const float *q, const float *up, float M[9], float *filter_yaw)
{
    float R[9], T[9];
    int i;
    *filter_yaw = NAN;
    if (q != NULL) {
        if (hf_level_rotation(q, R) != 0) {
            return -1;
        }
        hf_level_tilt_matrix(R, T, filter_yaw);
    } else if (up != NULL) {
        if (hf_level_tilt_from_up(up, T) != 0) {
            return -1;
        }
    } else {
        for (i = 0; i < 9; ++i) {
            T[i] = (i % 4 == 0) ? 1.0f : 0.0f;
        }
    }
    hf_level_mul(T, k->cam.R_BS, M);
    return 0;
}

HfVisualStatus hf_keyframe_process(HfKeyframe *k, const uint8_t *frame, int width, int height, int stride,
                                   const float *q, const float *up, float fallback_yaw)
{
    float M[9], filter_yaw;
    HfLevelSimilarity pred;
    WindowMap w[HF_KEYFRAME_MAX_WINDOWS], w2[HF_KEYFRAME_MAX_WINDOWS];
    Pass ps, again;
    int st;
    if (k == NULL || frame == NULL || k->patch == 0 || width != k->cam.width || height != k->cam.height ||
        stride < width || levelling(k, q, up, M, &filter_yaw) != 0) {
        return HF_VISUAL_ERR_ARG;
    }
    st = hf_visual_frame_gate(frame, width, height, stride, k->settings.dark_mean, k->settings.saturated_mean, k->settings.min_std);
    if (st != HF_VISUAL_OK) {  /* a bad frame gives no measurement and keeps the key */
        return record(k, st, NULL);
    }
    if (k->pending) {
        return make_pending(k, frame, stride, M, filter_yaw, fallback_yaw);
    }
    if (!k->have_key) {
        const float var = k->n_keys == 0u ? 0.0f : k->settings.sigma_rekey * k->settings.sigma_rekey;
        if (!make_key(k, frame, stride, M, k->yaw, filter_yaw, var, 0)) {
            return record(k, HF_VISUAL_WEAK_PEAKS, NULL);
        }
        k->last_yaw = k->yaw;
        return record(k, HF_VISUAL_FIRST_FRAME, NULL);
    }
    pred = predict(k, filter_yaw);
    measure(k, frame, stride, &pred, M, &ps, w);
    if (ps.have_fit && ps.moved > k->settings.second_pass_px) {  /* poor prediction: measure again */
        if (k->settings.second_pass_windows >= k->n_key) {
            measure(k, frame, stride, &ps.fit.sim, M, &again, w2);
        } else {
            measure_again(k, frame, stride, &ps.fit.sim, M, &ps, w, &again);
        }
        if (again.have_fit) {
            ps = again;
        }
    }
    if (ps.have_fit && (fabsf(ps.fit.sim.s - 1.0f) > 2.0f * k->settings.max_scale_change ||
                        (finite(filter_yaw) && finite(k->key_filter_yaw) &&
                         fabsf(wrap(ps.fit.sim.beta - pred.beta)) > k->settings.max_innovation))) {
        ps.have_fit = 0;
        ps.status = HF_VISUAL_NOT_ROTATION;
    }
    if (!ps.have_fit) {
        return failed(k, frame, stride, M, filter_yaw, fallback_yaw, &ps);
    }
    return accepted(k, frame, stride, M, filter_yaw, &ps);
}

HfStatus hf_keyframe_get_yaw(const HfKeyframe *k, float *yaw)
{
    if (k == NULL || yaw == NULL) {
        return HF_ERR_ARG;
    }
    *yaw = k->yaw;
    return HF_OK;
}

HfStatus hf_keyframe_get_delta(const HfKeyframe *k, float *delta)
{
    if (k == NULL || delta == NULL) {
        return HF_ERR_ARG;
    }
    *delta = k->delta;
    return HF_OK;
}

HfStatus hf_keyframe_get_sigma(const HfKeyframe *k, float *sigma)
{
    if (k == NULL || sigma == NULL) {
        return HF_ERR_ARG;
    }
    *sigma = k->sigma;
    return HF_OK;
}

HfStatus hf_keyframe_get_status(const HfKeyframe *k, int *status)
{
    if (k == NULL || status == NULL) {
        return HF_ERR_ARG;
    }
    *status = k->status;
    return HF_OK;
}

HfStatus hf_keyframe_get_switched(const HfKeyframe *k, int *switched)
{
    if (k == NULL || switched == NULL) {
        return HF_ERR_ARG;
    }
    *switched = k->switched;
    return HF_OK;
}

HfStatus hf_keyframe_get_n_keys(const HfKeyframe *k, uint32_t *n_keys)
{
    if (k == NULL || n_keys == NULL) {
        return HF_ERR_ARG;
    }
    *n_keys = k->n_keys;
    return HF_OK;
}

size_t hf_keyframe_sizeof(void) { return sizeof(HfKeyframe); }

HfStatus hf_keyframe_get_counts(const HfKeyframe *k, int *n_used, int *n_inliers, float *peaks, float *ratios,
                                int *n_entries)
{
    int i;
    if (k == NULL) {
        return HF_ERR_ARG;
    }
    if (n_used != NULL) {
        *n_used = k->n_used;
    }
    if (n_inliers != NULL) {
        *n_inliers = k->n_inliers;
    }
    for (i = 0; i < k->n_peaks; ++i) {
        if (peaks != NULL) {
            peaks[i] = k->peaks[i].peak;
        }
        if (ratios != NULL) {
            ratios[i] = k->peaks[i].ratio;
        }
    }
    if (n_entries != NULL) {
        *n_entries = k->n_peaks;
    }
    return HF_OK;
}

HfStatus hf_keyframe_get_status_count(const HfKeyframe *k, int status, uint32_t *count)
{
    if (k == NULL || count == NULL || status < 0 || status >= HF_KEYFRAME_N_STATUS) {
        return HF_ERR_ARG;
    }
    *count = k->counts[status];
    return HF_OK;
}
