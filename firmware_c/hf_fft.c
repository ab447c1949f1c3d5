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

/* In-place unnormalized forward complex FFT of length m = n >> shift (m >= 16) on input already in
 * bit-reversed order (the callers gather it so: no permutation pass). Decimation in time: one radix-2
 * stage first when log2 m is odd, then radix-4 stages; W_{4 len}^k = tw[k n / (4 len)]. In a radix-4
 * group p[0], p[len], p[2 len], p[3 len] hold the sub-transforms of the residues 0, 2, 1, 3 (bit-reversed
 * order). The inverse transform is this one on swapped re/im (swap(FFT(swap(x))) = m IFFT(x)), so there
 * is one code path. */
static void cfft(const HfFft *f, HfComplex *x, int shift)
{
    const int m = f->n >> shift;
    int i, j, len;
    if ((f->log2n - shift) & 1) {  /* radix 2, unit twiddles */
        for (i = 0; i < m; i += 2) {
            const float ar = x[i].re, ai = x[i].im, br = x[i + 1].re, bi = x[i + 1].im;
            x[i].re = ar + br; x[i].im = ai + bi;
            x[i + 1].re = ar - br; x[i + 1].im = ai - bi;
        }
        len = 2;
    } else {  /* radix 4 of single points, unit twiddles */
        for (i = 0; i < m; i += 4) {
            HfComplex *p = x + i;
            const float ar = p[0].re + p[1].re, ai = p[0].im + p[1].im, br = p[0].re - p[1].re, bi = p[0].im - p[1].im;
            const float cr = p[2].re + p[3].re, ci = p[2].im + p[3].im, dr = p[2].im - p[3].im, di = p[3].re - p[2].re;
            p[0].re = ar + cr; p[0].im = ai + ci;
            p[1].re = br + dr; p[1].im = bi + di;
            p[2].re = ar - cr; p[2].im = ai - ci;
            p[3].re = br - dr; p[3].im = bi - di;
        }
        len = 4;
    }
    for (; len < m; len *= 4) {
        const int step = f->n / (4 * len);
        for (j = 0; j < len; ++j) {
            const HfComplex w1 = f->tw[2 * j * step], w2 = f->tw[j * step], w3 = f->tw[3 * j * step];
            for (i = j; i < m; i += 4 * len) {
                HfComplex *p = x + i;
                const float t1r = p[len].re * w1.re - p[len].im * w1.im, t1i = p[len].re * w1.im + p[len].im * w1.re;
                const float t2r = p[2 * len].re * w2.re - p[2 * len].im * w2.im;
                const float t2i = p[2 * len].re * w2.im + p[2 * len].im * w2.re;
                const float t3r = p[3 * len].re * w3.re - p[3 * len].im * w3.im;
                const float t3i = p[3 * len].re * w3.im + p[3 * len].im * w3.re;
                const float ar = p[0].re + t1r, ai = p[0].im + t1i, br = p[0].re - t1r, bi = p[0].im - t1i;
                const float cr = t2r + t3r, ci = t2i + t3i, dr = t2i - t3i, di = t3r - t2r; /* d = -i (t2 - t3) */
                p[0].re = ar + cr; p[0].im = ai + ci;
                p[len].re = br + dr; p[len].im = bi + di;
                p[2 * len].re = ar - cr; p[2 * len].im = ai - ci;
                p[3 * len].re = br - dr; p[3 * len].im = bi - di;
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
        z[f->rev[k] >> 1].re = x[2 * k];
        z[f->rev[k] >> 1].im = x[2 * k + 1];
    }
    cfft(f, z, 1);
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
        z[f->rev[k] >> 1].im = er - oi;  /* stored swapped: the inverse as a forward transform */
        z[f->rev[k] >> 1].re = ei + orr;
    }
    cfft(f, z, 1);
    for (k = 0; k < m; ++k) {
        x[2 * k] = z[k].im;
        x[2 * k + 1] = z[k].re;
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
            f->line[f->rev[r]] = out[r * h + k];
        }
        cfft(f, f->line, 0);
        for (r = 0; r < n; ++r) {
            out[r * h + k] = f->line[r];
        }
    }
}

void hf_irfft2_unscaled(HfFft *f, HfComplex *spec, float *out)
{
    const int n = f->n, h = n / 2 + 1;
    int r, k;
    for (k = 0; k < h; ++k) {
        for (r = 0; r < n; ++r) {  /* swapped re/im: the inverse as a forward transform */
            f->line[f->rev[r]].re = spec[r * h + k].im;
            f->line[f->rev[r]].im = spec[r * h + k].re;
        }
        cfft(f, f->line, 0);
        for (r = 0; r < n; ++r) {
            spec[r * h + k].re = f->line[r].im;
            spec[r * h + k].im = f->line[r].re;
        }
    }
    for (r = 0; r < n; ++r) {
        real_row_inverse(f, spec + r * h, out + r * n);
    }
}

void hf_irfft2(HfFft *f, HfComplex *spec, float *out)
{
    const float scale = 1.0f / (float)(f->n * f->n);  /* a power of two: exact */
    int k;
    hf_irfft2_unscaled(f, spec, out);
    for (k = 0; k < f->n * f->n; ++k) {
        out[k] *= scale;
    }
}
