/*
 * hoverfuse visual module: spectral features and phase correlation, as pyref/vision/phase_correlation.py
 * (its defaults: Hann window, whitened half spectra with the Gaussian spectral weight, "gaussian"
 * log-parabola sub-pixel fit, primary/secondary peak ratio outside the 5 x 5 block).
 */
#ifndef HF_PHASECORR_H
#define HF_PHASECORR_H

#include <stdint.h>

#include "hf_fft.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct {
    float d[2];   /* displacement (dx, dy) of the current patch relative to the reference, px */
    float peak;   /* correlation peak height (1 for an exact circular shift) */
    float ratio;  /* primary / secondary peak (+inf when the secondary is <= 0) */
} HfPhasecorrPeak;

/* numpy.hanning(n): h[k] = 0.5 - 0.5 cos(2 pi k / (n - 1)). */
void hf_phasecorr_hann(int n, float *h);
/* g[k], k < n, with sqrt(w[ky][kx]) = g[ky] g[kx] for pyref's spectral_weight(n, sigma) (sigma cycles/px);
 * sigma <= 0: no weight (g = 1). */
void hf_phasecorr_weight(int n, float sigma, float *g);
/* Whitened half spectrum of the n x n patch at img (row stride in bytes): mean removed, Hann-windowed,
 * rfft2, then F / (|F| + 1e-6 mean|F| + 1e-30) * sqrt(w) / n (pyref's whiten, over n: hf_phasecorr_correlate's
 * inverse FFT then needs no 1/n^2). work: n * n floats. */
void hf_phasecorr_features(HfFft *f, const uint8_t *img, int stride, const float *hann, const float *g, float *work,
                    HfFftComplex *out);
/* The compact form the visual yaw caches: the unit phasors u = F / (|F| + 1e-6 mean|F| + 1e-30) of the
 * mean-removed, Hann-windowed patch (hf_phasecorr_features without the weight and the 1/n) into out, its rows in
 * bit-reversed order (row r holds ky = rev(r), hf_fft_rfft2_packed_brev), and, if q is not
 * NULL, rounded into q (f->phasor_bytes): row by row, its f->fine[r] leading bins as 16-bit pairs
 * 32768 + 32767 u, the others as byte pairs 128 + 127 u (f->fine: hf_fft.h). work: n * n floats. */
void hf_phasecorr_phasors(HfFft *f, const uint8_t *img, int stride, const float *hann, float *work, HfFftComplex *out,
                   uint8_t *q);
/* hf_phasecorr_phasors of the current patch at img (its compact form into q if not NULL), then the peak of the
 * correlation against ref (compact, as hf_phasecorr_phasors writes it): the product u conj(R) w / n^2, weight
 * w = g2[ky] g2[kx] (g2 = hf_phasecorr_weight's g squared), in one pass over the bins; prod (half-spectrum bins) is
 * spent, work: n * n floats. Cortex-M4F: built with unaligned access (GCC's default, __ARM_FEATURE_UNALIGNED)
 * it reads ref's byte pairs a word at a time, 2-byte aligned, so the firmware must keep CCR.UNALIGN_TRP = 0
 * (the reset value); -mno-unaligned-access builds the byte-wise C instead. */
void hf_phasecorr_phasors_correlate(HfFft *f, const uint8_t *img, int stride, const float *hann, const float *g2,
                             const uint8_t *ref, float *work, HfFftComplex *prod, uint8_t *q, int subpixel, HfPhasecorrPeak *out);
/* Peak of IFFT(cur conj(ref)) (whitened spectra). prod (half-spectrum bins; may be ref or cur, which is
 * then overwritten) receives the product and then the correlation surface; scratch: n * n floats.
 * subpixel 0: the integer peak. */
void hf_phasecorr_correlate_into(HfFft *f, const HfFftComplex *ref, const HfFftComplex *cur, HfFftComplex *prod, float *scratch,
                          int subpixel, HfPhasecorrPeak *out);
/* The same with prod = ref (overwritten) and scratch = surface (n * n floats). */
void hf_phasecorr_correlate(HfFft *f, HfFftComplex *ref, const HfFftComplex *cur, float *surface, int subpixel, HfPhasecorrPeak *out);

#ifdef __cplusplus
}
#endif

#endif
