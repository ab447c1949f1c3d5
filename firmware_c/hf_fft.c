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

/* n/2 + 1 bins, stored with re and im swapped, -> row of n reals times n/2 (unnormalized):
 * Z[k] = E[k] + i O[k] with E = X[k] + conj X[m-k], O = W_n^{-k} (X[k] - conj X[m-k]); z = IFFT_{n/2}(Z);
 * x = (Re z, Im z). The imaginary parts of X[0] and X[m] are ignored (as numpy does). */
static void real_row_inverse(HfFft *f, HfComplex *S, float *x)
{
    const int m = f->n / 2;
    HfComplex *z = f->line;
    int k;
    S[0].re = 0.0f;
    S[m].re = 0.0f;
    for (k = 0; k < m; ++k) {
        const float ar = S[k].im, ai = S[k].re, br = S[m - k].im, bi = S[m - k].re;
        const float er = ar + br, ei = ai - bi;
        const float dr = ar - br, di = ai + bi;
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

/* One radix-4 butterfly across four rows of h bins (twiddles w1 on p1, w2 on p2, w3 on p3; see cfft). */
static void rows4(HfComplex *p0, HfComplex *p1, HfComplex *p2, HfComplex *p3, int h, HfComplex w1, HfComplex w2,
                  HfComplex w3)
{
    int k;
    for (k = 0; k < h; ++k) {
        const float t1r = p1[k].re * w1.re - p1[k].im * w1.im, t1i = p1[k].re * w1.im + p1[k].im * w1.re;
        const float t2r = p2[k].re * w2.re - p2[k].im * w2.im, t2i = p2[k].re * w2.im + p2[k].im * w2.re;
        const float t3r = p3[k].re * w3.re - p3[k].im * w3.im, t3i = p3[k].re * w3.im + p3[k].im * w3.re;
        const float ar = p0[k].re + t1r, ai = p0[k].im + t1i, br = p0[k].re - t1r, bi = p0[k].im - t1i;
        const float cr = t2r + t3r, ci = t2i + t3i, dr = t2i - t3i, di = t3r - t2r;
        p0[k].re = ar + cr; p0[k].im = ai + ci;
        p1[k].re = br + dr; p1[k].im = bi + di;
        p2[k].re = ar - cr; p2[k].im = ai - ci;
        p3[k].re = br - dr; p3[k].im = bi - di;
    }
}

/* The column transforms of n rows of h bins, rows in bit-reversed order, in place: cfft's stages with each
 * element a whole row, so the inner loop runs along contiguous bins with the twiddles in registers. */
static void columns(const HfFft *f, HfComplex *x, int h)
{
    static const HfComplex one = {1.0f, 0.0f};
    const int n = f->n;
    int i, j, k, len = 1;
    if (f->log2n & 1) {
        for (i = 0; i < n; i += 2) {
            HfComplex *a = x + (size_t)i * (size_t)h, *b = a + h;
            for (k = 0; k < h; ++k) {
                const float ar = a[k].re, ai = a[k].im;
                a[k].re = ar + b[k].re; a[k].im = ai + b[k].im;
                b[k].re = ar - b[k].re; b[k].im = ai - b[k].im;
            }
        }
        len = 2;
    }
    for (; len < n; len *= 4) {
        const int step = n / (4 * len);
        for (j = 0; j < len; ++j) {
            const HfComplex w1 = j ? f->tw[2 * j * step] : one, w2 = j ? f->tw[j * step] : one;
            const HfComplex w3 = j ? f->tw[3 * j * step] : one;
            for (i = j; i < n; i += 4 * len) {
                HfComplex *p = x + (size_t)i * (size_t)h;
                rows4(p, p + len * h, p + 2 * len * h, p + 3 * len * h, h, w1, w2, w3);
            }
        }
    }
}

void hf_rfft2(HfFft *f, const float *in, HfComplex *out)
{
    const int n = f->n, h = n / 2 + 1;
    int r;
    for (r = 0; r < n; ++r) {  /* each row's spectrum lands in its bit-reversed row, ready for the columns */
        real_row(f, in + r * n, out + f->rev[r] * h);
    }
    columns(f, out, h);
}

void hf_irfft2_prepared(HfFft *f, HfComplex *prepared, float *out)
{
    const int n = f->n, h = n / 2 + 1;
    int r;
    columns(f, prepared, h);
    for (r = 0; r < n; ++r) {
        real_row_inverse(f, prepared + r * h, out + r * n);
    }
}

void hf_irfft2_unscaled(HfFft *f, HfComplex *spec, float *out)
{
    const int n = f->n, h = n / 2 + 1;
    int r, k;
    for (r = 0; r < n; ++r) {  /* prepare: rows to their bit-reversed places, re and im swapped */
        const int s = f->rev[r];
        HfComplex *a = spec + r * h, *b = spec + s * h;
        if (s < r) {
            continue;
        }
        for (k = 0; k < h; ++k) {
            const HfComplex ta = a[k], tb = b[k];
            b[k].re = ta.im; b[k].im = ta.re;
            a[k].re = tb.im; a[k].im = tb.re;
        }
    }
    hf_irfft2_prepared(f, spec, out);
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
