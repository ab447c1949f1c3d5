/* Real 2-D FFT (see hf_fft.h). Derivation of the real-row packing: docs/visual_yaw.md, "The FFT". */
#include "hf_fft.h"

#include <stddef.h>
#include <string.h>

#include "hf_trig.h"

/* The row butterflies' fast paths, with the portable C's bits: M4F assembly (hf_fft_m4.h) or a host's
 * vectors (hf_fft_vec.h); HF_FFT_PORTABLE keeps the C alone. */
#if defined(__ARM_ARCH_7EM__) && defined(__ARM_FP) && (__ARM_FP & 4) && defined(__thumb2__) && \
    !defined(HF_FFT_PORTABLE)
#define HF_FFT_ASM 1
#include "simd/hf_fft_m4.h"
#elif !defined(HF_FFT_PORTABLE) && defined(__GNUC__)
#define HF_FFT_VEC 1
#include "simd/hf_fft_vec.h"
#endif

unsigned hf_fft_sizeof(void) { return (unsigned)sizeof(HfFft); }

/* The leading bins of half-spectrum row ky kept at 16 bits: kx^2 + ky^2 <= (0.29 n)^2, ky signed. */
static int fine_bins(int n, int ky)
{
    const int ks = ky < n / 2 ? ky : ky - n, h = n / 2 + 1, r2 = (841 * n * n) / 10000 - ks * ks;
    int kx = 0;
    while (kx < h && kx * kx <= r2) {
        ++kx;
    }
    return kx;
}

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
        hf_trig_sincos(-6.28318531f * (float)k / (float)f->n, &s, &c);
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
    for (k = 0; k < f->n; ++k) {
        f->fine[k] = (uint8_t)fine_bins(f->n, f->rev[k]);
    }
    f->phasor_bytes = hf_fft_phasor_bytes(log2n);
    return 0;
}

int hf_fft_phasor_bytes(int log2n)
{
    const int n = 1 << log2n, h = n / 2 + 1;
    int ky, bytes = 0;
    for (ky = 0; ky < n; ++ky) {
        bytes += 2 * fine_bins(n, ky) + 2 * h;
    }
    return bytes;
}

/* One radix-2 butterfly (unit twiddle) across two rows of w elements. */
static void rows2(HfFftComplex *a, HfFftComplex *b, int w)
{
    int k;
#ifdef HF_FFT_ASM
    if (w > 0) {
        rows2_asm(a, b, w);
        return;
    }
#endif
    k = 0;
#ifdef HF_FFT_VEC
    for (; k + HF_VEC_N <= w; k += HF_VEC_N) {
        const HfV2c x = v_load(a + k), y = v_load(b + k);
        v_store(a + k, x + y);
        v_store(b + k, x - y);
    }
#endif
    for (; k < w; ++k) {
        const float ar = a[k].re, ai = a[k].im;
        a[k].re = ar + b[k].re; a[k].im = ai + b[k].im;
        b[k].re = ar - b[k].re; b[k].im = ai - b[k].im;
    }
}

/* One radix-4 butterfly across four rows of w elements (twiddles w1 on p1, w2 on p2, w3 on p3). With
 * bit-reversed input, p0, p1, p2, p3 hold the sub-transforms of the residues 0, 2, 1, 3. */
