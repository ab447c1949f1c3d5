/* hf_phasecorr.c's host fast path, included only there (HF_PHASECORR_VEC: GCC or clang, not the M4F's assembly,
 * not HF_FFT_PORTABLE): its per-value loops on GCC vectors, and with AVX2 on eight-float vectors, with the
 * portable C's operations lane by lane, so the same bits (tests/c/visual/test_visual_host_paths.py against
 * -DHF_FFT_PORTABLE, with and without AVX and AVX2). */
#ifndef HF_PHASECORR_VEC_H
#define HF_PHASECORR_VEC_H

#include <math.h>
#include <stdint.h>
#include <string.h>

#include "hf_fft.h"

#if defined(__SSE__)
#include <immintrin.h>  /* x86's max instruction; with AVX2 the byte and word conversions and packs */
#endif

/* the peak's running maxima: eight lanes with AVX, else four */
#ifdef __AVX__
#define HF_PHASECORR_LANES 8
#define HF_PHASECORR_IOTA 0, 1, 2, 3, 4, 5, 6, 7
#else
#define HF_PHASECORR_LANES 4
#define HF_PHASECORR_IOTA 0, 1, 2, 3
#endif
typedef float HfVf __attribute__((vector_size(4 * HF_PHASECORR_LANES)));
typedef int HfVi __attribute__((vector_size(4 * HF_PHASECORR_LANES)));
typedef float HfV4f __attribute__((vector_size(16)));  /* four floats whatever the lanes */

/* up ? a : b, lane by lane (up: all ones or zero) */
static HfVf v_select(HfVi up, HfVf a, HfVf b) { return (HfVf)(((HfVi)a & up) | ((HfVi)b & ~up)); }

/* The lane holding the largest value, the least index among equals: the first maximum of lanes that each
 * kept their own first maximum and its index. */
static int first_max_lane(HfVf value, HfVi index)
{
    float vf[HF_PHASECORR_LANES];
    int l, lane = 0, vi[HF_PHASECORR_LANES];
    memcpy(vf, &value, sizeof vf);
    memcpy(vi, &index, sizeof vi);
    for (l = 1; l < HF_PHASECORR_LANES; ++l) {
        lane = vf[l] > vf[lane] || (vf[l] == vf[lane] && vi[l] < vi[lane]) ? l : lane;
    }
    return vi[lane];
}

static HfVi v_fill(int x)
{
    HfVi v;
    int l;
    for (l = 0; l < HF_PHASECORR_LANES; ++l) {
        v[l] = x;
    }
    return v;
}

/* run_max for count a multiple of the lanes: running maxima in lanes, each with its first index (the same
 * index and value). */
static float lanes_run_max(const float *p, int count, int *at)
{
    const HfVi step = v_fill(HF_PHASECORR_LANES);
    HfVf mv, x;
    HfVi iv = {HF_PHASECORR_IOTA}, cur = {HF_PHASECORR_IOTA};
    int j;
    memcpy(&mv, p, sizeof mv);
    for (j = HF_PHASECORR_LANES; j < count; j += HF_PHASECORR_LANES) {
        HfVi up;
        memcpy(&x, p + j, sizeof x);
        cur += step;
        up = x > mv;
        iv = (cur & up) | (iv & ~up);
        mv = v_select(up, x, mv);
    }
    *at = first_max_lane(mv, iv);
    return p[*at];
}

/* The column pairs' maxima kept in lanes (hf_phasecorr.c's peak_spread; the scalar forms are there). */
typedef HfVf HfPairMax;

/* m = x > m ? x : m, lane by lane: x86's max instruction is exactly that (its second operand on a tie or a
 * NaN); in plain vector operations GCC makes it a compare, a blend and register copies */
static HfVf v_max(HfVf m, HfVf x)
{
#if defined(__AVX__)
    return (HfVf)_mm256_max_ps((__m256)x, (__m256)m);
#elif defined(__SSE__)
    return (HfVf)_mm_max_ps((__m128)x, (__m128)m);
#else
    return v_select(x > m, x, m);
#endif
}

