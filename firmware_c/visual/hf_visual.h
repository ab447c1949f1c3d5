/*
 * hoverfuse visual yaw (paper mode, Algorithm 1 with pyref's refinements): the body yaw of a downward
 * camera from 8-bit grey frames, in float C99, no heap, no globals; step for step pyref's
 * VisualYaw(mode="paper") with its default settings (docs/visual_yaw.md).
 *
 *   HfVisualSettings s = hf_visual_default_settings;
 *   size_t bytes = hf_visual_buffer_bytes(&s, &cam);     // the caller's buffer (static, any alignment)
 *   HfVisual v;  hf_visual_setup(&v, &s, &cam, buffer, bytes, initial_yaw);
 *   every frame: st = hf_visual_process(&v, pixels, width, height, stride, fallback_yaw);
 *                if (st == HF_VISUAL_OK && hf_visual_get_yaw(&v, &yaw) == HF_OK) hf_ekf_update_heading(&ekf, yaw);
 *
 * Memory (bytes), P = patch side, N = patches, bins = P (P/2 + 1), Q = hf_fft_phasor_bytes (a patch's
 * compact whitened spectrum: 16 bits a component over the disc that carries 95 % of the spectral weight's
 * square, 8 elsewhere):
 *   buffer = 8 bins + 4 P^2 (work: one half spectrum, one real patch)
 *          + 2 N Q with cache_spectra (the reference's and the current frame's phasors), else Q
 *          + the reference frame's patch windows, each grown by P/2 towards the image interior where it lies
 *            within P/2 of a border (the refinement's reach; with the cache, a window that did not grow is
 *            not kept): at most N (3P/2)^2
 *          + 8 (alignment)
 *   plus hf_visual_sizeof() (FFT tables, grid, results).
 * hf_visual_buffer_bytes gives the exact figure for any configuration; the figures for the default
 * configurations and the cost per frame on a Cortex-M4F (bench/visual_c.py) are in docs/figures.md.
 *
 * Feeding a whole frame on a part whose RAM does not hold it: the module reads only the patch windows (and every
 * 4th pixel of every 4th row for the frame gates), so the frame need not be in RAM at once; the present
 * API takes a whole frame (e.g. in external SRAM or a camera's own buffer), or a binned 376x240 frame
 * (intrinsics halved) with 32^2 patches covering the same floor area. docs/visual_yaw.md details a
 * band-by-band feed (not implemented).
 *
 * hf_visual_setup and hf_visual_process return an HfVisualStatus, the frame's outcome (a valid yaw, a gated
 * frame, a failed fit: the caller acts on each, so it is the return value, not a getter's output);
 * HF_VISUAL_ERR_ARG leaves the whole state untouched. The checks and getters return an HfStatus.
 * Frames that pass the frame gates always become the reference (as pyref's).
 */
#ifndef HF_VISUAL_H
#define HF_VISUAL_H

#include <stddef.h>
#include <stdint.h>

#include "hf_camera.h"
#include "hf_fft.h"
#include "hf_phasecorr.h"
#include "hf_status.h"