static void rows4(HfFftComplex *p0, HfFftComplex *p1, HfFftComplex *p2, HfFftComplex *p3, int w, HfFftComplex w1, HfFftComplex w2,
                  HfFftComplex w3)
{
#ifdef HF_FFT_ASM
    if (w > 0) {
        rows4_asm(p0, p1, p2, p3, w, w1, w2, w3);
        return;
    }
#endif
    int k = 0;
#ifdef HF_FFT_VEC
    {
        const HfV2w v1 = v_twiddle(w1), v2 = v_twiddle(w2), v3 = v_twiddle(w3);
        for (; k + HF_VEC_N <= w; k += HF_VEC_N) {
            v_dit4_store(p0, p1, p2, p3, k, v_load(p0 + k), v_mul(v_load(p1 + k), v1), v_mul(v_load(p2 + k), v2),
                         v_mul(v_load(p3 + k), v3));
        }
    }
#endif
    for (; k < w; ++k) {
        const float t1r = p1[k].re * w1.re - p1[k].im * w1.im, t1i = p1[k].re * w1.im + p1[k].im * w1.re;
        const float t2r = p2[k].re * w2.re - p2[k].im * w2.im, t2i = p2[k].re * w2.im + p2[k].im * w2.re;
        const float t3r = p3[k].re * w3.re - p3[k].im * w3.im, t3i = p3[k].re * w3.im + p3[k].im * w3.re;
        const float ar = p0[k].re + t1r, ai = p0[k].im + t1i, br = p0[k].re - t1r, bi = p0[k].im - t1i;
        const float cr = t2r + t3r, ci = t2i + t3i, dr = t2i - t3i, di = t3r - t2r;  /* d = -i (t2 - t3) */
        p0[k].re = ar + cr; p0[k].im = ai + ci;
        p1[k].re = br + dr; p1[k].im = bi + di;
        p2[k].re = ar - cr; p2[k].im = ai - ci;
        p3[k].re = br - dr; p3[k].im = bi - di;
    }
}

/* rows4 with unit twiddles (the first butterfly of every stage): no multiplications, same sums. */
static void rows4_unit(HfFftComplex *p0, HfFftComplex *p1, HfFftComplex *p2, HfFftComplex *p3, int w)
{
#ifdef HF_FFT_ASM
    if (w > 0) {
        rows4_unit_asm(p0, p1, p2, p3, w);
        return;
    }
#endif
    int k = 0;
#ifdef HF_FFT_VEC
    for (; k + HF_VEC_N <= w; k += HF_VEC_N) {
        v_dit4_store(p0, p1, p2, p3, k, v_load(p0 + k), v_load(p1 + k), v_load(p2 + k), v_load(p3 + k));
    }
#endif
    for (; k < w; ++k) {
        const float ar = p0[k].re + p1[k].re, ai = p0[k].im + p1[k].im, br = p0[k].re - p1[k].re;
        const float bi = p0[k].im - p1[k].im, cr = p2[k].re + p3[k].re, ci = p2[k].im + p3[k].im;
        const float dr = p2[k].im - p3[k].im, di = p3[k].re - p2[k].re;
        p0[k].re = ar + cr; p0[k].im = ai + ci;
        p1[k].re = br + dr; p1[k].im = bi + di;
        p2[k].re = ar - cr; p2[k].im = ai - ci;
        p3[k].re = br - dr; p3[k].im = bi - di;
    }
}

/* w forward complex FFTs of length L = n >> shift at once, in place: x holds L rows of w elements, the
 * rows in bit-reversed order (the callers write them so: no permutation pass), and each transform runs
 * down a column. Decimation in time: a radix-2 stage first when log2 L is odd (skipped when the caller
 * already did it: done2), then radix-4 stages; W_{4 len}^k = tw[k n / (4 len)]. The inner loop runs along a
 * contiguous row with the twiddles in registers. The inverse is this on swapped re/im
 * (swap(FFT(swap(x))) = L IFFT(x)): one code path. */
static void vfft(const HfFft *f, HfFftComplex *x, int shift, int w, int done2)
{
    const int L = f->n >> shift;
    int i, j, len = 1;
    if ((f->log2n - shift) & 1) {
        for (i = 0; i < L && !done2; i += 2) {
            rows2(x + (size_t)i * (size_t)w, x + (size_t)(i + 1) * (size_t)w, w);
        }
        len = 2;
    }
    for (; len < L; len *= 4) {
        const int step = f->n / (4 * len);
        for (i = 0; i < L; i += 4 * len) {
            HfFftComplex *p = x + (size_t)i * (size_t)w;
            rows4_unit(p, p + len * w, p + 2 * len * w, p + 3 * len * w, w);
        }
        for (j = 1; j < len; ++j) {
            const HfFftComplex w1 = f->tw[2 * j * step], w2 = f->tw[j * step], w3 = f->tw[3 * j * step];
            for (i = j; i < L; i += 4 * len) {
                HfFftComplex *p = x + (size_t)i * (size_t)w;
                rows4(p, p + len * w, p + 2 * len * w, p + 3 * len * w, w, w1, w2, w3);
            }
        }
    }
}

