"""Spectral features and the phase correlation method (paper Section 3.2, Eqs. 9-13).

A spectral feature is the FFT of a windowed 2^n x 2^n patch. ``phase_correlate(F_prev, F_cur)``
returns the displacement d of the current patch relative to the previous one (content at x in the
previous patch is at x + d in the current one) -- the sign of ``cv2.phaseCorrelate(prev, cur)``.

Conventions (pinned by tests): with F = FFT(prev), G = FFT(cur), cur(x) = prev(x - d) gives
G = F e^{-j w.d}, so IFFT(F G* / |F G*|) peaks at -d and IFFT(G F* / |G F*|) peaks at +d; we use
the latter. Spectra are real-input half spectra (``np.fft.rfft2`` layout; the full complex FFT is
their Hermitian extension), which halves the work; every function accepts a batch (leading axes).

Eq. 11 divides by |F| |G*|, so each spectrum can be normalized once (``whiten``) and the cross-power
spectrum of two whitened spectra is a plain product: a tracker whitens each frame's patches once
and reuses them as the next frame's reference.

Sub-pixel refinement (``method``) and spectral weighting (``lowpass``), chosen by measurement
(tests/pyref/vision/test_vision_phase_correlation.py, 64 x 64 Hann-windowed texture patches):
- for exact (Fourier) shifts and the paper's unweighted spectrum, the sinc-ratio fit of Foroosh et al.
  (2002) ("foroosh", exact for the Dirichlet peak of a pure shift) is best: rms 0.005 px for
  |d| < 0.5 px, vs 0.02 px for a 3x3 weighted centroid, 0.1 px for a parabola, 0.2 px for OpenCV's 5x5;
- but whitening amplifies the high frequencies, where interpolation and rotation hurt most: for a
  cubic-interpolated shift of a smooth texture "foroosh" errs by 0.08 px rms. A Gaussian weight on the
  normalized cross-power spectrum (sigma 1/6 cycles/px) makes the peak Gaussian, and the log-parabola
  fit ("gaussian") then errs by 0.01-0.02 px there and 0.002 px on exact shifts below 0.5 px. This is
  the default; the visual-yaw tracker moves its windows by the integer shift first, so it always
  measures such small residual shifts.
"""
from __future__ import annotations

import cv2
import numpy as np

SUBPIXEL_METHODS = ("foroosh", "gaussian", "parabola", "centroid3", "centroid5")
DEFAULT_METHOD = "gaussian"
DEFAULT_LOWPASS = 1.0 / 6.0  # cycles/px: correlation peak sigma ~1 px


def is_power_of_two(n: int) -> bool:
    return int(n) > 0 and (int(n) & (int(n) - 1)) == 0


def hann_window(n: int) -> np.ndarray:
    """Separable n x n Hann window (float32), peak at the patch centre (n - 1)/2; tames edge leakage."""
    w = np.hanning(n).astype(np.float32)
    return np.outer(w, w)


