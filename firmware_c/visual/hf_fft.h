/*
 * hoverfuse visual module: a small real 2-D FFT for 2^n x 2^n patches, n = HF_FFT_MIN_LOG2..HF_FFT_MAX_LOG2,
 * float, row-column, radix-4 with a radix-2 stage when n is odd; the row and the column transforms each
 * run as one vector transform over whole rows. Tables are built once by hf_fft_setup
 * (with the runtime's own sin/cos, no libm); no heap, no globals.
 *
 * Layout (numpy.fft.rfft2): the half spectrum of an n x n real array is n rows of n/2 + 1 bins,
 * row-major, X[ky][kx], kx = 0..n/2; the other half is its Hermitian mirror.
 */
#ifndef HF_FFT_H
#define HF_FFT_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define HF_FFT_MIN_LOG2 5
#define HF_FFT_MAX_LOG2 7
#define HF_FFT_MAX_N (1 << HF_FFT_MAX_LOG2)

typedef struct {
    float re, im;
} HfFftComplex;

typedef struct {
    int log2n;
    int n;
    HfFftComplex tw[3 * HF_FFT_MAX_N / 4]; /* e^{-2 pi i k / n}, k < 3n/4 */
    uint8_t rev[HF_FFT_MAX_N];        /* bit reversal of log2n bits */
    /* hf_phasecorr's compact phasors: per row of a bit-reversed half spectrum (row r holds ky = rev(r)), the
     * leading bins kx < fine[r] (those with kx^2 + ky^2 <= (0.29 n)^2, 27 % of the bins, which carry 95 % of
     * the default Gaussian weight's square) are kept at 16 bits a component, the others at 8 */
    uint8_t fine[HF_FFT_MAX_N];
    int phasor_bytes;                 /* bytes of one patch's compact phasors */
} HfFft;

/* Bins of an n x n half spectrum. */
#define HF_FFT_HALF_BINS(n) ((n) * ((n) / 2 + 1))

/* sizeof(HfFft), for bindings. */
unsigned hf_fft_sizeof(void);
/* f->phasor_bytes for that size (log2n in range). */
int hf_fft_phasor_bytes(int log2n);
/* 0 on success, -1 if f is NULL or log2n is outside [HF_FFT_MIN_LOG2, HF_FFT_MAX_LOG2]. */
int hf_fft_setup(HfFft *f, int log2n);
/* Forward: in (n*n reals, row-major) -> out (HF_FFT_HALF_BINS(n) bins), as numpy.fft.rfft2; scratch: n*n/2
 * bins. */
void hf_fft_rfft2(HfFft *f, const float *in, HfFftComplex *out, HfFftComplex *scratch);
/* The same in two steps, for a caller that writes its input packed: packed[rev(k)/2 * n + r] =
 * in[r][2k] + i in[r][2k+1] (n/2 rows of n bins, rev = f->rev), which hf_fft_rfft2_pack does; packed is
 * destroyed. */
void hf_fft_rfft2_pack(const HfFft *f, const float *in, HfFftComplex *packed);
void hf_fft_rfft2_packed(HfFft *f, HfFftComplex *packed, HfFftComplex *out);
/* hf_fft_rfft2_packed on packed rows that already went through the rows' first radix-2 stage when
 * hf_fft_rows_r2(f) (log2(n/2) odd): for k < n/4 and p = rev(k)/2, row p = z_k + z_{k+n/4} and row p + 1 =
 * z_k - z_{k+n/4}, z_k the row-major pairs above; otherwise the same layout as hf_fft_rfft2_packed's. */
void hf_fft_rfft2_packed_r2(HfFft *f, HfFftComplex *packed, HfFftComplex *out);
int hf_fft_rows_r2(const HfFft *f);
/* Twice hf_fft_rfft2_packed (done2 0) or hf_fft_rfft2_packed_r2 (done2 1), with the spectrum's rows in bit-reversed
 * order (row r of out holds ky = rev(r)): the order hf_fft_irfft2_prepared wants, so a product of two such
 * spectra needs no permutation (the columns run decimation in frequency). The factor 2 (the real split's
 * halving left out) changes only exponents, so the visual yaw's whitened phasors F / (|F| + eps) keep
 * their bits. */
void hf_fft_rfft2_packed_brev(HfFft *f, HfFftComplex *packed, HfFftComplex *out, int done2);
/* Inverse: spec (destroyed) -> out (n*n reals), as numpy.fft.irfft2(spec, s=(n, n)) (1/n^2 included;
 * the imaginary parts of each row's kx = 0 and n/2 bins are ignored, as numpy does). */
void hf_fft_irfft2(HfFft *f, HfFftComplex *spec, float *out);
/* The same times n^2 (no normalization; the phase correlation folds 1/n^2 into its spectra). */
void hf_fft_irfft2_unscaled(HfFft *f, HfFftComplex *spec, float *out);
/* hf_fft_irfft2_unscaled on a spectrum already prepared: row r stored at row rev(r) with re and im swapped,
 * which a caller building the spectrum can do for free. The result (n*n reals, row-major) is written over
 * the prepared spectrum, and returned; scratch: n*n/2 bins. */
float *hf_fft_irfft2_prepared(HfFft *f, HfFftComplex *prepared, HfFftComplex *scratch);
/* hf_fft_irfft2_prepared without its last pass: the result is left in scratch, spread: x[y][x] at
 * HF_FFT_SPREAD(n, y, x) of the returned floats (column pairs outer, rows inner); prepared is spent. */
float *hf_fft_irfft2_spread(HfFft *f, HfFftComplex *prepared, HfFftComplex *scratch);
#define HF_FFT_SPREAD(n, y, x) (2 * (((x) >> 1) * (n) + (y)) + 1 - ((x) & 1))

#ifdef __cplusplus
}
#endif

#endif