/* The radix-4 decimation-in-frequency butterfly, the transpose of rows4: sums first, then the twiddles on the
 * outputs; residues 0, 2, 1, 3 of the output go to p0, p1, p2, p3 (so the output comes out bit-reversed). */
static void rows4_dif(HfFftComplex *p0, HfFftComplex *p1, HfFftComplex *p2, HfFftComplex *p3, int w, HfFftComplex w1, HfFftComplex w2,
                      HfFftComplex w3)
{
#ifdef HF_FFT_ASM
    if (w > 0) {
        rows4_dif_asm(p0, p1, p2, p3, w, w1, w2, w3);
        return;
    }
#endif
    int k = 0;
#ifdef HF_FFT_VEC
    {
        const HfV2w v1 = v_twiddle(w1), v2 = v_twiddle(w2), v3 = v_twiddle(w3);
        for (; k + HF_VEC_N <= w; k += HF_VEC_N) {
            const HfV2c x0 = v_load(p0 + k), x1 = v_load(p1 + k), x2 = v_load(p2 + k), x3 = v_load(p3 + k);
            const HfV2c A = x0 + x2, B = x0 - x2, C = x1 + x3, D = v_minus_i_diff(x1, x3);
            v_store(p0 + k, A + C);
            v_store(p1 + k, v_mul(A - C, v1));
            v_store(p2 + k, v_mul(B + D, v2));
            v_store(p3 + k, v_mul(B - D, v3));
        }
    }
#endif
    for (; k < w; ++k) {
        const float ar = p0[k].re + p2[k].re, ai = p0[k].im + p2[k].im, br = p0[k].re - p2[k].re;
        const float bi = p0[k].im - p2[k].im, cr = p1[k].re + p3[k].re, ci = p1[k].im + p3[k].im;
        const float dr = p1[k].im - p3[k].im, di = p3[k].re - p1[k].re;  /* d = -i (p1 - p3) */
        const float er = ar - cr, ei = ai - ci, fr = br + dr, fi = bi + di, gr = br - dr, gi = bi - di;
        p0[k].re = ar + cr; p0[k].im = ai + ci;
        p1[k].re = er * w1.re - ei * w1.im; p1[k].im = er * w1.im + ei * w1.re;
        p2[k].re = fr * w2.re - fi * w2.im; p2[k].im = fr * w2.im + fi * w2.re;
        p3[k].re = gr * w3.re - gi * w3.im; p3[k].im = gr * w3.im + gi * w3.re;
    }
}

/* rows4_dif with unit twiddles. */
static void rows4_dif_unit(HfFftComplex *p0, HfFftComplex *p1, HfFftComplex *p2, HfFftComplex *p3, int w)
{
#ifdef HF_FFT_ASM
    if (w > 0) {
        rows4_dif_unit_asm(p0, p1, p2, p3, w);
        return;
    }
#endif
    int k = 0;
#ifdef HF_FFT_VEC
    for (; k + HF_VEC_N <= w; k += HF_VEC_N) {
        const HfV2c x0 = v_load(p0 + k), x1 = v_load(p1 + k), x2 = v_load(p2 + k), x3 = v_load(p3 + k);
        const HfV2c A = x0 + x2, B = x0 - x2, C = x1 + x3, D = v_minus_i_diff(x1, x3);
        v_store(p0 + k, A + C);
        v_store(p1 + k, A - C);
        v_store(p2 + k, B + D);
        v_store(p3 + k, B - D);
    }
#endif
    for (; k < w; ++k) {
        const float ar = p0[k].re + p2[k].re, ai = p0[k].im + p2[k].im, br = p0[k].re - p2[k].re;
        const float bi = p0[k].im - p2[k].im, cr = p1[k].re + p3[k].re, ci = p1[k].im + p3[k].im;
        const float dr = p1[k].im - p3[k].im, di = p3[k].re - p1[k].re;
        p0[k].re = ar + cr; p0[k].im = ai + ci;
        p1[k].re = ar - cr; p1[k].im = ai - ci;
        p2[k].re = br + dr; p2[k].im = bi + di;
        p3[k].re = br - dr; p3[k].im = bi - di;
    }
}

