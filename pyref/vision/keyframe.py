"""Keyframe registration for the visual yaw's "improved" mode (beyond the paper's Algorithm 1).

Each frame is registered against a reference keyframe, not the previous frame, so hovering over one
spot accumulates no drift. Per frame:

1. predict the key -> frame similarity of the levelled floor points (``levelling``): rotation from the
   filter's yaw change since the key (else constant velocity), scale and translation by constant
   velocity;
2. for every key window, re-sample the frame with the predicted motion (a local affine map, cubic
   interpolation) onto the key window's pixel grid. The two windows then hold the same content up to
   a sub-pixel residual, which phase correlation measures without the shrinkage bias of fixed windows
   under rotation (yaw scale ~ -0.7 % at 64 px) and at any accumulated rotation;
3. gate the windows (peak height and primary/secondary ratio), level the corrected correspondences
   with each view's own tilt, fit a similarity by consensus + least squares; if the residual shifts
   were large (poor prediction), re-sample with the fit and measure again (second pass).
   yaw = key yaw - beta.

The keyframe is replaced by the current frame once fewer than ``min_in_view`` of its windows would
stay inside the image, or its scale drifts; the new key takes the frame's measured yaw, so the yaw is
continuous. A frame that fails gives no measurement and keeps the key (the gyro carries on); after
``max_failures`` in a row, or when the key is out of view, the tracker re-keys on the current frame,
bridging the yaw with the filter's yaw change (or the caller's fallback). With ``defer_key`` either key is
made on the next frame instead, which is then not measured (``_make_pending``).

Key windows are chosen by texture: candidates on a half-window grid are scored by the smaller
eigenvalue of their structure tensor (Shi-Tomasi: high only with gradients in two directions, so a
lone grout line or a uniform tile scores low), and the best are taken greedily with a minimum spacing.

sigma (rad) of each measurement: sqrt(key_var + sigma_fit^2 + sigma_model^2), with sigma_fit the
rotation's standard error from the fit residuals and the inliers' spread (``levelling.robust_fit``),
key_var the variance accumulated along the keyframe chain (each switch adds the switching frame's
sigma_fit^2, each re-key a bridging term) and sigma_model a floor for unmodelled effects.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from hoverfuse.pyref.vision.levelling import Similarity, level, robust_fit, unlevel
from hoverfuse.pyref.vision.phase_correlation import hann_window, phase_correlate_many, rfft2, whiten
from hoverfuse.pyref.vision.resample import warp_cubic
from hoverfuse.pyref.vision.texture import select_windows


@dataclass
class KeyframeSettings:
    patch_size: int = 64
    n_windows: int = 9
    min_in_view: int = 7          # switch key when fewer of its windows (of 9) would stay in view
    min_inliers: int = 3
    threshold_px: float = 1.0     # consensus threshold (pixels at the image centre)
    min_peak: float = 0.25        # re-sampled windows of a true match peak at 0.5-0.9; unrelated ones
    min_peak_ratio: float = 2.0   # at ~0.12 (p99 0.17), ratio ~1-1.5 (noise, lone grout lines)
    max_scale_change: float = 0.1  # switch key beyond this; reject a frame beyond 2x this
    max_innovation: float = 0.1    # rad: |fitted - predicted rotation| (filter prediction only)
    max_failures: int = 10         # consecutive rejected frames before re-keying
    second_pass_px: float = 0.3    # re-sample and measure again if an inlier moved more than this
    second_pass_windows: int = 9   # at most this many windows (the strong ones that moved most); >= n_windows:
                                   # every window; 2 fits the M4F's budget at a cost in fast turns
                                   # (docs/visual_yaw.md, "Cost on the M4F")
    sigma_floor_px: float = 0.03   # floor of the per-point noise in the fit
    sigma_model: float = 2e-4      # rad, added to every sigma
    sigma_rekey: float = 0.003     # rad, added to the chain at a re-key (the gyro's drift over <= 0.5 s)
    min_score: float = 4.0         # structure-tensor min eigenvalue (grey^2/px^2, 2x downsampled; sensor
    rel_score: float = 0.1         # noise alone ~0.2, brick 15-190) and at least this times the best
    lowpass: float | None = 1.0 / 6.0
    subpixel_method: str = "gaussian"
    # a rolling shutter's readout, first row to last, in frame intervals (0: a global shutter): each window's
    # point is moved to the frame's time, its middle row's, along the measured image motion (_unroll)
    readout_frames: float = 0.0
    # make a key asked for on a frame on the next frame, without measuring that one (its yaw bridged by the
    # filter's yaw change): no frame both measures and keys, which a 20 Hz M4F cannot afford (_make_pending)
    defer_key: bool = False

    def __post_init__(self):
        if not 0.0 <= self.readout_frames <= 1.0:  # NaN fails too
            raise ValueError(f"readout_frames must be in [0, 1] frame intervals (got {self.readout_frames})")
        if self.defer_key not in (False, True):  # the C's flag is 0 or 1
            raise ValueError(f"defer_key must be a bool (got {self.defer_key!r})")


# The M4F's real-time configuration (docs/visual_yaw.md "Cost on the M4F"): at most 2 windows measured again,
# and a switch's key made on the next frame, so that every frame of a 20 Hz, 168 MHz M4F stays under 8 M
M4F_REALTIME = dict(second_pass_windows=2, defer_key=True)


def m4f_realtime(settings: KeyframeSettings) -> KeyframeSettings:
    """``settings`` in the M4F's real-time configuration (M4F_REALTIME)."""
    return dataclasses.replace(settings, **M4F_REALTIME)


