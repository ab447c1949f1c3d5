/*
 * hoverfuse visual yaw, "improved" mode: levelled keyframe registration in float C99, no heap, no globals;
 * step for step pyref's VisualYaw(mode="improved") = pyref/vision/keyframe.py KeyframeTracker with
 * KeyframeSettings' defaults, after VisualYaw's frame gates (docs/visual_yaw.md).
 *
 *   HfKeyframeSettings s = hf_keyframe_default_settings;
 *   size_t bytes = hf_keyframe_buffer_bytes(&s, &cam);    // the caller's buffer (static, any alignment)
 *   HfKeyframe k;  hf_keyframe_setup(&k, &s, &cam, buffer, bytes, initial_yaw);
 *   every frame: st = hf_keyframe_process(&k, pixels, width, height, stride, q, NULL, fallback_yaw);
 *                if (st == HF_VISUAL_OK) fuse the yaw of hf_keyframe_get_yaw(&k, &yaw) with the sigma of
 *                hf_keyframe_get_sigma(&k, &sigma);
 *   q: the filter's attitude (w, x, y, z), body to world: it levels the rays and predicts the rotation;
 *   or q NULL and up (world up in the body frame) or NULL (level).
 *
 * Per frame: predict the key -> frame similarity of the levelled floor points (the filter's yaw change since
 * the key, else constant velocity), re-sample each key window from the frame under the predicted local affine
 * map (hf_warp_cubic), phase-correlate it against the key's whitened spectrum, gate the peaks, fit a
 * similarity to the levelled correspondences (hf_level_robust_fit; with readout_frames, each point moved to the
 * frame's middle-row time first), measure again with the fit if an inlier
 * moved more than second_pass_px (only the second_pass_windows that moved most), gate scale and innovation; yaw = key yaw - beta. Keys are chosen by texture
 * (hf_texture_select), switched before they leave the view, and re-made after max_failures failures; with
 * defer_key, on the next frame, which is then not measured (HF_VISUAL_FIRST_FRAME).
 *
 * Memory (bytes), P = patch side, N = n_windows, bins = P (P/2 + 1):
 *   buffer = N * 8 bins (the key windows' whitened half spectra; without cache_spectra N P^2, their pixels)
 *          + 8 bins + 4 P^2 (work: the frame window's pixels, spectrum and product in turn; a scratch)
 *          + 8 bins more without cache_spectra (the key window's recomputed spectrum)
 *          + 8 alignment;
 *   plus hf_keyframe_sizeof() (FFT tables, window, key geometry, results).
 * hf_keyframe_buffer_bytes gives the exact figure for any configuration. The frame itself is the caller's.
 * The deepest stack is making a key (hf_texture_select's candidate table). The figures for the default
 * configurations (buffer, state, stack, instructions on the M4F) are in docs/figures.md.
 *
 * Statuses are hf_visual.h's HfVisualStatus, plus HF_VISUAL_OUT_OF_VIEW (too few key windows in view: the
 * tracker re-keys on this frame). A status of HF_VISUAL_ERR_ARG leaves the whole state untouched.
 * hf_keyframe_setup and hf_keyframe_process return it as the frame's outcome, as hf_visual.h's do (the
 * caller acts on each); the checks and getters return an HfStatus.
 */
#ifndef HF_KEYFRAME_H
#define HF_KEYFRAME_H

#include <stddef.h>
#include <stdint.h>

#include "hf_camera.h"
#include "hf_fft.h"
#include "hf_level.h"
#include "hf_phasecorr.h"
#include "hf_visual.h"

