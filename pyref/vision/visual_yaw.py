"""Visual yaw from a downward camera: spectral features + homography (paper Section 3.3, Algorithm 1),
plus the refinements, gates and modes measured beyond it (mode "improved": keyframe.py, levelling.py).

Sign convention, derivations and the measurements behind each setting: docs/visual_yaw.md. In short,
with M = K^-1 H K (prev -> cur) and w = (R_BS e_z).e_z, the body yaw change is
dpsi = -atan2(M10 - M01, M00 + M11) / w (a downward camera, w = -1: dpsi = +alpha).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from hoverfuse.pyref.reference import quaternion as quat
from hoverfuse.pyref.vision import robust_fit
from hoverfuse.pyref.vision.camera import CameraModel
from hoverfuse.pyref.vision.keyframe import KeyframeSettings, KeyframeTracker
from hoverfuse.pyref.vision.levelling import tilt_from_up, tilt_matrix
from hoverfuse.pyref.vision.phase_correlation import (DEFAULT_LOWPASS, DEFAULT_METHOD, SUBPIXEL_METHODS, hann_window,
                                               is_power_of_two, phase_correlate_many, rfft2, spectral_weight,
                                               whiten)

REASONS = ("ok", "first_frame", "no_image", "dark", "saturated", "textureless",
           "weak_peaks", "too_few_inliers", "homography_failed", "out_of_view")
MODES = ("paper", "similarity", "plane", "improved")


@dataclass
class VisualYawSettings:
    patch_size: int = 64                 # 2^n; sets the largest displacement measurable (< n/2 px)
    grid: tuple[int, int] = (3, 3)       # (columns, rows) of patches
    margin_px: int = 0                   # 0: grid centres span the whole image minus half a patch
    subpixel: bool = True                # False: integer peaks (paper-literal)
    subpixel_method: str = DEFAULT_METHOD  # see phase_correlation ("gaussian" goes with lowpass)
    lowpass: float | None = DEFAULT_LOWPASS  # Gaussian weight of the cross-power spectrum (cycles/px);
                                         # None = Eq. 11 as printed (then use "foroosh")
    refine: bool = True                  # second pass with the windows moved by the integer shift
    ransac_threshold_px: float = 1.0
    min_inliers: int = 5
    min_peak: float = 0.1                # weaker patches are dropped before RANSAC (noise: ~0.12)
    min_peak_ratio: float = 1.3          # so are ambiguous ones: primary/secondary peak (noise, ridges ~1)
    dark_mean: float = 8.0               # frame gates on the image mean / std (0..255 scale)
    saturated_mean: float = 247.0
    min_std: float = 2.0
    max_scale_change: float = 0.2        # hovering gates on M = K^-1 H K (M22 = 1): |det - 1| and the
                                         # 2x2 block's singular-value ratio - 1 at most this, and
    max_perspective: float = 0.1         # |(M20, M21)| (~ per-frame tilt change, rad) at most this
    hover_check_px: float = 3.0          # the inliers must also fit a similarity (Eq. 8) this well
    mode: str = "paper"                  # "paper": homography, in-plane angle (Eq. 8, 15);
                                         # "similarity": 4-dof RANSAC fit instead of the homography;
                                         # "plane": homography, rotation from vectors in the floor plane;
                                         # "improved": levelled keyframe registration (pyref/keyframe.py)
    keyframe: KeyframeSettings = field(default_factory=KeyframeSettings)  # mode "improved" only

    def validate(self) -> "VisualYawSettings":
        n_patches = int(self.grid[0]) * int(self.grid[1]) if len(self.grid) == 2 else 0
        if not is_power_of_two(self.patch_size) or self.patch_size < 8:
            raise ValueError(f"patch_size must be a power of two >= 8, got {self.patch_size}")
        if len(self.grid) != 2 or min(int(g) for g in self.grid) < 1:
            raise ValueError(f"grid must be (columns, rows) >= 1, got {self.grid}")
        if n_patches < 4:
            raise ValueError("grid must hold at least 4 patches (a homography needs 4 points)")
        if self.margin_px < 0:
            raise ValueError("margin_px must be >= 0")
        if self.subpixel_method not in SUBPIXEL_METHODS:
            raise ValueError(f"subpixel_method must be one of {SUBPIXEL_METHODS}")
        if self.lowpass is not None and not self.lowpass > 0:
            raise ValueError("lowpass must be > 0 (cycles/px) or None")
        if not self.ransac_threshold_px > 0:
            raise ValueError("ransac_threshold_px must be > 0")
        if not 4 <= self.min_inliers <= n_patches:
            raise ValueError("min_inliers must be between 4 and the number of patches")
        if not 0.0 <= self.min_peak < 1.0:
            raise ValueError("min_peak must be in [0, 1)")
        if not self.min_peak_ratio >= 1.0:
            raise ValueError("min_peak_ratio must be >= 1")
        if not 0.0 <= self.dark_mean < self.saturated_mean <= 255.0:
            raise ValueError("need 0 <= dark_mean < saturated_mean <= 255")
        if self.min_std < 0:
            raise ValueError("min_std must be >= 0")
        if not 0.0 < self.max_scale_change < 1.0:
            raise ValueError("max_scale_change must be in (0, 1)")
        if not self.max_perspective > 0.0:
            raise ValueError("max_perspective must be > 0")
        if not self.hover_check_px > 0.0:
            raise ValueError("hover_check_px must be > 0")
        if self.mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got '{self.mode}'")
        return self


def compact_phasors(u: np.ndarray) -> np.ndarray:
    """The reference's unit phasors [k, n, n/2 + 1] as the C caches them (hf_phasecorr_phasors): each component rounded
    half up to 16 bits (32767 u) over the disc kx^2 + ky^2 <= (0.29 n)^2, which carries 95 % of the default
    weight's square, and to 8 bits (127 u) elsewhere; in float32 as the C rounds."""
    n = u.shape[-2]
    ky = np.rint(np.fft.fftfreq(n) * n).astype(int)[:, None]
    fine = np.arange(n // 2 + 1)[None, :] ** 2 <= (841 * n * n) // 10000 - ky ** 2

    def level(x, scale):
        q = np.floor(x * np.float32(scale) + np.float32(scale + 1.5)) - np.float32(scale + 1)
        return q / np.float32(scale)

    re, im = (np.where(fine, level(c, 32767), level(c, 127)) for c in (u.real.astype(np.float32),
                                                                        u.imag.astype(np.float32)))
    return (re + 1j * im).astype(np.complex64)


@dataclass
class YawMeasurement:
    valid: bool
    yaw: float                  # accumulated body yaw (rad, unwrapped); NaN when not valid
    delta: float                # body-yaw change vs the reference frame; NaN when not valid
    reason: str                 # one of REASONS
    n_patches_used: int = 0     # patches that passed the peak gates
    n_inliers: int = 0
    peaks: np.ndarray = field(default_factory=lambda: np.zeros(0))        # per-patch peak strengths
    peak_ratios: np.ndarray = field(default_factory=lambda: np.zeros(0))  # per-patch uniqueness
    sigma: float = math.nan     # rad, standard deviation of yaw (mode "improved"; NaN: use the filter's)
    keyframe_switched: bool = False  # mode "improved": this frame became the new keyframe


class VisualYaw:
    """Stateful Algorithm 1: call ``process`` once per frame, in time order."""

    def __init__(self, camera: CameraModel, settings: VisualYawSettings | None = None,
                 initial_yaw: float = 0.0):
        self.camera = camera
        self.settings = (settings or VisualYawSettings()).validate()
        s = self.settings
        self.axis_z = float(camera.R_BS[2, 2])  # w = (R_BS e_z) . e_z
        if abs(self.axis_z) < 0.5:
            raise ValueError("VisualYaw: the camera's optical axis must be within 60 deg of the body z axis "
                             f"(got (R_BS e_z).e_z = {self.axis_z:.3f})")
        P, (nc, nr) = s.patch_size, (int(s.grid[0]), int(s.grid[1]))
        W, H = camera.width, camera.height
        if P + 2 * s.margin_px > min(W, H):
            raise ValueError(f"VisualYaw: {P}px patches with margin {s.margin_px} do not fit {W}x{H}")

        def span(length, count):  # patch origins spread evenly over [margin, length - margin - P]
            if count == 1:
                return np.array([(length - P) // 2])
            return np.linspace(s.margin_px, length - s.margin_px - P, count).round().astype(int)

        self._origins = np.array([(x, y) for y in span(H, nr) for x in span(W, nc)])  # top-left (x, y)
        self.centres = self._origins + (P - 1) / 2.0                                   # = Hann peak
        self._max_origin = np.array([W - P, H - P])
        self._window = hann_window(P)
        self._weight = spectral_weight(P, s.lowpass)  # applied to the product (None: Eq. 11 as printed)
        self._buf = np.empty((len(self._origins), P, P), np.float32)
        self._K = camera.K
        self._K_inv = np.linalg.inv(self._K)
        self.yaw = float(initial_yaw)
        self._ref = None       # whitened patch spectra of the reference (last good) frame (paper: compact)
        self._ref_img = None   # and the frame itself (refinement near the border re-cuts its patches)
        self._last_yaw = self.yaw  # mode "improved": yaw of the last measurement (for delta)
        self.counts = {r: 0 for r in REASONS}
        k = s.keyframe
        self._tracker = None if s.mode != "improved" else KeyframeTracker(camera, KeyframeSettings(
            **{**k.__dict__, "patch_size": s.patch_size, "n_windows": nc * nr, "lowpass": s.lowpass,
               "subpixel_method": s.subpixel_method}), self.yaw)  # own peak gates: aligned windows

    # ------------------------------------------------------------------------------ helpers
    def _features(self, img: np.ndarray, origins: np.ndarray) -> np.ndarray:
        """Whitened spectra (unit phasors, the spectral weight not yet applied) of the patches with top-left
        corners ``origins``."""
        P, buf = self.settings.patch_size, self._buf[:len(origins)]
        for i, (x, y) in enumerate(origins):
            buf[i] = img[y:y + P, x:x + P]
        buf -= buf.mean(axis=(1, 2), keepdims=True)
        buf *= self._window
        return whiten(rfft2(buf))

    def _weighted(self, S: np.ndarray) -> np.ndarray:
        """Current spectra times the spectral weight: their product with a reference's is Eq. 11's weighted
        cross-power spectrum."""
        return S if self._weight is None else S * self._weight

    def _reference(self, S: np.ndarray) -> np.ndarray:
        """Spectra kept as a reference: in paper mode in the C's compact form (compact_phasors), so that the C
        and pyref correlate the same reference."""
        return compact_phasors(S) if self.settings.mode == "paper" else S

    def _as_grey(self, image: np.ndarray) -> np.ndarray:
        img = np.asarray(image)
        if img.ndim == 3:
            img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY if img.shape[2] == 3 else cv2.COLOR_BGRA2GRAY)
        if img.shape != (self.camera.height, self.camera.width):
            raise ValueError(f"VisualYaw: image is {img.shape[::-1]}, camera is "
                             f"{self.camera.width}x{self.camera.height}")
        if img.dtype == np.uint16:
            img = img.astype(np.float32) * np.float32(255.0 / 65535.0)
        return img

    def _result(self, reason: str, peaks=None, ratios=None, n_used: int = 0, n_inl: int = 0,
                delta: float = math.nan) -> YawMeasurement:
        self.counts[reason] += 1
        ok = reason == "ok"
        return YawMeasurement(valid=ok, yaw=self.yaw if ok else math.nan, delta=delta if ok else math.nan,
                              reason=reason, n_patches_used=n_used, n_inliers=n_inl,
                              peaks=np.zeros(0) if peaks is None else peaks,
                              peak_ratios=np.zeros(0) if ratios is None else ratios)

    def _set_reference(self, img: np.ndarray, S: np.ndarray) -> None:
        self._ref = self._reference(S)
        # copied: the caller may reuse its frame buffer
        self._ref_img = np.array(img, copy=True) if self.settings.refine else None

    def _break_chain(self, img, S_cur, fallback_yaw, reason, **kw) -> YawMeasurement:
        # registration failed between two usable frames: restart the chain from this frame
        self._set_reference(img, S_cur)
        if fallback_yaw is not None and math.isfinite(fallback_yaw):
            self.yaw = float(fallback_yaw)
        return self._result(reason, **kw)

    def _guide(self, d: np.ndarray, peaks: np.ndarray) -> np.ndarray | None:
        """Displacements predicted by a similarity fitted (every pair, 3 px) to the first pass, or None.

        Patches far from the rotation centre move most and share least content with their first-pass
        window, so their first estimate may be a wrong (e.g. periodic) peak; the inner patches' motion
        tells where to look instead.
        """
        ok = peaks >= self.settings.min_peak
        if ok.sum() < 3:
            return None
        A, inl = robust_fit.similarity(self.centres[ok], self.centres[ok] + d[ok], 3.0)
        if A is None or int(inl.sum()) < 3:
            return None
        return self.centres @ A[:, :2].T + A[:, 2] - self.centres

    def _refine(self, img: np.ndarray, d: np.ndarray, peaks: np.ndarray, ratios: np.ndarray):
        """Second pass with the windows moved by the integer predicted shift n; returns
        (reference points, d, peaks, ratios).

        n comes from the first-pass similarity (``_guide``), else from each patch's own first estimate;
        a window moves only if 0 < max |n| <= P/2. The current window moves to o + n; where that would
        leave the image it stays inside and the reference window moves the other way instead (re-cut
        from the kept reference frame). A pair keeps its first-pass estimate if the second pass finds
        no peak within 3 px of n (or, unguided, a lower one).
        """
        s = self.settings
        pred = self._guide(d, peaks)
        n = np.round(d if pred is None else pred).astype(int)
        # only windows that move get a second pass: for the others it would repeat the first exactly
        reach = np.abs(n).max(axis=1)
        again = (reach > 0) & (reach <= s.patch_size // 2)
        if not again.any():
            return self.centres, d, peaks, ratios
        cur_o = np.clip(self._origins + n, 0, self._max_origin)
        prev_o = np.where(again[:, None], cur_o - n, self._origins)
        S_prev = self._ref[again]
        moved = np.any(prev_o[again] != self._origins[again], axis=1)
        if np.any(moved):
            S_prev[moved] = self._reference(self._features(self._ref_img, prev_o[again][moved]))
        d_res, peaks_res, ratios_res = d.copy(), peaks.copy(), ratios.copy()
        d_res[again], peaks_res[again], ratios_res[again] = phase_correlate_many(
            S_prev, self._weighted(self._features(img, cur_o[again])), s.subpixel, s.subpixel_method, whitened=True,
            with_ratio=True)
        # (a window that does not move keeps d_res = its first-pass d, exactly what its second pass would give)
        use = again & (np.abs(d_res).max(axis=1) <= 3.0)
        if pred is None:
            use &= peaks_res >= peaks
        prev_pts = np.where(use[:, None], prev_o + (s.patch_size - 1) / 2.0, self.centres)
        return (prev_pts, np.where(use[:, None], n + d_res, d), np.where(use, peaks_res, peaks),
                np.where(use, ratios_res, ratios))

    def _hovering(self, M: np.ndarray, prev: np.ndarray, cur: np.ndarray) -> bool:
        """Is the registration a hovering one: M (normalized coordinates) near a rotation about the
        optical axis and the inlier pairs near a similarity (Eq. 8)?

        Unrelated patches (noise, aperture-limited grout lines) still give a homography through four
        points plus a chance fifth; these gates reject it instead of turning it into a yaw.
        """
        s = self.settings
        if not M[2, 2] > 1e-6:
            return False
        M = M / M[2, 2]
        sv = np.linalg.svd(M[:2, :2], compute_uv=False)
        if not (abs(sv[0] * sv[1] - 1.0) <= s.max_scale_change and sv[0] / sv[1] - 1.0 <= s.max_scale_change
                and math.hypot(M[2, 0], M[2, 1]) <= s.max_perspective):
            return False
        # least-squares similarity u' = a u - b v + tx, v' = b u + a v + ty over the inliers
        x, y = prev[:, 0] - prev[:, 0].mean(), prev[:, 1] - prev[:, 1].mean()
        X, Y = cur[:, 0] - cur[:, 0].mean(), cur[:, 1] - cur[:, 1].mean()
        q = float(np.sum(x * x + y * y))
        a, b = np.sum(x * X + y * Y) / q, np.sum(x * Y - y * X) / q
        res = np.hypot(a * x - b * y - X, b * x + a * y - Y)
        return bool(res.max() <= s.hover_check_px)

    def _body_yaw_change(self, M: np.ndarray, up_body) -> float:
        """Body yaw change from M = K^-1 H K (normalized camera coordinates, prev -> cur, M22 = 1)."""
        if self.settings.mode != "plane":
            # Eq. 8 / 15: in-plane rotation of the image content, then through the mounting
            alpha = math.atan2(M[1, 0] - M[0, 1], M[0, 0] + M[1, 1])
            return -alpha / self.axis_z
        # M ~ R + t n^T / d, so M v = R v exactly for v in the floor plane (n . v = 0): this removes
        # the leakage of translation x (floor normal off the optical axis) into the 2x2 reading
        up = np.array([0.0, 0.0, 1.0]) if up_body is None else np.asarray(up_body, dtype=float)
        up = up / np.linalg.norm(up)
        n = self.camera.R_BS.T @ up                       # floor normal in the (prev) camera frame
        v1 = np.cross(n, [0.0, 1.0, 0.0] if abs(n[1]) < 0.9 else [1.0, 0.0, 0.0])
        v1 /= np.linalg.norm(v1)
        v2 = np.cross(n, v1)
        a1, a2 = M @ v1, M @ v2
        a3 = np.cross(a1, a2)
        B = np.column_stack([a1 / np.linalg.norm(a1), a2 / np.linalg.norm(a2), a3 / np.linalg.norm(a3)])
        U, _, Vt = np.linalg.svd(B @ np.column_stack([v1, v2, n]).T)   # Procrustes: R [v1 v2 n] ~ B
        R_c = U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt       # prev-camera -> cur-camera
        R_b = self.camera.R_BS @ R_c.T @ self.camera.R_BS.T             # body rotation, prev -> cur
        # about world up: conjugate by the tilt that takes up to z (identity when level)
        k = np.cross(up, [0.0, 0.0, 1.0])
        sk = np.linalg.norm(k)
        if sk > 1e-12:
            k /= sk
            Kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
            T = np.eye(3) + sk * Kx + (1.0 - up[2]) * Kx @ Kx
            R_b = T @ R_b @ T.T
        return math.atan2(R_b[1, 0] - R_b[0, 1], R_b[0, 0] + R_b[1, 1])

    # ------------------------------------------------------------------------------ main
    def process(self, image: np.ndarray | None, fallback_yaw: float | None = None,
                up_body: np.ndarray | None = None, attitude: np.ndarray | None = None) -> YawMeasurement:
        """Register ``image`` (grey or BGR, camera size; None = missing frame) against the reference.

        ``fallback_yaw``: where to re-anchor the yaw if the chain breaks (e.g. the filter's yaw).
        ``up_body``: world up in the body frame (e.g. from the filter); used by modes "plane" and
        "improved", default level (body z).
        ``attitude``: the filter's body-to-world quaternion (scalar first); mode "improved" levels with
        its roll and pitch (instead of ``up_body``) and predicts the rotation from its yaw change.
        """
        if image is None:
            return self._result("no_image")
        if self._tracker is not None and attitude is not None:  # before any state change, as the C's ERR_ARG
            _check_direction(attitude, "attitude")
        elif self._tracker is not None:
            _check_direction(up_body, "up_body")
        img = self._as_grey(image)
        reason = self._frame_gate(img)
        if reason is not None:  # a bad frame gives no measurement and keeps the reference
            return self._result(reason)
        if self._tracker is not None:
            return self._improved(img, fallback_yaw, up_body, attitude)
        S_cur = self._features(img, self._origins)
        if self._ref is None:
            self._set_reference(img, S_cur)
            return self._result("first_frame")
        prev, cur, kw = self._correspondences(img, S_cur)
        if prev is None:
            return self._break_chain(img, S_cur, fallback_yaw, "weak_peaks", **kw)
        reason, M, kw["n_inl"] = self._register(prev, cur)
        if reason is None:
            delta = self._body_yaw_change(M, up_body)
            reason = "ok" if math.isfinite(delta) else "homography_failed"
        if reason != "ok":
            return self._break_chain(img, S_cur, fallback_yaw, reason, **kw)
        self.yaw += delta
        self._set_reference(img, S_cur)
        return self._result("ok", delta=delta, **kw)

    def _frame_gate(self, img: np.ndarray) -> str | None:
        """"dark", "saturated" or "textureless" from the mean and std of every 4th pixel, else None."""
        s = self.settings
        mean, std = (float(v[0, 0]) for v in cv2.meanStdDev(np.ascontiguousarray(img[::4, ::4])))
        if mean < s.dark_mean:
            return "dark"
        if mean > s.saturated_mean:
            return "saturated"
        return "textureless" if std < s.min_std else None

    def _correspondences(self, img: np.ndarray, S_cur: np.ndarray):
        """(prev, cur, result fields): the strong patches' undistorted normalized points, prev and cur
        [k, 2], or prev None when fewer than max(4, min_inliers) patches pass the peak gates."""
        s = self.settings
        d, peaks, ratios = phase_correlate_many(self._ref, self._weighted(S_cur), s.subpixel, s.subpixel_method,
                                                whitened=True, with_ratio=True)
        prev_pts = self.centres
        if s.refine:
            prev_pts, d, peaks, ratios = self._refine(img, d, peaks, ratios)
        strong = (peaks >= s.min_peak) & (ratios >= s.min_peak_ratio)
        kw = dict(peaks=peaks, ratios=ratios, n_used=int(strong.sum()))
        if kw["n_used"] < max(4, s.min_inliers):
            return None, None, kw
        return self.camera.normalized(prev_pts[strong]), self.camera.normalized(prev_pts[strong] + d[strong]), kw

    def _register(self, prev: np.ndarray, cur: np.ndarray):
        """(reason or None, M = K^-1 H K with M22 = 1, inlier count) of normalized points prev -> cur."""
        s, K = self.settings, self._K
        scale = np.array([K[0, 0], K[1, 1]])
        if s.mode == "similarity":
            A, mask = robust_fit.similarity(prev * scale, cur * scale, s.ransac_threshold_px)
            M = None if A is None else self._K_inv @ np.vstack([A, [0.0, 0.0, 1.0]]) @ K
        else:
            M, mask = robust_fit.homography(prev, cur, scale, s.ransac_threshold_px,
                                            (s.patch_size / 2.0) ** 2)
        if M is None or not np.all(np.isfinite(M)):
            return "homography_failed", None, 0
        n_inl = int(mask.sum())
        if n_inl < s.min_inliers:
            return "too_few_inliers", None, n_inl
        px = lambda x: x * scale + K[:2, 2]  # noqa: E731 (undistorted pixels)
        if not self._hovering(M, px(prev[mask]), px(cur[mask])):
            return "homography_failed", None, n_inl
        return None, M / M[2, 2], n_inl

    def _improved(self, img, fallback_yaw, up_body, attitude) -> YawMeasurement:
        filter_yaw = None
        if attitude is not None:
            R = quat.to_rotation_matrix(np.asarray(attitude, dtype=float))
            T, filter_yaw = tilt_matrix(R), math.atan2(R[1, 0], R[0, 0])
        else:
            T = np.eye(3) if up_body is None else tilt_from_up(up_body)
        o = self._tracker.process(np.asarray(img, dtype=np.float32), T, filter_yaw, fallback_yaw)
        self.yaw = self._tracker.yaw
        m = self._result(o.reason, o.peaks, o.ratios, o.n_used, o.n_inliers,
                         delta=o.yaw - self._last_yaw if o.reason == "ok" else math.nan)
        if o.reason == "ok":
            self._last_yaw = o.yaw
            m.sigma, m.keyframe_switched = o.sigma, o.switched
        elif o.reason == "first_frame":
            self._last_yaw = self.yaw
        return m

    def reset(self, yaw: float | None = None) -> None:
        """Forget the reference frame (the next frame is a first frame); optionally set the yaw."""
        self._ref = None
        self._ref_img = None
        if yaw is not None:
            self.yaw = float(yaw)
        if self._tracker is not None:
            self._tracker.key = None
            self._tracker.pending = None
            self._tracker.yaw = self.yaw


def _check_direction(v, name: str) -> None:
    """A quaternion or an up vector must be finite and non-zero (None: not given)."""
    if v is None:
        return
    a = np.asarray(v, dtype=float).ravel()
    n2 = float(a @ a) if np.all(np.isfinite(a)) else math.nan
    if not (math.isfinite(n2) and n2 > 0.0):
        raise ValueError(f"VisualYaw: {name} must be finite and non-zero, got {a.tolist()}")