/* Four running maxima of the pair's 2 n values (independent chains; n >= 32) */
static HfPairMax pair_max(const float *p, int n)
{
    HfVf m0, m1, m2, m3, x;
    int j;
    memcpy(&m0, p, sizeof m0);
    memcpy(&m1, p + HF_PHASECORR_LANES, sizeof m1);
    memcpy(&m2, p + 2 * HF_PHASECORR_LANES, sizeof m2);
    memcpy(&m3, p + 3 * HF_PHASECORR_LANES, sizeof m3);
    for (j = 4 * HF_PHASECORR_LANES; j < 2 * n; j += 4 * HF_PHASECORR_LANES) {
        memcpy(&x, p + j, sizeof x);
        m0 = v_max(m0, x);
        memcpy(&x, p + j + HF_PHASECORR_LANES, sizeof x);
        m1 = v_max(m1, x);
        memcpy(&x, p + j + 2 * HF_PHASECORR_LANES, sizeof x);
        m2 = v_max(m2, x);
        memcpy(&x, p + j + 3 * HF_PHASECORR_LANES, sizeof x);
        m3 = v_max(m3, x);
    }
    return v_max(v_max(m0, m1), v_max(m2, m3));
}

static HfPairMax pair_max_of(HfPairMax a, HfPairMax b) { return v_max(a, b); }

static HfPairMax pair_max_none(void)
{
    HfVf m;
    int l;
    for (l = 0; l < HF_PHASECORR_LANES; ++l) {
        m[l] = -INFINITY;
    }
    return m;
}

static float pair_max_value(HfPairMax m)
{
    float mf[HF_PHASECORR_LANES], best;
    int l;
    memcpy(mf, &m, sizeof mf);
    best = mf[0];
    for (l = 1; l < HF_PHASECORR_LANES; ++l) {
        best = mf[l] > best ? mf[l] : best;
    }
    return best;
}

/* The pairs' maxima into pm; the peak's pair (the first with the largest maximum: per lane the first pair
 * that raises it, then the least pair among the lanes that hold the largest) and its value and index there
 * (2 n values a pair: a multiple of the lanes). */
static float pair_maxima(const float *sp, int n, HfPairMax *pm, int *best, int *at)
{
    const HfVi one = v_fill(1);
    HfVf top = pair_max_none();
    HfVi first = v_fill(0), pair = v_fill(0);
    int k;
    for (k = 0; k < n / 2; ++k, pair += one) {
        HfVi up;
        pm[k] = pair_max(sp + 2 * k * n, n);
        up = pm[k] > top;
        first = (pair & up) | (first & ~up);
        top = v_select(up, pm[k], top);
    }
    *best = first_max_lane(top, first);
    return lanes_run_max(sp + 2 * *best * n, 2 * n, at);
}

/* The spectrum's four partial |F| sums (msum[k % 4] += mag[k]) as one vector's lanes: the same adds (GCC 12
 * left the scalar form scalar). bins: a multiple of 4. */
static void partial_sums4(const float *mag, int bins, float msum[4])
{
    HfV4f acc = {0.0f, 0.0f, 0.0f, 0.0f}, x;
    int k;
    for (k = 0; k < bins; k += 4) {
        memcpy(&x, mag + k, sizeof x);
        acc += x;
    }
    memcpy(msum, &acc, sizeof acc);
}

/* pack_r2 on a host, row by row: two column pairs a step on four-float vectors (pack_r2's C operations per
 * value), each result pair stored into its packed row. */

