/* Spectral features and phase correlation (see hf_phasecorr.h). */
#include "hf_phasecorr.h"

#include <math.h>
#include <stddef.h>
#include <string.h>

#include "hf_trig.h"
#include "hf_vmath.h"

/* On a Cortex-M4F the innermost loops are written out in assembly (the M4F instruction budget), with the
 * C's float operations in the C's order, so both builds give the same bits (tests/m4f/test_visual_m4f.py). Not at
 * -O0: its register allocator has too few core registers for the asm's operands (the C's bits instead). */
#if defined(__ARM_ARCH_7EM__) && defined(__ARM_FP) && defined(__thumb2__) && !defined(HF_FFT_PORTABLE) && \
    defined(__OPTIMIZE__)
#define HF_PHASECORR_ASM 1
#include "simd/hf_phasecorr_m4.h"  /* the asm pieces */
#endif
#if !defined(HF_PHASECORR_ASM) && !defined(HF_FFT_PORTABLE) && defined(__GNUC__)
#define HF_PHASECORR_VEC 1
#include "simd/hf_phasecorr_vec.h"  /* a host's vectors (GCC and clang), with AVX2 more of them */
#endif
#if defined(HF_PHASECORR_ASM) && defined(__ARM_FEATURE_UNALIGNED)
#define HF_PHASECORR_ASM_Q8 1  /* the 8-bit product rows' unaligned word loads (PC_Q8_TWO); else their C */
#endif
#if defined(__ARM_FEATURE_SIMD32) && !defined(HF_FFT_PORTABLE)
#include <arm_acle.h>
#define HF_PHASECORR_SIMD32 1
#endif

void hf_phasecorr_hann(int n, float *h)
{
    int k;
    for (k = 0; k < n; ++k) {
        float s, c;
        hf_trig_sincos(6.28318531f * (float)k / (float)(n - 1), &s, &c);
        h[k] = 0.5f - 0.5f * c;
    }
}

static float signed_freq(int k, int n) { return (float)(k < n / 2 ? k : k - n) / (float)n; }

void hf_phasecorr_weight(int n, float sigma, float *g)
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
        g[k] = hf_vmath_expf(-fk * fk / (4.0f * sigma * sigma));  /* the square root of the 1-D weight */
        mean += g[k] * g[k];
    }
    /* w = w1(fy) w1(fx) / mean(w1)^2, so sqrt(w) = g(fy) g(fx) / mean(w1) */
    scale = 1.0f / sqrtf(mean / (float)n);
    for (k = 0; k < n; ++k) {
        g[k] *= scale;
    }
}

/* The sum of the n x n bytes at img, four at a time: on a Cortex-M4F with USADA8 (the sum of a word's four
 * bytes' distances to 0, accumulated), elsewhere in the two 16-bit lanes of a word (a row of n <= 128 bytes
 * adds at most 2 * 32 * 255 < 2^16 to a lane). Exact integers either way. */
static uint32_t patch_sum(const uint8_t *img, int stride, int n)
{
    uint32_t sum = 0;
    int x, y;
    for (y = 0; y < n; ++y) {
        const uint8_t *row = img + (size_t)y * (size_t)stride;
#ifdef HF_PHASECORR_SIMD32
        for (x = 0; x < n; x += 16) {  /* n is a multiple of 32 */
            uint32_t w[4];
            memcpy(w, row + x, sizeof w);
            sum = __usada8(w[0], 0u, sum);
            sum = __usada8(w[1], 0u, sum);
            sum = __usada8(w[2], 0u, sum);
            sum = __usada8(w[3], 0u, sum);
        }
#else
        uint32_t acc = 0;
        for (x = 0; x < n; x += 4) {
            uint32_t w;
            memcpy(&w, row + x, sizeof w);
            acc += (w & 0x00ff00ffu) + ((w >> 8) & 0x00ff00ffu);
        }
        sum += (acc & 0xffffu) + (acc >> 16);
#endif
    }
    return sum;
}

/* The mean-removed, Hann-windowed patch in hf_fft_rfft2_packed's layout, column pair k outer so that each packed
 * row is written in order. */