#ifdef __cplusplus
extern "C" {
#endif

#define HF_KEYFRAME_MAX_WINDOWS HF_LEVEL_MAX_POINTS
#define HF_KEYFRAME_N_STATUS (HF_VISUAL_OUT_OF_VIEW + 1)

typedef struct {
    int log2_patch;          /* window side 2^log2_patch, HF_FFT_MIN_LOG2..HF_FFT_MAX_LOG2 (6: 64 px) */
    int n_windows;           /* key windows, 2..HF_KEYFRAME_MAX_WINDOWS (9) */
    int min_in_view;         /* switch the key when fewer of its windows (scaled to n / 9) stay in view (7) */
    int min_inliers;         /* 2..n_windows (3) */
    float threshold_px;      /* consensus threshold, pixels at the image centre (1) */
    float min_peak;          /* peak gates of the re-sampled windows (0.25, 2) */
    float min_peak_ratio;
    float max_scale_change;  /* switch the key beyond this; reject a frame beyond twice this (0.1) */
    float max_innovation;    /* rad, |fitted - predicted rotation|, with a filter attitude only (0.1) */
    int max_failures;        /* consecutive rejected frames before re-keying (10) */
    float second_pass_px;    /* measure again if an inlier moved more than this (0.3) */
    float sigma_floor_px;    /* floor of the per-point noise in the fit (0.03) */
    float sigma_model;       /* rad, added to every sigma (2e-4) */
    float sigma_rekey;       /* rad, added to the chain variance at a re-key (0.003) */
    float min_score;         /* key-window texture: structure-tensor score at least this (4) */
    float rel_score;         /* and this times the best (0.1) */
    float lowpass;           /* Gaussian spectral weight sigma, cycles/px; <= 0: none (1/6) */
    float dark_mean, saturated_mean, min_std;  /* VisualYaw's frame gates (8, 247, 2) */
    int cache_spectra;       /* 1: keep the key windows' whitened spectra; 0: keep their pixels and recompute
                              * the spectra every pass (the same bits, less RAM, ~9 more FFTs a pass) (1) */
    int second_pass_windows; /* the second pass re-samples at most this many windows: the strong ones whose
                              * shift exceeded second_pass_px, largest first (the others keep their first
                              * pass); >= n_windows: every window in view, a whole second pass (9: the
                              * whole pass; 2 fits a 20 Hz 168 MHz M4F, at a cost in fast turns:
                              * docs/visual_yaw.md "Cost on the M4F") */
    float readout_frames;    /* a rolling shutter's readout, first row to last, in frame intervals (Kalibr's
                              * line_delay x rows x frame rate), 0..1: each window's point is moved to the
                              * frame's time, its middle row's, along the measured image motion (0: a global
                              * shutter; docs/visual_yaw.md "Rolling shutter") */
    int defer_key;           /* 1: a key asked for on a frame is made on the next one, which is not measured
                              * (its yaw bridged by the filter's yaw change), so that no frame both measures
                              * and keys: the M4F's real-time configuration (docs/visual_yaw.md "Cost on the
                              * M4F") (0) */
} HfKeyframeSettings;

extern const HfKeyframeSettings hf_keyframe_default_settings;

typedef struct {
    HfKeyframeSettings settings;
    HfCamera cam;
    HfFft fft;
    float hann[HF_FFT_MAX_N], weight[HF_FFT_MAX_N];
    int patch;
    float f;                                    /* 0.5 (fu + fv): the threshold's pixels */
    /* the key */
    int have_key, n_key;
    int origin[HF_KEYFRAME_MAX_WINDOWS][2];           /* window top-left (x, y) */
    float p[HF_KEYFRAME_MAX_WINDOWS][3][2];           /* levelled points of the centre, centre + (8, 0), + (0, 8) */
    float p_fit[HF_KEYFRAME_MAX_WINDOWS][2];          /* the centre's at the key's middle-row time: the fit's */
    float key_yaw, key_filter_yaw, key_var;     /* key_filter_yaw NaN: keyed without an attitude */
    /* motion since the key */
    int have_last, gap, failures;
    HfLevelSimilarity last;                          /* key -> last accepted frame */
    float vel_beta, vel_t[2];                   /* per-frame velocity */
    float flow_w, flow_c[2];                    /* the levelled image's motion a frame: V(x) = w J x + c */
    uint32_t n_keys;
    /* defer_key: the key to make on the next frame (pyref's PendingKey) */
    int pending;                                /* 0 none, else a switch's key or a re-key */
    float pend_yaw, pend_filter_yaw, pend_hold_yaw, pend_var;
    float yaw, last_yaw;                        /* the tracker's yaw; the last measurement's (for delta) */
    /* last frame's results */
    int status, n_used, n_inliers, switched, n_peaks;
    float delta, sigma;
    HfPhasecorrPeak peaks[HF_KEYFRAME_MAX_WINDOWS];            /* per key window (0 where not in view) */
    uint32_t counts[HF_KEYFRAME_N_STATUS];
    /* the caller's buffer */
    HfFftComplex *spectra, *work_cur, *work_ref;   /* spectra: cache_spectra only; work_ref: without it */
    float *work_scratch;
    uint8_t *key_pixels;                        /* without cache_spectra: the key windows, P x P each */
} HfKeyframe;

/* HF_OK if the settings are valid, else HF_ERR_ARG. */
HfStatus hf_keyframe_settings_check(const HfKeyframeSettings *s);
/* Bytes of buffer hf_keyframe_setup needs; 0 if the settings or the camera are invalid, a window does not
 * fit the image, or the image has more window candidates than hf_texture.h's HF_TEXTURE_MAX_CANDIDATES. */
size_t hf_keyframe_buffer_bytes(const HfKeyframeSettings *s, const HfCamera *cam);
/* Set up k over the caller's buffer (NULL settings: the defaults); HF_VISUAL_ERR_ARG if anything is invalid. */
HfVisualStatus hf_keyframe_setup(HfKeyframe *k, const HfKeyframeSettings *s, const HfCamera *cam, void *buffer,
                                 size_t bytes, float initial_yaw);
/* One frame (8-bit grey, row stride in bytes >= width). q: attitude (w, x, y, z) or NULL; up: world up in
 * the body frame, used when q is NULL (NULL: level); fallback_yaw (NaN: none) bridges the yaw at a re-key
 * without an attitude. HF_VISUAL_ERR_ARG (state untouched) also for a zero or non-finite q or up. */
HfVisualStatus hf_keyframe_process(HfKeyframe *k, const uint8_t *frame, int width, int height, int stride,
                                   const float *q, const float *up, float fallback_yaw);
/* Forget the key (the next frame is a first frame); set the yaw if finite. */
void hf_keyframe_reset(HfKeyframe *k, float yaw);

/* The getters return HF_ERR_ARG (and write nothing) for a NULL state or a NULL required output, else HF_OK. */
HfStatus hf_keyframe_get_yaw(const HfKeyframe *k, float *yaw);     /* body yaw, rad (unwrapped) */
HfStatus hf_keyframe_get_delta(const HfKeyframe *k, float *delta); /* change since the last valid measurement; NaN if not valid */
HfStatus hf_keyframe_get_sigma(const HfKeyframe *k, float *sigma); /* rad, of this frame's yaw; NaN if not valid */
HfStatus hf_keyframe_get_status(const HfKeyframe *k, int *status); /* last frame's HfVisualStatus */
HfStatus hf_keyframe_get_switched(const HfKeyframe *k, int *switched); /* 1: this valid frame became the new key */
/* Windows that passed the peak gates and the fit's inliers; per key window peaks and ratios
 * (HF_KEYFRAME_MAX_WINDOWS entries) and the number of per-window entries written (0: no correlation ran).
 * Every output is optional (NULL). */
HfStatus hf_keyframe_get_counts(const HfKeyframe *k, int *n_used, int *n_inliers, float *peaks, float *ratios,
                                int *n_entries);
/* Frames that ended with this status since setup; HF_ERR_ARG for a status outside 0..HF_KEYFRAME_N_STATUS-1. */
HfStatus hf_keyframe_get_status_count(const HfKeyframe *k, int status, uint32_t *count);
HfStatus hf_keyframe_get_n_keys(const HfKeyframe *k, uint32_t *n_keys); /* keys made since setup */
size_t hf_keyframe_sizeof(void);

#ifdef __cplusplus
}
#endif

#endif
