/*
 * hoverfuse visual module: spectral features and phase correlation, as pyref/vision/phase_correlation.py
 * (its defaults: Hann window, whitened half spectra with the Gaussian spectral weight, "gaussian"
 * log-parabola sub-pixel fit, primary/secondary peak ratio outside the 5 x 5 block).
 */
#ifndef HF_PHASECORR_H
#define HF_PHASECORR_H

#include <stdint.h>

#include "hf_fft.h"

typedef struct {
    float d[2];   /* displacement (dx, dy) of the current patch relative to the reference, px */
    float peak;   /* correlation peak height (1 for an exact circular shift) */
    float ratio;  /* primary / secondary peak (+inf when the secondary is <= 0) */
} HfPeak;

/* numpy.hanning(n): h[k] = 0.5 - 0.5 cos(2 pi k / (n - 1)). */
void hf_pc_hann(int n, float *h);
/* g[k], k < n, with sqrt(w[ky][kx]) = g[ky] g[kx] for pyref's spectral_weight(n, sigma) (sigma cycles/px);
 * sigma <= 0: no weight (g = 1). */
void hf_pc_weight(int n, float sigma, float *g);
/* Whitened half spectrum of the n x n patch at img (row stride in bytes): mean removed, Hann-windowed,
 * rfft2, then F / (|F| + 1e-6 mean|F| + 1e-30) * sqrt(w) / n (pyref's whiten, over n: hf_pc_correlate's
 * inverse FFT then needs no 1/n^2). work: n * n floats. */
void hf_pc_features(HfFft *f, const uint8_t *img, int stride, const float *hann, const float *g, float *work,
                    HfComplex *out);
/* Peak of IFFT(cur conj(ref)) (whitened spectra): ref is overwritten (by the correlation surface),
 * surface (n * n floats) is scratch. subpixel 0: the integer peak. */
void hf_pc_correlate(HfFft *f, HfComplex *ref, const HfComplex *cur, float *surface, int subpixel, HfPeak *out);

#endif