/* vfft's transpose: the rows of x in natural order in, the transforms' bins in bit-reversed row order out
 * (radix-4 stages of quarter span len = L/4, L/16, ..., then a radix-2 stage when log2 L is odd). */
static void vfft_dif(const HfFft *f, HfFftComplex *x, int shift, int w)
{
    const int L = f->n >> shift;
    int i, j, len;
    for (len = L / 4; len >= 1; len /= 4) {
        const int step = f->n / (4 * len);
        for (i = 0; i < L; i += 4 * len) {
            HfFftComplex *p = x + (size_t)i * (size_t)w;
            rows4_dif_unit(p, p + len * w, p + 2 * len * w, p + 3 * len * w, w);
        }
        for (j = 1; j < len; ++j) {
            const HfFftComplex w1 = f->tw[2 * j * step], w2 = f->tw[j * step], w3 = f->tw[3 * j * step];
            for (i = 0; i < L; i += 4 * len) {
                HfFftComplex *p = x + (size_t)(i + j) * (size_t)w;
                rows4_dif(p, p + len * w, p + 2 * len * w, p + 3 * len * w, w, w1, w2, w3);
            }
        }
    }
    if ((f->log2n - shift) & 1) {  /* the last stage is radix 2 */
        for (i = 0; i < L; i += 2) {
            rows2(x + (size_t)i * (size_t)w, x + (size_t)(i + 1) * (size_t)w, w);
        }
    }
}

void hf_fft_rfft2_pack(const HfFft *f, const float *in, HfFftComplex *packed)
{
    const int n = f->n, m = n / 2;
    int r, k;
    for (r = 0; r < n; ++r) {
        for (k = 0; k < m; ++k) {
            HfFftComplex *z = packed + (size_t)(f->rev[k] >> 1) * (size_t)n + (size_t)r;
            z->re = in[r * n + 2 * k];
            z->im = in[r * n + 2 * k + 1];
        }
    }
}

/* rfft2_rows' split of the pair (k, m - k) for n rows, doubled (the visual yaw's spectra: no halving, which
 * changes no bit of a value but its exponent): Z[k], Z[m - k] from za, zb (contiguous), 2 X[k] to ok and
 * 2 X[m - k] to om (strided by h bins). */
