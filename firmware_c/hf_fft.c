/* Real 2-D FFT (see hf_fft.h). Derivation of the real-row packing: docs/visual_yaw.md, "The FFT". */
#include "hf_fft.h"

#include <stddef.h>

#include "hf_trig.h"

unsigned hf_fft_sizeof(void) { return (unsigned)sizeof(HfFft); }

int hf_fft_setup(HfFft *f, int log2n)
{
    int k, b;
    if (f == NULL || log2n < HF_FFT_MIN_LOG2 || log2n > HF_FFT_MAX_LOG2) {
        return -1;
    }
    f->log2n = log2n;
    f->n = 1 << log2n;
    for (k = 0; k < 3 * f->n / 4; ++k) {
        float s, c;
        hf_sincos(-6.28318531f * (float)k / (float)f->n, &s, &c);
        f->tw[k].re = c;
        f->tw[k].im = s;
    }
    for (k = 0; k < f->n; ++k) {
        int r = 0;
        for (b = 0; b < log2n; ++b) {
            r |= ((k >> b) & 1) << (log2n - 1 - b);
        }
        f->rev[k] = (uint8_t)r;
    }
    return 0;
}

/* x *= w, or x *= conj(w) when inverse. */
static HfComplex cmul(HfComplex x, HfComplex w, int inverse)
{
    HfComplex y;
    const float wi = inverse ? -w.im : w.im;
    y.re = x.re * w.re - x.im * wi;
    y.im = x.re * wi + x.im * w.re;
    return y;
}

/* One radix-4 butterfly on p[0], p[q], p[2q], p[3q] (q = len) after the twiddles t1..t3 are applied;
 * p[q] holds the sub-transform of residue 2 and p[2q] that of residue 1 (bit-reversed order). */
static void butterfly4(HfComplex *p, int q, HfComplex t1, HfComplex t2, HfComplex t3, int inverse)
{
    const HfComplex t0 = p[0];
    const float ar = t0.re + t1.re, ai = t0.im + t1.im, br = t0.re - t1.re, bi = t0.im - t1.im;
    const float cr = t2.re + t3.re, ci = t2.im + t3.im;
    /* d = -i (t2 - t3) forward, +i (t2 - t3) inverse */
    const float dr = inverse ? -(t2.im - t3.im) : t2.im - t3.im;
    const float di = inverse ? t2.re - t3.re : -(t2.re - t3.re);
    p[0].re = ar + cr; p[0].im = ai + ci;
    p[q].re = br + dr; p[q].im = bi + di;
    p[2 * q].re = ar - cr; p[2 * q].im = ai - ci;
    p[3 * q].re = br - dr; p[3 * q].im = bi - di;
}

/* In-place unnormalized complex FFT of length m = n >> shift (m >= 16), sign -1 forward, +1 inverse.
 * Decimation in time on bit-reversed input: one radix-2 stage first when log2 m is odd, then radix-4
 * stages. W_{4 len}^k = tw[k n / (4 len)]. */
static void cfft(const HfFft *f, HfComplex *x, int shift, int inverse)
{
    const int m = f->n >> shift, bits = f->log2n - shift;
    int i, j, len = 1;
    for (i = 0; i < m; ++i) {
        j = f->rev[i] >> shift;
        if (j > i) {
            const HfComplex t = x[i];
            x[i] = x[j];
            x[j] = t;
        }
    }
    if (bits & 1) {
        for (i = 0; i < m; i += 2) {
            const HfComplex a = x[i], b = x[i + 1];
            x[i].re = a.re + b.re; x[i].im = a.im + b.im;
            x[i + 1].re = a.re - b.re; x[i + 1].im = a.im - b.im;
        }
        len = 2;
    }
    for (; len < m; len *= 4) {
        const int step = f->n / (4 * len);
        for (i = 0; i < m; i += 4 * len) {
            HfComplex *p = x + i;
            butterfly4(p, len, p[len], p[2 * len], p[3 * len], inverse); /* j = 0: unit twiddles */
            for (j = 1; j < len; ++j) {
                butterfly4(p + j, len, cmul(p[j + len], f->tw[2 * j * step], inverse),
                           cmul(p[j + 2 * len], f->tw[j * step], inverse),
                           cmul(p[j + 3 * len], f->tw[3 * j * step], inverse), inverse);
            }
        }
    }
}