static void pack_plain(const HfFft *f, const uint8_t *img, int stride, const float *hann, float mean,
                       HfFftComplex *packed)
{
    const int n = f->n;
    int k, y;
    for (k = 0; k < n / 2; ++k) {
        HfFftComplex *a = packed + (size_t)(f->rev[k] >> 1) * (size_t)n;
        const uint8_t *p = img + 2 * k;
        const float h0 = hann[2 * k], h1 = hann[2 * k + 1];
        for (y = 0; y < n; ++y, p += stride) {
            a[y].re = ((float)p[0] - mean) * (hann[y] * h0);
            a[y].im = ((float)p[1] - mean) * (hann[y] * h1);
        }
    }
}


/* The same in hf_fft_rfft2_packed_r2's layout: the pairs of columns 2k and 2k + n/2 with the rows' first radix-2
 * stage done on the way. */
#ifdef HF_PHASECORR_ASM
__attribute__((noinline))  /* its own function: the asm's registers free of spectrum's */
#endif
static void pack_r2(const HfFft *f, const uint8_t *img, int stride, const float *hann, float mean,
                    HfFftComplex *packed)
{
#ifdef HF_PHASECORR_VEC
#ifdef HF_PHASECORR_AVX2
    if (f->n % 16 == 0) {  /* whole blocks (n / 2 a multiple of 8): a guard, pack_r2's one size is n = 64 */
        pack_r2_blocks(f, img, stride, hann, mean, packed);
        return;
    }
#endif
    pack_r2_rows(f, img, stride, hann, mean, packed);
#else
    const int n = f->n, m = n / 2;
    int k, y;
    for (k = 0; k < m / 2; ++k) {
        HfFftComplex *a = packed + (size_t)(f->rev[k] >> 1) * (size_t)n, *b = a + n;
        const uint8_t *p = img + 2 * k;
        const float h0 = hann[2 * k], h1 = hann[2 * k + 1], h2 = hann[2 * k + m], h3 = hann[2 * k + m + 1];
#ifdef HF_PHASECORR_ASM
        const float *hy = hann;
        y = n / 2;  /* two rows a step (y is early-clobbered: it must not share an input's register) */
        __asm__ volatile(
            "1:\n\t"
            "vldmia %[hy]!, {s14-s15}\n\t"
            PACK_R2_ROW("s14")
            PACK_R2_ROW("s15")
            "subs %[y], %[y], #1\n\t"
            "bne 1b\n\t"
            : [p] "+r"(p), [a] "+r"(a), [b] "+r"(b), [hy] "+r"(hy), [y] "+&r"(y)
            : [stride] "r"(stride), [mean] "t"(mean), [h0] "t"(h0), [h1] "t"(h1), [h2] "t"(h2),
              [h3] "t"(h3)
            : "r0", "r1", "s0", "s1", "s2", "s3", "s5", "s6", "s7", "s8", "s10", "s11", "s12",
              "s13", "s14", "s15", "memory", "cc");
#else
        for (y = 0; y < n; ++y, p += stride) {
            const float hy = hann[y];
            const float zr = ((float)p[0] - mean) * (hy * h0), zi = ((float)p[1] - mean) * (hy * h1);
            const float wr = ((float)p[m] - mean) * (hy * h2), wi = ((float)p[m + 1] - mean) * (hy * h3);
            a[y].re = zr + wr; a[y].im = zi + wi;
            b[y].re = zr - wr; b[y].im = zi - wi;
        }
#endif
    }
#endif
}

#ifndef HF_PHASECORR_ASM
/* |F| of every bin, in a loop of its own so that a host compiler can vectorize the square roots (errno is
 * never set: the arguments are sums of squares). */
#if defined(__GNUC__) && !defined(__clang__)
__attribute__((optimize("no-math-errno")))
#endif
static void magnitudes(const HfFftComplex *F, int bins, float *mag)
{
    int k;
    for (k = 0; k < bins; ++k) {
        mag[k] = sqrtf(F[k].re * F[k].re + F[k].im * F[k].im);
    }
}

#ifndef HF_PHASECORR_VEC  /* else its lanes' form, hf_phasecorr_vec.h */
/* msum[k % 4] += mag[k] (bins = n (n/2 + 1) is a multiple of 4; the M4F's order) */
static void partial_sums4(const float *mag, int bins, float msum[4])
{
    int k, l;
    for (k = 0; k < bins; k += 4) {
        for (l = 0; l < 4; ++l) {
            msum[l] += mag[k + l];
        }
    }
}
#endif
#endif

/* The half spectrum of the mean-removed, Hann-windowed patch into out, |F| of every bin into work; returns
 * pyref's whitening epsilon 1e-6 mean|F| + 1e-30, the mean summed in four interleaved partial sums (the same
 * order on every target; a sequential sum was a 2,112-add dependency chain on a host). */