static void pack_r2_rows(const HfFft *f, const uint8_t *img, int stride, const float *hann, float mean,
                         HfFftComplex *packed)
{
    const int n = f->n, m = n / 2;
    const HfV4f mv = {mean, mean, mean, mean};
    int k, y;
    for (y = 0; y < n; ++y) {
        const uint8_t *p = img + (size_t)y * (size_t)stride;
        const HfV4f hy = {hann[y], hann[y], hann[y], hann[y]};
        for (k = 0; k < m / 2; k += 2) {
            HfV4f hz, hw, z, w, A, B;
            HfFftComplex t[4];
            HfFftComplex *a0 = packed + (size_t)(f->rev[k] >> 1) * (size_t)n + (size_t)y;
            HfFftComplex *a1 = packed + (size_t)(f->rev[k + 1] >> 1) * (size_t)n + (size_t)y;
            const uint8_t *q = p + 2 * k;
            memcpy(&hz, hann + 2 * k, sizeof hz);
            memcpy(&hw, hann + 2 * k + m, sizeof hw);
            z = (HfV4f){(float)q[0], (float)q[1], (float)q[2], (float)q[3]};
            w = (HfV4f){(float)q[m], (float)q[m + 1], (float)q[m + 2], (float)q[m + 3]};
            z = (z - mv) * (hy * hz);
            w = (w - mv) * (hy * hw);
            A = z + w;
            B = z - w;
            memcpy(t, &A, sizeof A);
            memcpy(t + 2, &B, sizeof B);
            a0[0] = t[0];
            a1[0] = t[1];
            a0[n] = t[2];
            a1[n] = t[3];
        }
    }
}

#ifdef __AVX2__
#define HF_PHASECORR_AVX2 1  /* the packing in blocks and the product rows, below */

typedef float HfV8f __attribute__((vector_size(32)));
typedef int HfV8i __attribute__((vector_size(32)));

#if defined(__clang__)
#define HF_SHUFFLE8(a, b, ...) __builtin_shufflevector(a, b, __VA_ARGS__)
#else
#define HF_SHUFFLE8(a, b, ...) __builtin_shuffle(a, b, (HfV8i){__VA_ARGS__})
#endif

/* (float)q[l] for l = 0 .. 7, exact (GCC 12 makes the vector cast from bytes scalar) */
static HfV8f bytes8(const uint8_t *q)
{
    return (HfV8f)_mm256_cvtepi32_ps(_mm256_cvtepu8_epi32(_mm_loadl_epi64((const __m128i *)(const void *)q)));
}

static HfV8f words8(const uint16_t *q)
{
    return (HfV8f)_mm256_cvtepi32_ps(_mm256_cvtepu16_epi32(_mm_loadu_si128((const __m128i *)(const void *)q)));
}

/* ((float)q[l] - mean) * (hy * hx[l]) for l = 0 .. 7 */
static HfV8f windowed8(const uint8_t *q, const float *hx, float hy, float mean)
{
    HfV8f h;
    memcpy(&h, hx, sizeof h);
    return (bytes8(q) - mean) * (hy * h);
}

/* r[i] = (c0, c1, c2, c3) of row i -> stored at rows[l] + y: (r0.cl, r1.cl, r2.cl, r3.cl) */
static void store_transposed(const HfV8f r[4], HfFftComplex *const rows[4], int y)
{
    const HfV8f t0 = HF_SHUFFLE8(r[0], r[1], 0, 1, 8, 9, 4, 5, 12, 13);  /* (r0.c0, r1.c0, r0.c2, r1.c2) */
    const HfV8f t1 = HF_SHUFFLE8(r[0], r[1], 2, 3, 10, 11, 6, 7, 14, 15);
    const HfV8f t2 = HF_SHUFFLE8(r[2], r[3], 0, 1, 8, 9, 4, 5, 12, 13);
    const HfV8f t3 = HF_SHUFFLE8(r[2], r[3], 2, 3, 10, 11, 6, 7, 14, 15);
    const HfV8f c[4] = {HF_SHUFFLE8(t0, t2, 0, 1, 2, 3, 8, 9, 10, 11),    /* (r0.c0, r1.c0, r2.c0, r3.c0) */
                        HF_SHUFFLE8(t1, t3, 0, 1, 2, 3, 8, 9, 10, 11),
                        HF_SHUFFLE8(t0, t2, 4, 5, 6, 7, 12, 13, 14, 15),
                        HF_SHUFFLE8(t1, t3, 4, 5, 6, 7, 12, 13, 14, 15)};
    int l;
    for (l = 0; l < 4; ++l) {
        memcpy(rows[l] + y, &c[l], sizeof c[l]);
    }
}

/* pack_r2 four rows and four column pairs a block: the rows' values as they lie in the frame, then a 4 x 4
 * transpose of complex values, so that every store is four consecutive rows of one packed row (n / 2 a
 * multiple of 8). */