/* Row of n reals -> n/2 + 1 bins: z = x[even] + i x[odd], Z = FFT_{n/2}(z), then
 * X[k] = (Z[k] + conj Z[m-k]) / 2 - i/2 W_n^k (Z[k] - conj Z[m-k]). */
static void real_row(HfFft *f, const float *x, HfComplex *out)
{
    const int m = f->n / 2;
    HfComplex *z = f->line;
    int k;
    for (k = 0; k < m; ++k) {
        z[k].re = x[2 * k];
        z[k].im = x[2 * k + 1];
    }
    cfft(f, z, 1, 0);
    out[0].re = z[0].re + z[0].im;
    out[0].im = 0.0f;
    out[m].re = z[0].re - z[0].im;
    out[m].im = 0.0f;
    for (k = 1; k < m; ++k) {
        const HfComplex a = z[k], b = z[m - k];
        const float er = 0.5f * (a.re + b.re), ei = 0.5f * (a.im - b.im);  /* (Z[k] + conj Z[m-k]) / 2 */
        const float orr = 0.5f * (a.im + b.im), oi = -0.5f * (a.re - b.re); /* -i (Z[k] - conj Z[m-k]) / 2 */
        const HfComplex w = f->tw[k];
        out[k].re = er + (orr * w.re - oi * w.im);
        out[k].im = ei + (orr * w.im + oi * w.re);
    }
}

/* n/2 + 1 bins -> row of n reals times n/2 (unnormalized): Z[k] = E[k] + i O[k] with
 * E = X[k] + conj X[m-k], O = W_n^{-k} (X[k] - conj X[m-k]); z = IFFT_{n/2}(Z); x = (Re z, Im z). */
static void real_row_inverse(HfFft *f, HfComplex *X, float *x)
{
    const int m = f->n / 2;
    HfComplex *z = f->line;
    int k;
    X[0].im = 0.0f;
    X[m].im = 0.0f;
    for (k = 0; k < m; ++k) {
        const HfComplex a = X[k], b = X[m - k];
        const float er = a.re + b.re, ei = a.im - b.im;
        const float dr = a.re - b.re, di = a.im + b.im;
        const HfComplex w = f->tw[k];  /* O = conj(w) (dr + i di) */
        const float orr = dr * w.re + di * w.im, oi = di * w.re - dr * w.im;
        z[k].re = er - oi;
        z[k].im = ei + orr;
    }
    cfft(f, z, 1, 1);
    for (k = 0; k < m; ++k) {
        x[2 * k] = z[k].re;
        x[2 * k + 1] = z[k].im;
    }
}

void hf_rfft2(HfFft *f, const float *in, HfComplex *out)
{
    const int n = f->n, h = n / 2 + 1;
    int r, k;
    for (r = 0; r < n; ++r) {
        real_row(f, in + r * n, out + r * h);
    }
    for (k = 0; k < h; ++k) {  /* columns: gather, transform, scatter */
        for (r = 0; r < n; ++r) {
            f->line[r] = out[r * h + k];
        }
        cfft(f, f->line, 0, 0);
        for (r = 0; r < n; ++r) {
            out[r * h + k] = f->line[r];
        }
    }
}

void hf_irfft2(HfFft *f, HfComplex *spec, float *out)
{
    const int n = f->n, h = n / 2 + 1;
    const float scale = 1.0f / (float)(n * n);
    int r, k;
    for (k = 0; k < h; ++k) {
        for (r = 0; r < n; ++r) {
            f->line[r] = spec[r * h + k];
        }
        cfft(f, f->line, 0, 1);
        for (r = 0; r < n; ++r) {
            spec[r * h + k] = f->line[r];
        }
    }
    for (r = 0; r < n; ++r) {
        float *row = out + r * n;
        real_row_inverse(f, spec + r * h, row);
        for (k = 0; k < n; ++k) {
            row[k] *= scale;
        }
    }
}