def rfft2(patches: np.ndarray) -> np.ndarray:
    """np.fft.rfft2 of real n x n patches [..., n, n] as complex64, via cv2.dft (~2x faster here)."""
    p = np.ascontiguousarray(patches, dtype=np.float32)
    n = p.shape[-1]
    flat = p.reshape(-1, p.shape[-2], n)
    full = np.empty(flat.shape + (2,), np.float32)
    for i in range(flat.shape[0]):
        cv2.dft(flat[i], full[i], flags=cv2.DFT_COMPLEX_OUTPUT)
    half = np.ascontiguousarray(full[:, :, : n // 2 + 1]).view(np.complex64)[..., 0]
    return half.reshape(p.shape[:-1] + (n // 2 + 1,))


def spectrum(patch: np.ndarray, window: np.ndarray | None = None) -> np.ndarray:
    """Half spectrum (rfft2) of the mean-removed, Hann-windowed 2^n x 2^n patch(es) [..., n, n]."""
    p = np.asarray(patch, dtype=np.float32)
    if p.ndim < 2 or p.shape[-2] != p.shape[-1] or not is_power_of_two(p.shape[-1]):
        raise ValueError(f"spectrum: patches must be 2^n x 2^n, got {p.shape[-2:]}")
    if window is None:
        window = hann_window(p.shape[-1])
    return rfft2((p - p.mean(axis=(-2, -1), keepdims=True)) * window)


_WEIGHTS: dict = {}


def spectral_weight(n: int, sigma: float | None) -> np.ndarray | None:
    """Gaussian low-pass over the half spectrum (sigma in cycles/px), scaled so a pure shift peaks at 1.

    It gives the correlation peak a Gaussian shape (sigma 1/(2 pi sigma) px, fit exactly by
    "gaussian") and down-weights high frequencies, which rotation and resampling decorrelate first.
    ``sigma=None``: the paper's unweighted cross-power spectrum.
    """
    if sigma is None:
        return None
    key = (int(n), float(sigma))
    if key not in _WEIGHTS:
        if not sigma > 0:
            raise ValueError("lowpass sigma must be > 0 (cycles/px) or None")
        fy, fx = np.fft.fftfreq(n)[:, None], np.fft.rfftfreq(n)[None, :]
        w = np.exp(-(fx ** 2 + fy ** 2) / (2.0 * sigma ** 2))
        full_mean = np.exp(-np.fft.fftfreq(n) ** 2 / (2.0 * sigma ** 2)).mean() ** 2
        _WEIGHTS[key] = (w / full_mean).astype(np.float32)
    return _WEIGHTS[key]


def whiten(F: np.ndarray, lowpass: float | None = None, eps: float = 1e-6) -> np.ndarray:
    """F / |F| (times sqrt of the spectral weight), complex64: one factor of Eq. 11's normalization.

    The epsilon is relative to the spectrum's mean magnitude, so an empty (flat) patch gives zeros.
    """
    F = np.array(F, dtype=np.complex64)  # a copy, normalized in place below
    mag = np.abs(F)
    mag += eps * mag.mean(axis=(-2, -1), keepdims=True) + np.float32(1e-30)
    scale = np.reciprocal(mag, out=mag)
    w = spectral_weight(F.shape[-2], lowpass)
    if w is not None:
        scale *= np.sqrt(w)
    F *= scale
    return F


def correlation_surface(F_prev: np.ndarray, F_cur: np.ndarray, lowpass: float | None = None,
                        whitened: bool = False) -> np.ndarray:
    """Real phase-correlation surface(s) q = IFFT(C(G, F)) (Eqs. 11-13): peak at +d, height 1 for a pure shift."""
    if not whitened:
        F_prev, F_cur = whiten(F_prev, lowpass), whiten(F_cur, lowpass)
    n = F_cur.shape[-2]
    return np.fft.irfft2(F_cur * np.conj(F_prev), s=(n, n))


def _subpixel(r: np.ndarray, iy: np.ndarray, ix: np.ndarray, method: str) -> tuple[np.ndarray, np.ndarray]:
    """Sub-pixel offsets (ox, oy) around integer peaks (iy, ix) of surfaces r [k, m, m] (wrap-around)."""
    n = r.shape[-1]
    k = np.arange(r.shape[0])
    if method in ("centroid3", "centroid5"):
        h = 1 if method == "centroid3" else 2
        offs = np.arange(-h, h + 1)
        win = r[k[:, None, None], (iy[:, None, None] + offs[None, :, None]) % n,
                (ix[:, None, None] + offs[None, None, :]) % n]
        win = np.maximum(win, 0.0)  # negative side lobes would push the centroid away
        tot = win.sum(axis=(1, 2)) + 1e-30
        return (win.sum(axis=1) @ offs) / tot, (win.sum(axis=2) @ offs) / tot
    c = r[k, iy, ix].astype(np.float64)
    xm, xp = r[k, iy, (ix - 1) % n], r[k, iy, (ix + 1) % n]
    ym, yp = r[k, (iy - 1) % n, ix], r[k, (iy + 1) % n, ix]
    if method == "foroosh":
        # Dirichlet/sinc peak: with the larger neighbour s on side sign, offset = sign * s / (s + c)
        def fit(m, p):
            s = np.maximum(np.maximum(p, m), 0.0)
            return np.where(p >= m, 1.0, -1.0) * s / (s + c + 1e-30)
    elif method == "gaussian":  # parabola through the logarithms: exact for a Gaussian peak
        lc = np.log(np.maximum(c, 1e-12))

        def fit(m, p):
            lm, lp = np.log(np.maximum(m, 1e-12)), np.log(np.maximum(p, 1e-12))
            den = lm - 2.0 * lc + lp
            return np.clip(0.5 * (lm - lp) / np.where(den < 0.0, den, -np.inf), -1.0, 1.0)
    elif method == "parabola":
        def fit(m, p):
            den = m - 2.0 * c + p
            return np.clip(0.5 * (m - p) / np.where(den < 0.0, den, -np.inf), -1.0, 1.0)
    else:
        raise ValueError(f"unknown sub-pixel method '{method}' (one of {', '.join(SUBPIXEL_METHODS)})")
    return fit(xm, xp), fit(ym, yp)


def peak_ratio(r: np.ndarray, iy: np.ndarray, ix: np.ndarray, exclude: int = 2) -> np.ndarray:
    """Primary / secondary peak height of surfaces r [k, n, n]; the secondary is the highest value
    outside the (2 exclude + 1)^2 block around the primary (wrap-around).

    A uniqueness measure (as PIV's peak ratio): ~1 for noise and for aperture-limited patches (a lone
    edge or grout line gives a ridge), >> 1 for a well-textured patch; scale-free, unlike the height.
    """
    n = r.shape[-1]
    k = np.arange(r.shape[0])
    offs = np.arange(-exclude, exclude + 1)
    rest = r.copy()
    rest[k[:, None, None], (iy[:, None, None] + offs[None, :, None]) % n,
         (ix[:, None, None] + offs[None, None, :]) % n] = -np.inf
    second = rest.reshape(r.shape[0], -1).max(axis=1)
    peak = r[k, iy, ix]
    return np.where(second > 0.0, peak / np.where(second > 0.0, second, 1.0), np.inf).astype(np.float64)


def phase_correlate_many(F_prev: np.ndarray, F_cur: np.ndarray, subpixel: bool = True,
                         method: str = DEFAULT_METHOD, lowpass: float | None = DEFAULT_LOWPASS,
                         whitened: bool = False, with_ratio: bool = False):
    """Batch version: spectra [k, n, n/2+1] -> (d [k, 2] as (dx, dy), peak strength [k])
    (+ the peak ratio [k] if ``with_ratio``)."""
    if np.shape(F_prev) != np.shape(F_cur):
        raise ValueError("phase_correlate: spectra differ in shape")
    n = np.shape(F_cur)[-2]
    r = correlation_surface(F_prev, F_cur, lowpass, whitened).reshape(-1, n, n)
    flat = r.reshape(r.shape[0], -1).argmax(axis=1)
    iy, ix = np.divmod(flat, n)
    peak = r.reshape(r.shape[0], -1)[np.arange(r.shape[0]), flat].astype(np.float64)
    # wrap-around: indices past n/2 are negative shifts
    dx = np.where(ix > n // 2, ix - n, ix).astype(np.float64)
    dy = np.where(iy > n // 2, iy - n, iy).astype(np.float64)
    if subpixel:
        ox, oy = _subpixel(r, iy, ix, method)
        dx, dy = dx + ox, dy + oy
    d = np.stack([dx, dy], axis=1)
    return (d, peak, peak_ratio(r, iy, ix)) if with_ratio else (d, peak)


def phase_correlate(F_prev: np.ndarray, F_cur: np.ndarray, subpixel: bool = True,
                    method: str = DEFAULT_METHOD, lowpass: float | None = DEFAULT_LOWPASS
                    ) -> tuple[float, float, float]:
    """(dx, dy, peak_strength) of the current patch relative to the previous (cv2.phaseCorrelate sign).

    peak_strength is the height of the normalized correlation peak: 1 for an exact circular shift,
    about 0.12 for unrelated 64 x 64 patches (0.07 with lowpass=None). ``subpixel=False`` gives the
    integer peak; ``subpixel=False, lowpass=None`` is the paper-literal Eqs. 11-13.
    """
    d, peak = phase_correlate_many(np.asarray(F_prev)[None], np.asarray(F_cur)[None], subpixel, method, lowpass)
    return float(d[0, 0]), float(d[0, 1]), float(peak[0])
