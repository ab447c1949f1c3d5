/* hf_fft.c's host fast path, included only there (HF_FFT_VEC): the row butterflies on GCC/clang vectors,
 * faster than the scalar loops and bit-identical to hf_fft.c's portable C. */
#ifndef HF_FFT_VEC_H
#define HF_FFT_VEC_H

#include <string.h>

#include "hf_fft.h"

/* On a host, with GCC or clang, the butterflies on vectors of complex values (re, im, re, im, ...: two, four
 * with AVX) a step: a product by a twiddle is x w.re + swap(x) (-w.im, w.im), -i (x - y) takes its lanes
 * from x - y and y - x (the C's dr = xi - yi, di = yr - xr; negating x - y would give -0 where the C has +0),
 * the C's roundings exactly (x + (-y) is x - y, a + b is b + a), so the same bits as the scalar loops that
 * finish an odd row (tests/c/visual/test_fft_c.py, test_fft_portable_bits.py, test_visual_m4f.py against the M4F). */
#ifdef __AVX__
#define HF_VEC_N 4  /* complex values a vector: four in AVX's 32 bytes */
#define HF_VEC_LANES(a, b) a, b, a, b, a, b, a, b
#define HF_VEC_SWAP 1, 0, 3, 2, 5, 4, 7, 6
#define HF_VEC_IM_RE 1, 8, 3, 10, 5, 12, 7, 14  /* (a.im, b.re) of each value of a, b */
#define HF_VEC_RE_IM 0, 9, 2, 11, 4, 13, 6, 15  /* (a.re, b.im) */
#else
#define HF_VEC_N 2
#define HF_VEC_LANES(a, b) a, b, a, b
#define HF_VEC_SWAP 1, 0, 3, 2
#define HF_VEC_IM_RE 1, 4, 3, 6
#define HF_VEC_RE_IM 0, 5, 2, 7
#endif
typedef float HfV2c __attribute__((vector_size(8 * HF_VEC_N)));
typedef int HfV2ci __attribute__((vector_size(8 * HF_VEC_N)));

static HfV2c v_load(const HfFftComplex *p)
{
    HfV2c v;
    memcpy(&v, p, sizeof v);
    return v;
}

static void v_store(HfFftComplex *p, HfV2c v) { memcpy(p, &v, sizeof v); }

#if defined(__clang__)
#define HF_VEC_SHUFFLE(a, b, ...) __builtin_shufflevector(a, b, __VA_ARGS__)
#else
#define HF_VEC_SHUFFLE(a, b, ...) __builtin_shuffle(a, b, (HfV2ci){__VA_ARGS__})
#endif

static HfV2c v_swap(HfV2c v) { return HF_VEC_SHUFFLE(v, v, HF_VEC_SWAP); }

/* The factors of a product by w: (w.re, w.re, ...) and (-w.im, w.im, ...). */
typedef struct {
    HfV2c re, im;
} HfV2w;

static HfV2w v_twiddle(HfFftComplex w)
{
    HfV2w t;
    t.re = (HfV2c){HF_VEC_LANES(w.re, w.re)};
    t.im = (HfV2c){HF_VEC_LANES(-w.im, w.im)};
    return t;
}

static HfV2c v_mul(HfV2c x, HfV2w w) { return x * w.re + v_swap(x) * w.im; }

/* (a.im, b.re) and (a.re, b.im) of each value of a and b */
static HfV2c v_im_re(HfV2c a, HfV2c b) { return HF_VEC_SHUFFLE(a, b, HF_VEC_IM_RE); }

static HfV2c v_re_im(HfV2c a, HfV2c b) { return HF_VEC_SHUFFLE(a, b, HF_VEC_RE_IM); }

/* -i (x - y) as the C computes it: (xi - yi, yr - xr) */
static HfV2c v_minus_i_diff(HfV2c x, HfV2c y) { return v_im_re(x - y, y - x); }

/* v stored to p[0], p[stride], ...: the real-row split's columns */
static void v_store_strided(HfFftComplex *p, int stride, HfV2c v)
{
    HfFftComplex t[HF_VEC_N];
    int l;
    v_store(t, v);
    for (l = 0; l < HF_VEC_N; ++l) {
        p[(size_t)l * (size_t)stride] = t[l];
    }
}

/* The radix-4 (decimation in time) combination of a and the twiddled t1, t2, t3, stored at k of the rows. */
static void v_dit4_store(HfFftComplex *p0, HfFftComplex *p1, HfFftComplex *p2, HfFftComplex *p3, int k, HfV2c a, HfV2c t1,
                         HfV2c t2, HfV2c t3)
{
    const HfV2c A = a + t1, B = a - t1, C = t2 + t3, D = v_minus_i_diff(t2, t3);
    v_store(p0 + k, A + C);
    v_store(p1 + k, B + D);
    v_store(p2 + k, A - C);
    v_store(p3 + k, B - D);
}

#endif