static float spectrum(HfFft *f, const uint8_t *img, int stride, const float *hann, float *work, HfFftComplex *out,
                      int brev)
{
    const int n = f->n, bins = HF_FFT_HALF_BINS(n);
    const float mean = (float)patch_sum(img, stride, n) / (float)(n * n);  /* exact: < 2^24, n^2 = 2^k */
    float msum[4] = {0.0f, 0.0f, 0.0f, 0.0f};  /* bin k's |F| into msum[k % 4] (a host vectorizes them) */
    if (hf_fft_rows_r2(f)) {
        pack_r2(f, img, stride, hann, mean, (HfFftComplex *)(void *)work);
    } else {
        pack_plain(f, img, stride, hann, mean, (HfFftComplex *)(void *)work);
    }
    if (brev) {
        hf_fft_rfft2_packed_brev(f, (HfFftComplex *)(void *)work, out, hf_fft_rows_r2(f));
    } else if (hf_fft_rows_r2(f)) {
        hf_fft_rfft2_packed_r2(f, (HfFftComplex *)(void *)work, out);
    } else {
        hf_fft_rfft2_packed(f, (HfFftComplex *)(void *)work, out);
    }
#ifdef HF_PHASECORR_ASM
    {  /* |F| kept in work (n * n >= bins for n >= 4), four bins a step (bins = n (n/2 + 1), n >= 32) */
        const HfFftComplex *o = out;
        float *w = work;
        int k = bins / 4;
        __asm__ volatile(
            "1:\n\t"
            "vldmia %[o]!, {s0-s7}\n\t"
            "vmul.f32 s8, s0, s0\n\t"
            "vmla.f32 s8, s1, s1\n\t"
            "vsqrt.f32 s8, s8\n\t"
            "vadd.f32 %[msum0], %[msum0], s8\n\t"
            "vmul.f32 s9, s2, s2\n\t"
            "vmla.f32 s9, s3, s3\n\t"
            "vsqrt.f32 s9, s9\n\t"
            "vadd.f32 %[msum1], %[msum1], s9\n\t"
            "vmul.f32 s10, s4, s4\n\t"
            "vmla.f32 s10, s5, s5\n\t"
            "vsqrt.f32 s10, s10\n\t"
            "vadd.f32 %[msum2], %[msum2], s10\n\t"
            "vmul.f32 s11, s6, s6\n\t"
            "vmla.f32 s11, s7, s7\n\t"
            "vsqrt.f32 s11, s11\n\t"
            "vadd.f32 %[msum3], %[msum3], s11\n\t"
            "vstmia %[w]!, {s8-s11}\n\t"
            "subs %[k], %[k], #1\n\t"
            "bne 1b\n\t"
            : [o] "+r"(o), [w] "+r"(w), [k] "+r"(k), [msum0] "+t"(msum[0]), [msum1] "+t"(msum[1]),
              [msum2] "+t"(msum[2]), [msum3] "+t"(msum[3])
            :
            : "s0", "s1", "s2", "s3", "s4", "s5", "s6", "s7", "s8", "s9", "s10", "s11", "memory", "cc");
    }
#else
    magnitudes(out, bins, work);  /* |F| kept in work (n * n >= bins for n >= 4) */
    partial_sums4(work, bins, msum);
#endif
    return 1e-6f * (((msum[0] + msum[1]) + (msum[2] + msum[3])) / (float)bins) + 1e-30f;
}