@dataclass
class Keyframe:
    image: np.ndarray        # grey float32 copy
    origins: np.ndarray      # (n, 2) int window corners (x, y)
    centres: np.ndarray      # (n, 2) pixel centres
    spectra: np.ndarray      # whitened window spectra
    p: np.ndarray            # (n, 2) levelled floor points of the centres
    p_fit: np.ndarray        # (n, 2) the same at the key's time (its middle row's): the fit's key points
    T: np.ndarray            # tilt matrix of the key
    yaw: float               # visual yaw at the key
    filter_yaw: float | None  # the caller's (filter's) yaw at the key
    var: float               # chain variance of yaw


@dataclass
class Outcome:
    reason: str                     # "ok", "first_frame", "weak_peaks", "too_few_inliers", "out_of_view", ...
    yaw: float = math.nan
    sigma: float = math.nan
    n_used: int = 0
    n_inliers: int = 0
    peaks: np.ndarray | None = None
    ratios: np.ndarray | None = None
    switched: bool = False


@dataclass
class PendingKey:
    """A key asked for (defer_key) and made on the next frame, with the yaw bridged from ``yaw``."""
    yaw: float                # where the bridge starts: the switching frame's yaw, or the old key's
    filter_yaw: float | None  # the filter's yaw there
    hold_yaw: float           # the yaw without a filter yaw or fallback (a switch: at its constant velocity)
    var: float                # the new key's chain variance
    switch: bool              # a switch (the flow carries over); else a re-key after failures