static void split_pair(const HfFftComplex *za, const HfFftComplex *zb, HfFftComplex *ok, HfFftComplex *om, int n, int h,
                       HfFftComplex w)
{
#ifdef HF_FFT_ASM
    const int step = h * (int)sizeof(HfFftComplex);
    __asm__ volatile(
        "1:\n\t"
        "vldmia %[za]!, {s0-s1}\n\t"
        "vldmia %[zb]!, {s2-s3}\n\t"
        "vadd.f32 s4, s0, s2\n\t"
        "vsub.f32 s5, s1, s3\n\t"
        "vadd.f32 s6, s1, s3\n\t"
        "vsub.f32 s7, s2, s0\n\t"
        "vmul.f32 s0, s6, %[wr]\n\t"
        "vmls.f32 s0, s7, %[wi]\n\t"
        "vmul.f32 s1, s6, %[wi]\n\t"
        "vmla.f32 s1, s7, %[wr]\n\t"
        "vadd.f32 s8, s4, s0\n\t"
        "vadd.f32 s9, s5, s1\n\t"
        "vsub.f32 s10, s4, s0\n\t"
        "vsub.f32 s11, s1, s5\n\t"
        "vstmia %[ok], {s8-s9}\n\t"
        "vstmia %[om], {s10-s11}\n\t"
        "add %[ok], %[ok], %[step]\n\t"
        "add %[om], %[om], %[step]\n\t"
        "subs %[n], %[n], #1\n\t"
        "bne 1b\n\t"
        : [za] "+r"(za), [zb] "+r"(zb), [ok] "+r"(ok), [om] "+r"(om), [n] "+r"(n)
        : [wr] "t"(w.re), [wi] "t"(w.im), [step] "r"(step)
        : HF_CLOBBERS);
#else
    int r = 0;
#ifdef HF_FFT_VEC
    {  /* lane by lane the C below: E = (er, ei), O = (orr, oi), T = O w */
        const HfV2w tw = v_twiddle(w);
        for (; r + HF_VEC_N <= n; r += HF_VEC_N, ok += HF_VEC_N * h, om += HF_VEC_N * h) {
            const HfV2c a = v_load(za + r), b = v_load(zb + r), s = a + b;
            const HfV2c e = v_re_im(s, a - b), t = v_mul(v_im_re(s, b - a), tw);
            v_store_strided(ok, h, e + t);
            v_store_strided(om, h, v_re_im(e - t, t - e));
        }
    }
#endif
    for (; r < n; ++r, ok += h, om += h) {
        const HfFftComplex a = za[r], b = zb[r];
        const float er = a.re + b.re, ei = a.im - b.im, orr = a.im + b.im, oi = b.re - a.re;
        const float tr = orr * w.re - oi * w.im, ti = orr * w.im + oi * w.re;
        ok->re = er + tr; ok->im = ei + ti;
        om->re = er - tr; om->im = ti - ei;
    }
#endif
}

/* inverse_rows' pair (k, m - k) for n rows: X[k], X[m - k] from sa, sb (strided by h bins, re and im swapped),
 * Z[k] to za and Z[m - k] to zb (contiguous, swapped). */
static void merge_pair(const HfFftComplex *sa, const HfFftComplex *sb, HfFftComplex *za, HfFftComplex *zb, int n, int h,
                       HfFftComplex w)
{
#ifdef HF_FFT_ASM
    const int step = h * (int)sizeof(HfFftComplex);
    __asm__ volatile(
        "1:\n\t"
        "vldmia %[sa], {s0-s1}\n\t"
        "vldmia %[sb], {s2-s3}\n\t"
        "vadd.f32 s4, s1, s3\n\t"
        "vsub.f32 s5, s0, s2\n\t"
        "vsub.f32 s6, s1, s3\n\t"
        "vadd.f32 s7, s0, s2\n\t"
        "vmul.f32 s8, s6, %[wr]\n\t"
        "vmla.f32 s8, s7, %[wi]\n\t"
        "vmul.f32 s9, s7, %[wr]\n\t"
        "vmls.f32 s9, s6, %[wi]\n\t"
        "vadd.f32 s10, s5, s8\n\t"
        "vsub.f32 s11, s4, s9\n\t"
        "vsub.f32 s12, s8, s5\n\t"
        "vadd.f32 s13, s4, s9\n\t"
        "vstmia %[za]!, {s10-s11}\n\t"
        "vstmia %[zb]!, {s12-s13}\n\t"
        "add %[sa], %[sa], %[step]\n\t"
        "add %[sb], %[sb], %[step]\n\t"
        "subs %[n], %[n], #1\n\t"
        "bne 1b\n\t"
        : [sa] "+r"(sa), [sb] "+r"(sb), [za] "+r"(za), [zb] "+r"(zb), [n] "+r"(n)
        : [wr] "t"(w.re), [wi] "t"(w.im), [step] "r"(step)
        : HF_CLOBBERS);
#else
    int r;
    for (r = 0; r < n; ++r, sa += h, sb += h) {
        const float ar = sa->im, ai = sa->re, br = sb->im, bi = sb->re;
        const float er = ar + br, ei = ai - bi, dr = ar - br, di = ai + bi;
        const float orr = dr * w.re + di * w.im, oi = di * w.re - dr * w.im;
        za[r].re = ei + orr; za[r].im = er - oi;
        zb[r].re = orr - ei; zb[r].im = er + oi;
    }
#endif
}

