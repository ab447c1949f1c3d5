/* Spectral features and phase correlation (see hf_phasecorr.h). */
#include "hf_phasecorr.h"

#include <math.h>
#include <stddef.h>

#include "hf_trig.h"
#include "hf_vmath.h"

void hf_pc_hann(int n, float *h)
{
    int k;
    for (k = 0; k < n; ++k) {
        float s, c;
        hf_sincos(6.28318531f * (float)k / (float)(n - 1), &s, &c);
        h[k] = 0.5f - 0.5f * c;
    }
}

static float signed_freq(int k, int n) { return (float)(k < n / 2 ? k : k - n) / (float)n; }

void hf_pc_weight(int n, float sigma, float *g)
{
    float mean = 0.0f, scale;
    int k;
    if (!(sigma > 0.0f)) {
        for (k = 0; k < n; ++k) {
            g[k] = 1.0f;
        }
        return;
    }
    for (k = 0; k < n; ++k) {
        const float fk = signed_freq(k, n);
        g[k] = hf_expf(-fk * fk / (4.0f * sigma * sigma));  /* the square root of the 1-D weight */
        mean += g[k] * g[k];
    }
    /* w = w1(fy) w1(fx) / mean(w1)^2, so sqrt(w) = g(fy) g(fx) / mean(w1) */
    scale = 1.0f / sqrtf(mean / (float)n);
    for (k = 0; k < n; ++k) {
        g[k] *= scale;
    }
}

void hf_pc_features(HfFft *f, const uint8_t *img, int stride, const float *hann, const float *g, float *work,
                    HfComplex *out)
{
    const int n = f->n, h = n / 2 + 1, bins = n * h;
    HfComplex *packed = (HfComplex *)(void *)work;
    uint32_t sum = 0;
    float mean, msum = 0.0f, add;
    int x, y, k;
    for (y = 0; y < n; ++y) {
        for (x = 0; x < n; ++x) {
            sum += img[(long)y * stride + x];
        }
    }
    mean = (float)sum / (float)(n * n);  /* exact: sum < 2^24, n * n a power of two */
    for (y = 0; y < n; ++y) {  /* windowed, straight into hf_rfft2_packed's layout */
        for (x = 0; x < n; x += 2) {
            HfComplex *z = packed + (size_t)(f->rev[x / 2] >> 1) * (size_t)n + (size_t)y;
            z->re = ((float)img[(long)y * stride + x] - mean) * (hann[y] * hann[x]);
            z->im = ((float)img[(long)y * stride + x + 1] - mean) * (hann[y] * hann[x + 1]);
        }
    }
    hf_rfft2_packed(f, packed, out);
    for (k = 0; k < bins; ++k) {  /* |F| kept in work (n * n >= bins... for n >= 4) */
        work[k] = sqrtf(out[k].re * out[k].re + out[k].im * out[k].im);
        msum += work[k];
    }
    add = 1e-6f * (msum / (float)bins) + 1e-30f;
    for (y = 0; y < n; ++y) {
        /* 1/n on each spectrum (exact: a power of two) is the 1/n^2 of the correlation's inverse FFT */
        const float gy = g[y] * (1.0f / (float)n);
        for (x = 0; x < h; ++x) {
            const float s = (1.0f / (work[y * h + x] + add)) * (gy * g[x]);
            out[y * h + x].re *= s;
            out[y * h + x].im *= s;
        }
    }
}

/* "gaussian": the parabola through the logarithms of the peak and its two neighbours, clipped to +-1. */
static float log_parabola(float m, float c, float p)
{
    const float lc = hf_logf(c > 1e-12f ? c : 1e-12f);
    const float lm = hf_logf(m > 1e-12f ? m : 1e-12f), lp = hf_logf(p > 1e-12f ? p : 1e-12f);
    const float den = lm - 2.0f * lc + lp;
    float o;
    if (!(den < 0.0f)) {
        return 0.0f;
    }
    o = 0.5f * (lm - lp) / den;
    return o > 1.0f ? 1.0f : (o < -1.0f ? -1.0f : o);
}

static float row_max(const float *r, int from, int to, float best)
{
    int x;
    for (x = from; x < to; ++x) {
        best = r[x] > best ? r[x] : best;
    }
    return best;
}

/* The highest value outside the 5 x 5 block (wrapped) around (iy, ix). */
static float second_peak(const float *r, int n, int iy, int ix)
{
    float best = -INFINITY;
    int y;
    for (y = 0; y < n; ++y) {
        const int dy = y - iy < 0 ? y - iy + n : y - iy;
        const float *row = r + y * n;
        if (dy > 2 && dy < n - 2) {
            best = row_max(row, 0, n, best);
        } else if (ix >= 2 && ix + 2 < n) {  /* the excluded columns do not wrap */
            best = row_max(row + ix + 3, 0, n - ix - 3, row_max(row, 0, ix - 2, best));
        } else {  /* they wrap: the kept columns are one run */
            const int lo = (ix + 3) % n;
            best = row_max(row, lo, lo + n - 5, best);
        }
    }
    return best;
}

/* cur * conj(ref) of rows a and b (a may equal b), written to each other's rows with re and im swapped:
 * hf_irfft2_prepared's layout, built in place over ref. */
static void cross_pair(HfComplex *ra, HfComplex *rb, const HfComplex *ca, const HfComplex *cb, int h)
{
    int k;
    for (k = 0; k < h; ++k) {
        const float xr = ca[k].re * ra[k].re + ca[k].im * ra[k].im, xi = ca[k].im * ra[k].re - ca[k].re * ra[k].im;
        const float yr = cb[k].re * rb[k].re + cb[k].im * rb[k].im, yi = cb[k].im * rb[k].re - cb[k].re * rb[k].im;
        rb[k].re = xi; rb[k].im = xr;
        ra[k].re = yi; ra[k].im = yr;
    }
}

void hf_pc_correlate(HfFft *f, HfComplex *ref, const HfComplex *cur, float *surface, int subpixel, HfPeak *out)
{
    const int n = f->n, h = n / 2 + 1;
    float c, second;
    int k, r, best = 0, iy, ix;
    for (r = 0; r < n; ++r) {
        const int s = f->rev[r];
        if (s >= r) {
            cross_pair(ref + r * h, ref + s * h, cur + r * h, cur + s * h, h);
        }
    }
    surface = hf_irfft2_prepared(f, ref, (HfComplex *)(void *)surface);  /* the result lies over ref */
    for (k = 1; k < n * n; ++k) {  /* the first maximum, as numpy's argmax */
        if (surface[k] > surface[best]) {
            best = k;
        }
    }
    iy = best / n;
    ix = best % n;
    c = surface[best];
    out->peak = c;
    out->d[0] = (float)(ix > n / 2 ? ix - n : ix);
    out->d[1] = (float)(iy > n / 2 ? iy - n : iy);
    if (subpixel) {
        out->d[0] += log_parabola(surface[iy * n + (ix + n - 1) % n], c, surface[iy * n + (ix + 1) % n]);
        out->d[1] += log_parabola(surface[((iy + n - 1) % n) * n + ix], c, surface[((iy + 1) % n) * n + ix]);
    }
    second = second_peak(surface, n, iy, ix);
    out->ratio = second > 0.0f ? c / second : INFINITY;
}