void hf_phasecorr_features(HfFft *f, const uint8_t *img, int stride, const float *hann, const float *g, float *work,
                    HfFftComplex *out)
{
    const int n = f->n, h = n / 2 + 1;
    const float add = spectrum(f, img, stride, hann, work, out, 0);
    int x, y;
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

void hf_phasecorr_phasors(HfFft *f, const uint8_t *img, int stride, const float *hann, float *work, HfFftComplex *out,
                   uint8_t *q)
{
    const int bins = HF_FFT_HALF_BINS(f->n), h = f->n / 2 + 1;
    const float add = spectrum(f, img, stride, hann, work, out, 1);
    int k, r;
#ifdef HF_PHASECORR_ASM
    if (q != NULL) {  /* each bin normalized and rounded at once (the same values as the two passes below) */
        const float one = 1.0f, qs16 = 32767.0f, qo16 = 32768.5f, qs8 = 127.0f, qo8 = 128.5f;
        const float *mag = work;
        HfFftComplex *p = out;
        for (r = 0; r < f->n; ++r) {
            uint8_t *cq = q;
            int fine = f->fine[r], coarse = h - fine;
            if (fine > 0) {
                __asm__ volatile(PC_NORM_LOOP(PC_STORE16)
                                 : [mag] "+r"(mag), [p] "+r"(p), [cq] "+r"(cq), [h] "+r"(fine)
                                 : [add] "t"(add), [one] "t"(one), [qs] "t"(qs16), [qo] "t"(qo16)
                                 : PC_CLOBBERS);
            }
            if (coarse > 0) {
                __asm__ volatile(PC_NORM_LOOP(PC_STORE8)
                                 : [mag] "+r"(mag), [p] "+r"(p), [cq] "+r"(cq), [h] "+r"(coarse)
                                 : [add] "t"(add), [one] "t"(one), [qs] "t"(qs8), [qo] "t"(qo8)
                                 : PC_CLOBBERS);
            }
            q = cq;
        }
        return;
    }
#endif
    for (k = 0; k < bins; ++k) {
        const float s = 1.0f / (work[k] + add);
        out[k].re *= s;
        out[k].im *= s;
    }
    for (r = 0; q != NULL && r < f->n; ++r) {  /* round half up: 16-bit 1..65535, 8-bit 1..255 (|u| <= 1) */
        const HfFftComplex *u = out + r * h;
        uint16_t *q16 = (uint16_t *)(void *)q;
        for (k = 0; k < f->fine[r]; ++k) {
            q16[2 * k] = (uint16_t)(int)(u[k].re * 32767.0f + 32768.5f);
            q16[2 * k + 1] = (uint16_t)(int)(u[k].im * 32767.0f + 32768.5f);
        }
        q += 4 * f->fine[r];
        for (k = f->fine[r]; k < h; ++k) {
            *q++ = (uint8_t)(int)(u[k].re * 127.0f + 128.5f);
            *q++ = (uint8_t)(int)(u[k].im * 127.0f + 128.5f);
        }
    }
}

/* "gaussian": the parabola through the logarithms of the peak and its two neighbours, clipped to +-1. */
static float log_parabola(float m, float c, float p)
{
    const float lc = hf_vmath_logf(c > 1e-12f ? c : 1e-12f);
    const float lm = hf_vmath_logf(m > 1e-12f ? m : 1e-12f), lp = hf_vmath_logf(p > 1e-12f ? p : 1e-12f);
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

#ifdef HF_PHASECORR_ASM
static float run_max(const float *p, int count, int *at);
#endif

/* The highest value outside the 5 x 5 block (wrapped) around (iy, ix). */
static float second_peak(const float *r, int n, int iy, int ix)
{
    float best = -INFINITY;
    int y;
    for (y = 0; y < n; ++y) {
        const int dy = y - iy < 0 ? y - iy + n : y - iy;
        const float *row = r + y * n;
        if (dy > 2 && dy < n - 2) {
#ifdef HF_PHASECORR_ASM
            int at;
            const float m = run_max(row, n, &at);  /* the same value as row_max's (a finite surface) */
            best = m > best ? m : best;
#else
            best = row_max(row, 0, n, best);
#endif
        } else if (ix >= 2 && ix + 2 < n) {  /* the excluded columns do not wrap */
            best = row_max(row + ix + 3, 0, n - ix - 3, row_max(row, 0, ix - 2, best));
        } else {  /* they wrap: the kept columns are one run */
            const int lo = (ix + 3) % n;
            best = row_max(row, lo, lo + n - 5, best);
        }
    }
    return best;
}

/* cur * conj(ref) of rows a and b (a may equal b), written to each other's rows of prod with re and im
 * swapped: hf_fft_irfft2_prepared's layout. prod may be ref or cur: each bin pair is read before it is written. */
static void cross_pair(HfFftComplex *pa, HfFftComplex *pb, const HfFftComplex *ra, const HfFftComplex *rb, const HfFftComplex *ca,
                       const HfFftComplex *cb, int h)
{
#ifdef HF_PHASECORR_ASM
    __asm__ volatile(  /* the C below, bin by bin: 8 instructions a bin instead of the compiler's 19 */
        "1:\n\t"
        "vldmia %[ca]!, {s0-s1}\n\t"
        "vldmia %[ra]!, {s2-s3}\n\t"
        "vldmia %[cb]!, {s4-s5}\n\t"
        "vldmia %[rb]!, {s6-s7}\n\t"
        "vmul.f32 s9, s0, s2\n\t"   /* xr = ca.re ra.re + ca.im ra.im */
        "vmla.f32 s9, s1, s3\n\t"
        "vmul.f32 s8, s1, s2\n\t"   /* xi = ca.im ra.re - ca.re ra.im */
        "vmls.f32 s8, s0, s3\n\t"
        "vmul.f32 s11, s4, s6\n\t"  /* yr, yi the same of b */
        "vmla.f32 s11, s5, s7\n\t"
        "vmul.f32 s10, s5, s6\n\t"
        "vmls.f32 s10, s4, s7\n\t"
        "vstmia %[pb]!, {s8-s9}\n\t"
        "vstmia %[pa]!, {s10-s11}\n\t"
        "subs %[h], %[h], #1\n\t"
        "bne 1b\n\t"
        : [pa] "+r"(pa), [pb] "+r"(pb), [ra] "+r"(ra), [rb] "+r"(rb), [ca] "+r"(ca), [cb] "+r"(cb), [h] "+r"(h)
        :
        : "s0", "s1", "s2", "s3", "s4", "s5", "s6", "s7", "s8", "s9", "s10", "s11", "memory", "cc");
#else
    int k;
    for (k = 0; k < h; ++k) {
        const float xr = ca[k].re * ra[k].re + ca[k].im * ra[k].im, xi = ca[k].im * ra[k].re - ca[k].re * ra[k].im;
        const float yr = cb[k].re * rb[k].re + cb[k].im * rb[k].im, yi = cb[k].im * rb[k].re - cb[k].re * rb[k].im;
        pb[k].re = xi; pb[k].im = xr;
        pa[k].re = yi; pa[k].im = yr;
    }
#endif
}

/* The peak of the correlation surface of the prepared product prod (hf_fft_irfft2_prepared's layout). */
static void peak_of(HfFft *f, HfFftComplex *prod, float *scratch, int subpixel, HfPhasecorrPeak *out)
{
    const int n = f->n;
    float c, second;
    float *surface = hf_fft_irfft2_prepared(f, prod, (HfFftComplex *)(void *)scratch);  /* the result lies over prod */
    int best = 0, iy, ix;
#ifdef HF_PHASECORR_ASM
    (void)run_max(surface, n * n, &best);  /* the loop below written out (n * n is a multiple of 4) */
#else
    int k;
    for (k = 1; k < n * n; ++k) {  /* the first maximum, as numpy's argmax */
        if (surface[k] > surface[best]) {
            best = k;
        }
    }
#endif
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

#ifndef HF_PHASECORR_VEC  /* a host's: lanes_run_max, hf_phasecorr_vec.h */
/* The largest of p[0 .. count) (count >= 1) and the index of its first occurrence. On a Cortex-M4F the loop
 * is written out, four values a step (3.75 instructions a value instead of the compiler's 11; the same
 * comparisons, so the same result). */
static float run_max(const float *p, int count, int *at)
{
    float m = p[0];
#ifdef HF_PHASECORR_ASM
    if ((count & 3) == 0) {  /* four values a step (p[0] is compared with itself: not greater) */
        const float *q = p;
        int left = count / 4, where = count / 4, lane = 0;
        __asm__ volatile(
            "1:\n\t"
            "vldmia %[q]!, {s0-s3}\n\t"
            RUN_MAX_CMP("s0", "3")
            "2:\n\t" RUN_MAX_CMP("s1", "5")
            "4:\n\t" RUN_MAX_CMP("s2", "7")
            "6:\n\t" RUN_MAX_CMP("s3", "9")
            "8:\n\t"
            "subs %[left], %[left], #1\n\t"
            "bne 1b\n\t"
            "b 10f\n"
            RUN_MAX_NEW("3", "s0", "0", "2")
            RUN_MAX_NEW("5", "s1", "1", "4")
            RUN_MAX_NEW("7", "s2", "2", "6")
            RUN_MAX_NEW("9", "s3", "3", "8")
            "10:\n\t"
            : [q] "+r"(q), [m] "+t"(m), [left] "+r"(left), [where] "+r"(where), [lane] "+r"(lane)
            :
            : "s0", "s1", "s2", "s3", "cc", "memory");
        *at = 4 * (count / 4 - where) + lane;
        return m;
    }
#endif
    {
        int j;
        *at = 0;
        for (j = 1; j < count; ++j) {
            if (p[j] > m) {
                m = p[j];
                *at = j;
            }
        }
    }
    return m;
}

/* A column pair's maximum of a spread surface (2 n values in a row, n >= 32), as a value by ">": on a host
 * with vectors kept in lanes (hf_phasecorr_vec.h: four running maxima, independent chains; reduced only where
 * a value is needed), else run_max's. A maximum is the same value in any order (the surface is finite; only
 * the sign of a zero maximum may differ, and such a value never decides: the peak's own value and index come
 * from run_max). */
typedef float HfPairMax;

static HfPairMax pair_max(const float *p, int n)
{
    int at;
    return run_max(p, 2 * n, &at);
}

static HfPairMax pair_max_of(HfPairMax a, HfPairMax b) { return b > a ? b : a; }
static HfPairMax pair_max_none(void) { return -INFINITY; }
static float pair_max_value(HfPairMax m) { return m; }

/* The pairs' maxima into pm; the peak's pair (the first with the largest maximum), value and index there. */
static float pair_maxima(const float *sp, int n, HfPairMax *pm, int *best, int *at)
{
    float c = -INFINITY;
    int k;
    *best = 0;
    for (k = 0; k < n / 2; ++k) {
        int jm;
        pm[k] = run_max(sp + 2 * k * n, 2 * n, &jm);
        if (pm[k] > c) {
            c = pm[k];
            *best = k;
            *at = jm;
        }
    }
    return c;
}
#endif

/* The peak of a spread surface (hf_fft_irfft2_spread): the first maximum in storage order (column pairs, then rows;
 * an exact tie, as on an all-zero surface of a flat patch, is the only case where this differs from numpy's
 * row-major argmax, and such a peak fails the gates either way). The maximum of each column pair is kept, so
 * the secondary peak outside the 5 x 5 block rescans only the pairs the block's columns fall in, after the block
 * is overwritten with -inf (the surface is spent). */
static void peak_spread(float *sp, int n, int subpixel, HfPhasecorrPeak *out)
{
    const int m = n - 1;  /* i & m: i mod n, n a power of two (no division) */
    HfPairMax pm[HF_FFT_MAX_N / 2], rest = pair_max_none();
    float c, second;
    int k, best, at = 0, iy, ix, dy, dx;
    c = pair_maxima(sp, n, pm, &best, &at);
    iy = at >> 1;
    ix = 2 * best + 1 - (at & 1);
    out->peak = c;
    out->d[0] = (float)(ix > n / 2 ? ix - n : ix);
    out->d[1] = (float)(iy > n / 2 ? iy - n : iy);
    if (subpixel) {
        out->d[0] += log_parabola(sp[HF_FFT_SPREAD(n, iy, (ix - 1) & m)], c, sp[HF_FFT_SPREAD(n, iy, (ix + 1) & m)]);
        out->d[1] += log_parabola(sp[HF_FFT_SPREAD(n, (iy - 1) & m, ix)], c, sp[HF_FFT_SPREAD(n, (iy + 1) & m, ix)]);
    }
    for (dy = -2; dy <= 2; ++dy) {
        for (dx = -2; dx <= 2; ++dx) {
            sp[HF_FFT_SPREAD(n, (iy + dy) & m, (ix + dx) & m)] = -INFINITY;
        }
    }
    for (k = 0; k < n / 2; ++k) {
        const int d0 = (2 * k - ix) & m, d1 = (2 * k + 1 - ix) & m;
        const int free0 = d0 > 2 && d0 < n - 2, free1 = d1 > 2 && d1 < n - 2;
        rest = pair_max_of(rest, free0 && free1 ? pm[k] : pair_max(sp + 2 * k * n, n));
    }
    second = pair_max_value(rest);
    out->ratio = second > 0.0f ? c / second : INFINITY;
}

void hf_phasecorr_correlate_into(HfFft *f, const HfFftComplex *ref, const HfFftComplex *cur, HfFftComplex *prod, float *scratch,
                          int subpixel, HfPhasecorrPeak *out)
{
    const int n = f->n, h = n / 2 + 1;
    int r;
    for (r = 0; r < n; ++r) {
        const int s = f->rev[r];
        if (s >= r) {
            cross_pair(prod + r * h, prod + s * h, ref + r * h, ref + s * h, cur + r * h, cur + s * h, h);
        }
    }
    peak_of(f, prod, scratch, subpixel, out);
}

void hf_phasecorr_correlate(HfFft *f, HfFftComplex *ref, const HfFftComplex *cur, float *surface, int subpixel, HfPhasecorrPeak *out)
{
    hf_phasecorr_correlate_into(f, ref, cur, ref, surface, subpixel, out);
}

#ifdef HF_PHASECORR_AVX2
#define HF_PHASECORR_PRODUCT_VEC(...) product_avx(__VA_ARGS__)  /* the leading bins, four a step */
#else
#define HF_PHASECORR_PRODUCT_VEC(...) 0
#endif

/* One row of hf_phasecorr_phasors_correlate without the bytes: p = u conj(R) w, re and im swapped. */
static void product_row(const float *mag, HfFftComplex *p, const uint8_t *rq, const float *g2, int h, float wr,
                        float add)
{
#ifdef HF_PHASECORR_ASM_Q8
    const float one = 1.0f;
    __asm__ volatile(PC_PRODUCT_LOOP(PC_Q8_ONE, PC_Q8_TWO, PC_NO_STORE)
                     : [mag] "+r"(mag), [p] "+r"(p), [rq] "+r"(rq), [g2] "+r"(g2), [h] "+r"(h)
                     : [add] "t"(add), [one] "t"(one), [wr] "t"(wr)
                     : PC_CLOBBERS);
#else
    int k = HF_PHASECORR_PRODUCT_VEC(mag, p, rq, NULL, g2, h, wr, add, 0);
    for (; k < h; ++k) {
        const float su = 1.0f / (mag[k] + add), ur = p[k].re * su, ui = p[k].im * su;
        const float qr = (float)((int)rq[2 * k] - 128), qi = (float)((int)rq[2 * k + 1] - 128);
        const float s = wr * g2[k];
        p[k].re = (ui * qr - ur * qi) * s;  /* re and im swapped */
        p[k].im = (ur * qr + ui * qi) * s;
    }
#endif
}

/* One row of hf_phasecorr_phasors_correlate with the bytes: the product, and u's bytes into cq. */
static void product_row_q(const float *mag, HfFftComplex *p, const uint8_t *rq, uint8_t *cq, const float *g2, int h,
                          float wr, float add)
{
#ifdef HF_PHASECORR_ASM_Q8
    const float one = 1.0f, qs = 127.0f, qo = 128.5f;
    __asm__ volatile(PC_PRODUCT_LOOP(PC_Q8_ONE, PC_Q8_TWO, PC_STORE8)
                     : [mag] "+r"(mag), [p] "+r"(p), [rq] "+r"(rq), [cq] "+r"(cq), [g2] "+r"(g2), [h] "+r"(h)
                     : [add] "t"(add), [one] "t"(one), [wr] "t"(wr), [qs] "t"(qs), [qo] "t"(qo)
                     : PC_CLOBBERS);
#else
    int k = HF_PHASECORR_PRODUCT_VEC(mag, p, rq, cq, g2, h, wr, add, 0);
    for (; k < h; ++k) {
        const float su = 1.0f / (mag[k] + add), ur = p[k].re * su, ui = p[k].im * su;
        const float qr = (float)((int)rq[2 * k] - 128), qi = (float)((int)rq[2 * k + 1] - 128);
        const float s = wr * g2[k];
        cq[2 * k] = (uint8_t)(int)(ur * 127.0f + 128.5f);
        cq[2 * k + 1] = (uint8_t)(int)(ui * 127.0f + 128.5f);
        p[k].re = (ui * qr - ur * qi) * s;  /* re and im swapped */
        p[k].im = (ur * qr + ui * qi) * s;
    }
#endif
}

/* The 16-bit part of a row (hf_fft.h's fine bins): product_row on 16-bit phasors. */
static void product_seg16(const float *mag, HfFftComplex *p, const uint16_t *rq, const float *g2, int h, float wr,
                          float add)
{
#ifdef HF_PHASECORR_ASM
    const float one = 1.0f;
    __asm__ volatile(PC_PRODUCT_LOOP(PC_Q16_ONE, PC_Q16_TWO, PC_NO_STORE)
                     : [mag] "+r"(mag), [p] "+r"(p), [rq] "+r"(rq), [g2] "+r"(g2), [h] "+r"(h)
                     : [add] "t"(add), [one] "t"(one), [wr] "t"(wr)
                     : PC_CLOBBERS);
#else
    int k = HF_PHASECORR_PRODUCT_VEC(mag, p, rq, NULL, g2, h, wr, add, 1);
    for (; k < h; ++k) {
        const float su = 1.0f / (mag[k] + add), ur = p[k].re * su, ui = p[k].im * su;
        const float qr = (float)((int)rq[2 * k] - 32768), qi = (float)((int)rq[2 * k + 1] - 32768);
        const float s = wr * g2[k];
        p[k].re = (ui * qr - ur * qi) * s;  /* re and im swapped */
        p[k].im = (ur * qr + ui * qi) * s;
    }
#endif
}

/* The 16-bit part of a row: product_row_q with 16-bit phasors. */
static void product_seg16_q(const float *mag, HfFftComplex *p, const uint16_t *rq, uint16_t *cq, const float *g2,
                            int h, float wr, float add)
{
#ifdef HF_PHASECORR_ASM
    const float one = 1.0f, qs = 32767.0f, qo = 32768.5f;
    __asm__ volatile(PC_PRODUCT_LOOP(PC_Q16_ONE, PC_Q16_TWO, PC_STORE16)
                     : [mag] "+r"(mag), [p] "+r"(p), [rq] "+r"(rq), [cq] "+r"(cq), [g2] "+r"(g2), [h] "+r"(h)
                     : [add] "t"(add), [one] "t"(one), [wr] "t"(wr), [qs] "t"(qs), [qo] "t"(qo)
                     : PC_CLOBBERS);
#else
    int k = HF_PHASECORR_PRODUCT_VEC(mag, p, rq, cq, g2, h, wr, add, 1);
    for (; k < h; ++k) {
        const float su = 1.0f / (mag[k] + add), ur = p[k].re * su, ui = p[k].im * su;
        const float qr = (float)((int)rq[2 * k] - 32768), qi = (float)((int)rq[2 * k + 1] - 32768);
        const float s = wr * g2[k];
        cq[2 * k] = (uint16_t)(int)(ur * 32767.0f + 32768.5f);
        cq[2 * k + 1] = (uint16_t)(int)(ui * 32767.0f + 32768.5f);
        p[k].re = (ui * qr - ur * qi) * s;  /* re and im swapped */
        p[k].im = (ur * qr + ui * qi) * s;
    }
#endif
}

/* One row of hf_phasecorr_phasors_correlate: the 16-bit part, then the 8-bit part (either may be empty); the bytes
 * of u into cq if it is not NULL. wr: the row's weight over 127 (the 8-bit scale); the 16-bit part's is
 * wr 127 / 32767. */
static void phasor_row(const float *mag, HfFftComplex *p, const uint8_t *rq, uint8_t *cq, const float *g2, int h,
                       int fine, float wr, float add)
{
    const float w16 = wr * (127.0f / 32767.0f);
    if (fine > 0 && cq == NULL) {
        product_seg16(mag, p, (const uint16_t *)(const void *)rq, g2, fine, w16, add);
    } else if (fine > 0) {
        product_seg16_q(mag, p, (const uint16_t *)(const void *)rq, (uint16_t *)(void *)cq, g2, fine, w16, add);
    }
    if (fine < h && cq == NULL) {
        product_row(mag + fine, p + fine, rq + 4 * fine, g2 + fine, h - fine, wr, add);
    } else if (fine < h) {
        product_row_q(mag + fine, p + fine, rq + 4 * fine, cq + 4 * fine, g2 + fine, h - fine, wr, add);
    }
}

void hf_phasecorr_phasors_correlate(HfFft *f, const uint8_t *img, int stride, const float *hann, const float *g2,
                             const uint8_t *ref, float *work, HfFftComplex *prod, uint8_t *q, int subpixel, HfPhasecorrPeak *out)
{
    const int n = f->n, h = n / 2 + 1;
    const float add = spectrum(f, img, stride, hann, work, prod, 1), scale = 1.0f / (127.0f * (float)(n * n));
    int r;
    for (r = 0; r < n; ++r) {  /* hf_phasecorr_phasors' u, its bytes, then the product, bin by bin */
        const int bytes = 4 * f->fine[r] + 2 * (h - f->fine[r]);
        phasor_row(work + r * h, prod + r * h, ref, q, g2, h, f->fine[r], g2[f->rev[r]] * scale, add);
        ref += bytes;
        q = q == NULL ? NULL : q + bytes;
    }
    peak_spread(hf_fft_irfft2_spread(f, prod, (HfFftComplex *)(void *)work), n, subpixel, out);
}