class KeyframeTracker:
    def __init__(self, camera, settings: KeyframeSettings, yaw: float = 0.0):
        self.cam = camera
        self.s = settings
        self.R_BS = camera.R_BS
        self.K = camera.K
        self.f = 0.5 * (camera.fu + camera.fv)
        self.W, self.H = camera.width, camera.height
        self.window = hann_window(settings.patch_size)
        self.yaw = float(yaw)
        self.key: Keyframe | None = None
        self.last: Similarity | None = None     # key -> last accepted frame
        self.vel = (0.0, np.zeros(2))           # per-frame (beta, t) velocity
        self.flow = (0.0, np.zeros(2))          # the levelled image's motion a frame, V(x) = w J x + c (_unroll)
        self.gap = 0                            # frames since the last accepted one
        self.failures = 0
        self.n_keys = 0
        self.pending: PendingKey | None = None  # defer_key: the key to make on the next frame

    # ------------------------------------------------------------------ camera
    def _normalized(self, px: np.ndarray) -> np.ndarray:
        # numpy with the C's fixed 20 iterations (hf_camera_normalize): cv2.undistortPoints stops after 5,
        # up to 0.56 px off at EuRoC's corners, which the C would not repeat
        return self.cam.normalized(px)

    def _pixels(self, xn: np.ndarray) -> np.ndarray:
        return self.cam.pixels(xn)  # numpy, as hf_camera_distort; a non-finite point gives NaN

    # ------------------------------------------------------------------ key windows
    def _select(self, img: np.ndarray) -> np.ndarray:
        """Window origins (k, 2), best-textured first, spread by a minimum spacing (texture.py, as the C)."""
        return select_windows(img, self.s.patch_size, self.s.n_windows, self.s.min_score, self.s.rel_score)

    def _spectra(self, patches: np.ndarray) -> np.ndarray:
        patches = patches - patches.mean(axis=(1, 2), keepdims=True)
        return whiten(rfft2(patches * self.window), self.s.lowpass)

    def _make_key(self, img, T, yaw, filter_yaw, var, carry_flow: bool = False) -> bool:
        """A key on img; ``carry_flow``: the image motion measured up to it stays (a switch), else it is
        forgotten (a first key or a re-key after failures, when it is not known)."""
        P = self.s.patch_size
        origins = self._select(img)
        if len(origins) < self.s.min_inliers:
            self.key = None
            return False
        if not carry_flow:
            self.flow = (0.0, np.zeros(2))
        centres = origins + (P - 1) / 2.0
        patches = np.stack([img[y:y + P, x:x + P] for x, y in origins]).astype(np.float32)
        p = level(self._normalized(centres), self.R_BS, T)
        self.key = Keyframe(np.array(img, dtype=np.float32, copy=True), origins, centres, self._spectra(patches),
                            p, self._unroll(p, centres[:, 1]), T, float(yaw), filter_yaw, float(var))
        self.last, self.vel, self.gap, self.failures = None, (0.0, np.zeros(2)), 0, 0
        self.n_keys += 1
        return True

    def _unroll(self, p: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """Levelled points p (n, 2) seen at image rows ``rows``, moved to the frame's time: p - delta V(p),
        with delta = (row / H - 1/2) readout_frames the row's time after the middle row's (frames) and
        V(x) = w J x + c the flow (J the rotation by +90 degrees); p itself with a global shutter."""
        if self.s.readout_frames == 0.0:
            return p
        w, c = self.flow
        delta = (np.asarray(rows, dtype=float) / self.H - 0.5) * self.s.readout_frames
        v = w * np.column_stack([-p[:, 1], p[:, 0]]) + c
        return p - delta[:, None] * v

    def _update_flow(self, sim: Similarity) -> None:
        """The flow of the velocity just measured at sim: V(x) = w J (x - t) + dt/dn, so c = dt/dn - w J t."""
        w, dt = self.vel
        self.flow = (w, np.array([dt[0] + w * sim.t[1], dt[1] - w * sim.t[0]]))

    # ------------------------------------------------------------------ registration
    def _predict(self, filter_yaw) -> Similarity:
        g = self.gap + 1
        if self.last is None:
            sim = Similarity(1.0, 0.0, np.zeros(2))
        else:
            sim = Similarity(self.last.s, self.last.beta + self.vel[0] * g, self.last.t + self.vel[1] * g)
        if filter_yaw is not None and self.key.filter_yaw is not None:
            sim.beta = -_wrap(filter_yaw - self.key.filter_yaw)
        return sim

    def _maps(self, sim: Similarity, T: np.ndarray):
        """Per key window: predicted frame centre m (n, 2) and local Jacobian J (n, 2, 2)."""
        key, h = self.key, 8.0
        pts = np.concatenate([key.centres, key.centres + [h, 0.0], key.centres + [0.0, h]])
        cur = self._pixels(unlevel(sim.apply(level(self._normalized(pts), self.R_BS, key.T)), self.R_BS, T))
        n = len(key.centres)
        m = cur[:n]
        J = np.stack([(cur[n:2 * n] - m) / h, (cur[2 * n:] - m) / h], axis=2)  # columns: d/dx, d/dy
        return m, J

    def _in_view(self, m, J) -> np.ndarray:
        """Windows whose re-sampled footprint (plus the cubic kernel) lies inside the frame."""
        half = self.s.patch_size / 2.0
        corners = np.array([[-half, -half], [half, -half], [-half, half], [half, half]])
        foot = m[:, None, :] + np.einsum("nij,cj->nci", J, corners)
        ok = np.all(np.isfinite(foot), axis=(1, 2))
        foot = np.where(np.isfinite(foot), foot, -1.0)
        return ok & np.all((foot[..., 0] >= 2) & (foot[..., 0] <= self.W - 3)
                           & (foot[..., 1] >= 2) & (foot[..., 1] <= self.H - 3), axis=1)

    def _measure(self, img, sim, T, s, prev=None):
        """One pass: (fit or None, reason, idx, d, peaks, ratios, n_used, m, J). With prev (a first pass's
        result), a partial second pass: only the windows _chosen from it that are in view under sim are
        re-sampled; every other window keeps prev's map and peak (the C's measure_again)."""
        m, J = self._maps(sim, T)
        view = self._in_view(m, J)
        if prev is None:
            idx = np.flatnonzero(view)
            if len(idx) < s.min_inliers:
                return None, "out_of_view", idx, None, None, None, 0, m, J
            redo = idx
            d, peaks, ratios = np.zeros((len(idx), 2)), np.zeros(len(idx)), np.zeros(len(idx))
        else:
            idx, d, peaks, ratios, m_prev, J_prev = (prev[2], prev[3].copy(), prev[4].copy(), prev[5].copy(),
                                                     prev[7], prev[8])
            redo = np.array([i for i in self._chosen(idx, d, peaks, ratios, s) if view[i]], dtype=int)
            keep = np.setdiff1d(np.arange(len(m)), redo)
            m, J = m.copy(), J.copy()
            m[keep], J[keep] = m_prev[keep], J_prev[keep]
        if len(redo):
            pos = np.searchsorted(idx, redo)
            d[pos], peaks[pos], ratios[pos] = self._correlate(img, redo, m, J, s)
        return self._fit(idx, d, peaks, ratios, m, J, T, s)

    def _chosen(self, idx, d, peaks, ratios, s) -> list:
        """The windows a partial second pass re-samples: of the strong first-pass windows whose shift
        max(|dx|, |dy|) exceeded second_pass_px, the second_pass_windows largest (ties: the lower index)."""
        moved = np.maximum(np.abs(d[:, 0]), np.abs(d[:, 1]))
        ok = (peaks >= s.min_peak) & (ratios >= s.min_peak_ratio) & (moved > s.second_pass_px)
        order = np.lexsort((idx, -moved))
        return [int(idx[j]) for j in order if ok[j]][:s.second_pass_windows]

    def _correlate(self, img, windows, m, J, s):
        """(d, peaks, ratios) of the key windows `windows` re-sampled under their maps m, J."""
        key, P = self.key, self.s.patch_size
        patches = np.empty((len(windows), P, P), np.float32)
        for k, i in enumerate(windows):
            o = key.origins[i] - key.centres[i]  # window pixel (0, 0) relative to its centre
            A = np.column_stack([J[i], J[i] @ o + m[i]])
            patches[k] = warp_cubic(img, A, P)  # Q20 map, 2^-12 px table, Q14 weights: as hf_warp_cubic
        return phase_correlate_many(key.spectra[windows], self._spectra(patches), True, s.subpixel_method,
                                    whitened=True, with_ratio=True)

    def _fit(self, idx, d, peaks, ratios, m, J, T, s):
        """The levelled fit of the strong windows' correspondences (_measure's result)."""
        key = self.key
        strong = (peaks >= s.min_peak) & (ratios >= s.min_peak_ratio)
        n_used = int(strong.sum())
        if n_used < s.min_inliers:
            return None, "weak_peaks", idx, d, peaks, ratios, n_used, m, J
        sel = idx[strong]
        cur_px = m[sel] + np.einsum("nij,nj->ni", J[sel], d[strong])  # key(x) = frame(A(x + d))
        p_cur = self._unroll(level(self._normalized(cur_px), self.R_BS, T), cur_px[:, 1])
        ok = np.all(np.isfinite(p_cur), axis=1)
        fit = robust_fit(key.p_fit[sel][ok], p_cur[ok], s.threshold_px / self.f, s.min_inliers,
                         s.sigma_floor_px / self.f)
        if fit is None:
            return None, "too_few_inliers", idx, d, peaks, ratios, n_used, m, J
        fit.moved = float(np.abs(d[strong][ok][fit.inliers]).max())
        return fit, "ok", idx, d, peaks, ratios, n_used, m, J

    def process(self, img: np.ndarray, T: np.ndarray, filter_yaw: float | None,
                fallback_yaw: float | None) -> Outcome:
        s = self.s
        if self.pending is not None:
            return self._make_pending(img, T, filter_yaw, fallback_yaw)
        if self.key is None:
            ok = self._make_key(img, T, self.yaw, filter_yaw, 0.0 if self.n_keys == 0 else s.sigma_rekey ** 2)
            return Outcome("first_frame" if ok else "weak_peaks")
        pred = self._predict(filter_yaw)
        first = self._measure(img, pred, T, s)
        fit, reason, idx, d, peaks, ratios, n_used = first[:7]
        if fit is not None and fit.moved > s.second_pass_px:  # poor prediction: measure again
            whole = s.second_pass_windows >= len(self.key.centres)  # else only the windows that moved most
            again = self._measure(img, fit.sim, T, s, prev=None if whole else first)
            if again[0] is not None:
                fit, reason, idx, d, peaks, ratios, n_used = again[:7]
        if fit is not None:
            if abs(fit.sim.s - 1.0) > 2 * s.max_scale_change:
                fit, reason = None, "homography_failed"
            elif (filter_yaw is not None and self.key.filter_yaw is not None
                  and abs(_wrap(fit.sim.beta - pred.beta)) > s.max_innovation):
                fit, reason = None, "homography_failed"
        full = lambda a: None if a is None else _scatter(a, idx, len(self.key.centres))  # noqa: E731
        out = Outcome(reason, n_used=n_used, peaks=full(peaks), ratios=full(ratios))
        if fit is None:
            return self._failed(out, img, T, filter_yaw, fallback_yaw)
        key = self.key
        self.yaw = key.yaw - fit.sim.beta
        var_fit = fit.sigma_beta ** 2
        out.yaw, out.n_inliers = self.yaw, int(fit.inliers.sum())
        out.sigma = math.sqrt(key.var + var_fit + s.sigma_model ** 2)
        if self.last is not None:
            g = self.gap + 1
            self.vel = ((fit.sim.beta - self.last.beta) / g, (fit.sim.t - self.last.t) / g)
            self._update_flow(fit.sim)
        self.last, self.gap, self.failures = fit.sim, 0, 0
        # switch now, while this frame still registers well, if the key is about to leave the view
        nxt = Similarity(fit.sim.s, fit.sim.beta + self.vel[0], fit.sim.t + self.vel[1])
        need = min(s.min_in_view, max(s.min_inliers, math.ceil(s.min_in_view / 9 * len(key.centres))))
        m, J = self._maps(nxt, T)
        if int(self._in_view(m, J).sum()) < need or abs(fit.sim.s - 1.0) > s.max_scale_change:
            if s.defer_key:  # yaw = key yaw - beta: a frame's yaw change is -vel beta
                self.pending = PendingKey(self.yaw, filter_yaw, self.yaw - self.vel[0], key.var + var_fit, True)
                return out
            last = self.last
            if self._make_key(img, T, self.yaw, filter_yaw, key.var + var_fit, carry_flow=True):
                out.switched = True
            else:  # no texture to key on here: keep the old key
                self.key, self.last = key, last
        return out

    def _failed(self, out: Outcome, img, T, filter_yaw, fallback_yaw) -> Outcome:
        self.failures += 1
        self.gap += 1
        if out.reason == "out_of_view" or self.failures >= self.s.max_failures:
            key = self.key
            if self.s.defer_key:
                self.pending = PendingKey(key.yaw, key.filter_yaw, self.yaw, key.var + self.s.sigma_rekey ** 2, False)
                return out
            self.yaw = _bridged(key.yaw, key.filter_yaw, filter_yaw, fallback_yaw, self.yaw)
            if not self._make_key(img, T, self.yaw, filter_yaw, key.var + self.s.sigma_rekey ** 2):
                self.key = key  # nothing to key on: keep trying the old one
        return out

    def _make_pending(self, img, T, filter_yaw, fallback_yaw) -> Outcome:
        """The deferred key, made on this frame without measuring it. Its yaw is bridged by the filter's yaw
        change since the bridge's start (one frame for a switch: the gyro's, plus the filter's own update on
        the switching frame), else by a re-key's fallback, else held. With nothing to key on, the old key
        stays and the next frame is measured against it."""
        p, self.pending = self.pending, None
        self.yaw = _bridged(p.yaw, p.filter_yaw, filter_yaw, None if p.switch else fallback_yaw, p.hold_yaw)
        key, last = self.key, self.last
        if self._make_key(img, T, self.yaw, filter_yaw, p.var, carry_flow=p.switch):
            return Outcome("first_frame")
        self.key, self.last = key, last
        self.gap += 1
        return Outcome("weak_peaks")


def _bridged(from_yaw, from_filter_yaw, filter_yaw, fallback_yaw, hold: float) -> float:
    """The yaw bridged from ``from_yaw`` (a key's, or a switching frame's): by the filter's yaw change since
    (the gyro), else the fallback (None or NaN: none), else ``hold``."""
    if filter_yaw is not None and from_filter_yaw is not None:
        return from_yaw + _wrap(filter_yaw - from_filter_yaw)
    if fallback_yaw is not None and math.isfinite(fallback_yaw):
        return float(fallback_yaw)
    return hold


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def _scatter(values: np.ndarray, idx: np.ndarray, n: int) -> np.ndarray:
    out = np.zeros(n)
    out[idx] = values
    return out