/* Every row's z = x[even] + i x[odd] transformed (Z, n/2 points), then X[k] = (Z[k] + conj Z[m-k]) / 2
 * - i/2 W_n^k (Z[k] - conj Z[m-k]) = E + W^k O, and X[m-k] = conj(E - W^k O) from the same E and O; each
 * row's spectrum into its bit-reversed row for the columns. */
static void rfft2_rows(HfFft *f, HfFftComplex *packed, HfFftComplex *out, int done2, int brev)
{
    const int n = f->n, m = n / 2, h = m + 1;
    const float half = brev ? 1.0f : 0.5f, dc = brev ? 2.0f : 1.0f;  /* brev: 2 X (exact scalings) */
    int r, k;
    vfft(f, packed, 1, n, done2);
    for (r = 0; r < n; ++r) {
        const HfFftComplex z = packed[r];
        HfFftComplex *o = out + (size_t)(brev ? r : f->rev[r]) * (size_t)h;
        o[0].re = dc * (z.re + z.im); o[0].im = 0.0f;
        o[m].re = dc * (z.re - z.im); o[m].im = 0.0f;
    }
    for (k = 1; 2 * k <= m; ++k) {
        const HfFftComplex *za = packed + (size_t)k * (size_t)n, *zb = packed + (size_t)(m - k) * (size_t)n;
        const HfFftComplex w = f->tw[k];
        if (brev && 2 * k < m) {  /* rows in order: the pair's kernel */
            split_pair(za, zb, out + k, out + (m - k), n, h, w);
            continue;
        }
        for (r = 0; r < n; ++r) {
            const HfFftComplex a = za[r], b = zb[r];
            const float er = half * (a.re + b.re), ei = half * (a.im - b.im);   /* (Z[k] + conj Z[m-k]) / 2 */
            const float orr = half * (a.im + b.im), oi = -half * (a.re - b.re); /* -i (Z[k] - conj Z[m-k]) / 2 */
            const float tr = orr * w.re - oi * w.im, ti = orr * w.im + oi * w.re;
            HfFftComplex *o = out + (size_t)(brev ? r : f->rev[r]) * (size_t)h;
            o[k].re = er + tr;
            o[k].im = ei + ti;
            if (2 * k < m) {
                o[m - k].re = er - tr;
                o[m - k].im = ti - ei;
            }
        }
    }
    if (brev) {
        vfft_dif(f, out, 0, h);  /* the columns, out in bit-reversed row order */
    } else {
        vfft(f, out, 0, h, 0);   /* the columns */
    }
}

void hf_fft_rfft2_packed(HfFft *f, HfFftComplex *packed, HfFftComplex *out) { rfft2_rows(f, packed, out, 0, 0); }

void hf_fft_rfft2_packed_r2(HfFft *f, HfFftComplex *packed, HfFftComplex *out) { rfft2_rows(f, packed, out, 1, 0); }

void hf_fft_rfft2_packed_brev(HfFft *f, HfFftComplex *packed, HfFftComplex *out, int done2)
{
    rfft2_rows(f, packed, out, done2, 1);
}

int hf_fft_rows_r2(const HfFft *f) { return (f->log2n - 1) & 1; }

void hf_fft_rfft2(HfFft *f, const float *in, HfFftComplex *out, HfFftComplex *scratch)
{
    hf_fft_rfft2_pack(f, in, scratch);
    hf_fft_rfft2_packed(f, scratch, out);
}

/* Each row's n/2 + 1 bins S (re and im swapped, as the columns leave them) -> Z[k] = E[k] + i O[k],
 * E = X[k] + conj X[m-k], O = W_n^{-k} (X[k] - conj X[m-k]), and Z[m-k] = conj E + i conj O from the same E
 * and O; stored swapped and bit-reversed in packed. The imaginary parts of X[0] and X[m] are ignored (as numpy
 * does). */
