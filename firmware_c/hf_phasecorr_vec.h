/* hf_phasecorr.c's AVX2 fast path, included only there (HF_PC_AVX2): the packing of 2^n x 2^n patches and
 * the product rows on eight-float vectors, with the portable C's operations lane by lane, so the same bits
 * (tests/test_visual_host_paths.py against -DHF_FFT_PORTABLE and without AVX). */
#ifndef HF_PHASECORR_VEC_H
#define HF_PHASECORR_VEC_H

#include <immintrin.h>
#include <stdint.h>
#include <string.h>

#include "hf_fft.h"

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
    long long word;
    memcpy(&word, q, sizeof word);
    return (HfV8f)_mm256_cvtepi32_ps(_mm256_cvtepu8_epi32(_mm_cvtsi64_si128(word)));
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
static void store_transposed(const HfV8f r[4], HfComplex *const rows[4], int y)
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
                           HfComplex *packed)
{
    const int n = f->n, m = n / 2;
    int j, y, r, l;
    for (j = 0; j < m / 8; ++j) {  /* column pairs k = 4j .. 4j + 3 */
        HfComplex *a[4], *b[4];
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
static int product_avx(const float *mag, HfComplex *p, const void *rq, void *cq, const float *g2, int h, float wr,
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
        X1 = HF_SHUFFLE8(U, U, 1, 0, 3, 2, 5, 4, 7, 6) * HF_SHUFFLE8(Q, Q, 0, 0, 2, 2, 4, 4, 6, 6);  /* (ui qr, ur qr) */
        X2 = U * HF_SHUFFLE8(Q, Q, 1, 1, 3, 3, 5, 5, 7, 7);                                          /* (ur qi, ui qi) */
        R = HF_SHUFFLE8(X1 - X2, X1 + X2, 0, 9, 2, 11, 4, 13, 6, 15) * (wr * per_bin4(g2, k));
        memcpy(p + k, &R, sizeof R);
    }
    return k;
}

#endif