#ifdef __cplusplus
extern "C" {
#endif

#define HF_VISUAL_MAX_PATCHES 16

typedef enum {
    HF_VISUAL_OK = 0,              /* valid: yaw, delta updated */
    HF_VISUAL_FIRST_FRAME = 1,     /* no reference yet (this frame became it) */
    HF_VISUAL_DARK = 2,            /* frame gates: mean below dark_mean */
    HF_VISUAL_SATURATED = 3,       /* mean above saturated_mean */
    HF_VISUAL_TEXTURELESS = 4,     /* std below min_std */
    HF_VISUAL_WEAK_PEAKS = 5,      /* fewer than max(4, min_inliers) patches passed the peak gates */
    HF_VISUAL_TOO_FEW_INLIERS = 6, /* the homography has fewer than min_inliers inliers */
    HF_VISUAL_NOT_ROTATION = 7,    /* no homography, or not near a rotation about the optical axis */
    HF_VISUAL_ERR_ARG = 8,         /* NULL, wrong size or stride, invalid settings/camera/buffer: state untouched */
    HF_VISUAL_OUT_OF_VIEW = 9      /* improved mode (hf_keyframe.h) only: too few key windows in view */
} HfVisualStatus;

#define HF_VISUAL_N_STATUS 9

typedef struct {
    int log2_patch;          /* patch side 2^log2_patch, HF_FFT_MIN_LOG2..HF_FFT_MAX_LOG2 (6: 64 px) */
    int grid_cols, grid_rows; /* patches, cols * rows in 4..HF_VISUAL_MAX_PATCHES */
    int margin_px;           /* 0: the grid spans the whole image minus half a patch */
    int subpixel;            /* 1: log-parabola ("gaussian") sub-pixel peaks; 0: integer peaks */
    int refine;              /* 1: second pass with windows moved by the predicted integer shift */
    float lowpass;           /* Gaussian spectral weight sigma, cycles/px; <= 0: none (Eq. 11 as printed) */
    float ransac_threshold_px;
    int min_inliers;         /* 4..patches */
    float min_peak;          /* peak gates before the fit */
    float min_peak_ratio;
    float dark_mean, saturated_mean, min_std; /* frame gates, grey levels, on every 4th pixel */
    float max_scale_change;  /* hovering gates on M = K^-1 H K */
    float max_perspective;
    float hover_check_px;    /* inliers must fit a similarity this well */
    int cache_spectra;       /* 1: keep the reference's whitened spectra (fewer FFTs, more RAM); 0: keep only
                              * its pixel windows and recompute them (same results, bit for bit) */
} HfVisualSettings;

extern const HfVisualSettings hf_visual_default_settings;

typedef struct {
    HfVisualSettings settings;
    HfCamera cam;
    HfFft fft;
    float hann[HF_FFT_MAX_N], weight[HF_FFT_MAX_N];  /* weight: g^2 of hf_phasecorr_weight's g */
    int n_patches, patch;
    int origin[HF_VISUAL_MAX_PATCHES][2];   /* top-left (x, y) */
    int win[HF_VISUAL_MAX_PATCHES][4];      /* reference window: x0, y0, width, height */
    size_t win_offset[HF_VISUAL_MAX_PATCHES];
    uint8_t kept[HF_VISUAL_MAX_PATCHES];    /* the window is kept (else the refinement never needs it) */
    float axis_z;                        /* w = (R_BS e_z).e_z */
    float yaw, yaw_lo;                   /* accumulated body yaw, compensated sum */
    int have_ref;
    /* last frame's results */
    float delta;
    int status, n_used, n_inliers;
    HfPhasecorrPeak peaks[HF_VISUAL_MAX_PATCHES];
    uint32_t counts[HF_VISUAL_N_STATUS];
    /* the caller's buffer */
    HfFftComplex *work;                     /* one half spectrum */
    float *work_real;                    /* one real patch */
    uint8_t *q;                          /* phasor bytes: two sets of patches (the reference's is ref_set) */
    int ref_set;
    uint8_t *ref_pixels;
} HfVisual;

/* HF_OK if the settings are valid, else HF_ERR_ARG. */
HfStatus hf_visual_settings_check(const HfVisualSettings *s);
/* Bytes of buffer hf_visual_setup needs for these settings and camera; 0 if either is invalid or the
 * patches do not fit the image. */
size_t hf_visual_buffer_bytes(const HfVisualSettings *s, const HfCamera *cam);
/* Set up v over the caller's buffer (NULL settings: the defaults). HF_VISUAL_ERR_ARG if anything is invalid
 * or the buffer is too small. */
HfVisualStatus hf_visual_setup(HfVisual *v, const HfVisualSettings *s, const HfCamera *cam, void *buffer,
                               size_t bytes, float initial_yaw);
/* One frame (8-bit grey, row stride in bytes >= width); fallback_yaw (NaN: none) re-anchors the yaw when
 * the chain breaks (weak peaks, too few inliers, not a rotation). */
HfVisualStatus hf_visual_process(HfVisual *v, const uint8_t *frame, int width, int height, int stride,
                                 float fallback_yaw);
/* The frame gates of both modes on every 4th pixel of every 4th row: HF_VISUAL_DARK (mean below dark_mean),
 * HF_VISUAL_SATURATED (above saturated_mean), HF_VISUAL_TEXTURELESS (std below min_std) or HF_VISUAL_OK. */
int hf_visual_frame_gate(const uint8_t *img, int width, int height, int stride, float dark_mean,
                         float saturated_mean, float min_std);
/* Forget the reference (the next frame is a first frame) and set the yaw. */
void hf_visual_reset(HfVisual *v, float yaw);

/* The getters return HF_ERR_ARG (and write nothing) for a NULL state or a NULL required output, else HF_OK. */
HfStatus hf_visual_get_yaw(const HfVisual *v, float *yaw);     /* accumulated body yaw, rad (unwrapped) */
HfStatus hf_visual_get_delta(const HfVisual *v, float *delta); /* last valid frame-to-frame change, rad; NaN otherwise */
HfStatus hf_visual_get_sigma(const HfVisual *v, float *sigma); /* rad; NaN in paper mode (use the filter's heading sigma) */
HfStatus hf_visual_get_status(const HfVisual *v, int *status); /* last frame's HfVisualStatus */
/* Patches that passed the peak gates and inliers of the last frame; per-patch peaks and ratios (n_patches
 * entries each). Every output is optional (NULL). */
HfStatus hf_visual_get_counts(const HfVisual *v, int *n_used, int *n_inliers, float *peaks, float *ratios);
/* Frames that ended with this status since setup; HF_ERR_ARG for a status outside 0..HF_VISUAL_N_STATUS-1. */
HfStatus hf_visual_get_status_count(const HfVisual *v, int status, uint32_t *count);
size_t hf_visual_sizeof(void);

#ifdef __cplusplus
}
#endif

#endif