static void pack_r2_blocks(const HfFft *f, const uint8_t *img, int stride, const float *hann, float mean,
                           HfFftComplex *packed)
{
    const int n = f->n, m = n / 2;
    int j, y, r, l;
    for (j = 0; j < m / 8; ++j) {  /* column pairs k = 4j .. 4j + 3 */
        HfFftComplex *a[4], *b[4];
        for (l = 0; l < 4; ++l) {
            a[l] = packed + (size_t)(f->rev[4 * j + l] >> 1) * (size_t)n;
            b[l] = a[l] + n;
        }
        for (y = 0; y < n; y += 4) {
            HfV8f A[4], B[4];
            for (r = 0; r < 4; ++r) {
                const uint8_t *p = img + (size_t)(y + r) * (size_t)stride + 8 * j;
                const HfV8f z = windowed8(p, hann + 8 * j, hann[y + r], mean);
                const HfV8f w = windowed8(p + m, hann + m + 8 * j, hann[y + r], mean);
                A[r] = z + w;
                B[r] = z - w;
            }
            store_transposed(A, a, y);
            store_transposed(B, b, y);
        }
    }
}

/* (x[k], x[k], x[k + 1], x[k + 1], ...): a per-bin value beside each of four bins' (re, im) */
static HfV8f per_bin4(const float *x, int k)
{
    return (HfV8f){x[k], x[k], x[k + 1], x[k + 1], x[k + 2], x[k + 2], x[k + 3], x[k + 3]};
}

/* u's integers (uint8 or uint16: |u| <= 1 keeps them in range, where the packs' saturation never acts) */
static void store_phasors(void *cq, int k, HfV8f v, int q16)
{
    const __m256i i = _mm256_cvttps_epi32((__m256)v);  /* (int): truncation, as the C's cast */
    const __m128i w = _mm_packus_epi32(_mm256_castsi256_si128(i), _mm256_extracti128_si256(i, 1));
    if (q16) {
        _mm_storeu_si128((__m128i *)(void *)((uint16_t *)cq + 2 * k), w);
    } else {
        _mm_storel_epi64((__m128i *)(void *)((uint8_t *)cq + 2 * k), _mm_packus_epi16(w, w));
    }
}

/* The product rows' bins 0 .. 4 floor(h / 4) - 1, four a step; returns the bins done. Per bin as the C:
 * u = F / (|F| + add), s = wr g2[k], p = ((ui qr - ur qi) s, (ur qr + ui qi) s) with q the reference's
 * phasor (16-bit if q16, else 8-bit), and u's integers into cq if it is not NULL. */
static int product_avx(const float *mag, HfFftComplex *p, const void *rq, void *cq, const float *g2, int h, float wr,
                       float add, int q16)
{
    const float zero = q16 ? 32768.0f : 128.0f, scale = q16 ? 32767.0f : 127.0f, offset = q16 ? 32768.5f : 128.5f;
    int k;
    for (k = 0; k + 4 <= h; k += 4) {
        HfV8f P, U, Q, X1, X2, R;
        memcpy(&P, p + k, sizeof P);
        U = P * (1.0f / (per_bin4(mag, k) + add));
        Q = (q16 ? words8((const uint16_t *)rq + 2 * k) : bytes8((const uint8_t *)rq + 2 * k)) - zero;
        if (cq != NULL) {
            store_phasors(cq, k, U * scale + offset, q16);
        }
        X1 = HF_SHUFFLE8(U, U, 1, 0, 3, 2, 5, 4, 7, 6) * HF_SHUFFLE8(Q, Q, 0, 0, 2, 2, 4, 4, 6, 6);  /* ui qr, ur qr */
        X2 = U * HF_SHUFFLE8(Q, Q, 1, 1, 3, 3, 5, 5, 7, 7);                                          /* ur qi, ui qi */
        R = HF_SHUFFLE8(X1 - X2, X1 + X2, 0, 9, 2, 11, 4, 13, 6, 15) * (wr * per_bin4(g2, k));
        memcpy(p + k, &R, sizeof R);
    }
    return k;
}

#endif

#endif