static void inverse_rows(const HfFft *f, HfFftComplex *spec, HfFftComplex *packed)
{
    const int n = f->n, m = n / 2, h = m + 1;
    int r, k;
    for (r = 0; r < n; ++r) {
        HfFftComplex *S = spec + (size_t)r * (size_t)h;
        S[0].re = 0.0f;
        S[m].re = 0.0f;
    }
    for (k = 0; 2 * k <= m; ++k) {
        const HfFftComplex w = f->tw[k];  /* O = conj(w) (dr + i di) */
        HfFftComplex *za = packed + (size_t)(f->rev[k] >> 1) * (size_t)n;
        HfFftComplex *zb = packed + (size_t)(f->rev[m - k] >> 1) * (size_t)n;
        if (k > 0 && 2 * k < m) {
            merge_pair(spec + k, spec + (m - k), za, zb, n, h, w);
            continue;
        }
        for (r = 0; r < n; ++r) {
            const HfFftComplex *S = spec + (size_t)r * (size_t)h;
            const float ar = S[k].im, ai = S[k].re, br = S[m - k].im, bi = S[m - k].re;
            const float er = ar + br, ei = ai - bi, dr = ar - br, di = ai + bi;
            const float orr = dr * w.re + di * w.im, oi = di * w.re - dr * w.im;
            za[r].im = er - oi;
            za[r].re = ei + orr;
            if (k > 0 && 2 * k < m) {
                zb[r].im = er + oi;
                zb[r].re = orr - ei;
            }
        }
    }
}

float *hf_fft_irfft2_spread(HfFft *f, HfFftComplex *prepared, HfFftComplex *scratch)
{
    vfft(f, prepared, 0, f->n / 2 + 1, 0);  /* the columns */
    inverse_rows(f, prepared, scratch);
    vfft(f, scratch, 1, f->n, 0);           /* every row's z, swapped */
    return (float *)(void *)scratch;
}

float *hf_fft_irfft2_prepared(HfFft *f, HfFftComplex *prepared, HfFftComplex *scratch)
{
    const int n = f->n, m = n / 2;
    float *x = (float *)(void *)prepared;
    int r, k;
    vfft(f, prepared, 0, m + 1, 0);      /* the columns */
    inverse_rows(f, prepared, scratch);
    vfft(f, scratch, 1, n, 0);           /* every row's z, swapped */
    for (r = 0; r < n; ++r) {         /* x = (Re z, Im z), row-major over the spent spectrum */
        for (k = 0; k < m; ++k) {
            x[r * n + 2 * k] = scratch[(size_t)k * (size_t)n + (size_t)r].im;
            x[r * n + 2 * k + 1] = scratch[(size_t)k * (size_t)n + (size_t)r].re;
        }
    }
    return x;
}

void hf_fft_irfft2_unscaled(HfFft *f, HfFftComplex *spec, float *out)
{
    const int n = f->n, h = n / 2 + 1;
    int r, k;
    for (r = 0; r < n; ++r) {  /* prepare: rows to their bit-reversed places, re and im swapped */
        const int s = f->rev[r];
        HfFftComplex *a = spec + r * h, *b = spec + s * h;
        if (s < r) {
            continue;
        }
        for (k = 0; k < h; ++k) {
            const HfFftComplex ta = a[k], tb = b[k];
            b[k].re = ta.im; b[k].im = ta.re;
            a[k].re = tb.im; a[k].im = tb.re;
        }
    }
    memcpy(out, hf_fft_irfft2_prepared(f, spec, (HfFftComplex *)(void *)out), (size_t)(n * n) * sizeof(float));
}

void hf_fft_irfft2(HfFft *f, HfFftComplex *spec, float *out)
{
    const float scale = 1.0f / (float)(f->n * f->n);  /* a power of two: exact */
    int k;
    hf_fft_irfft2_unscaled(f, spec, out);
    for (k = 0; k < f->n * f->n; ++k) {
        out[k] *= scale;
    }
}
