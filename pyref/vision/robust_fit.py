"""Deterministic robust fits for the visual yaw: a homography (DLT) and a 2-D similarity, each by an
exhaustive RANSAC over every minimal sample in a fixed order, then least squares over the inliers.

With at most a few dozen points (the patch grid) trying every 4-subset (9 points: 126) or pair is
cheap, gives the same answer on every run and can be repeated step for step by the C
(firmware_c/visual/hf_robust.c), which OpenCV's randomly sampled ``findHomography`` cannot.
Rules shared with the C (docs/visual_yaw.md):
- a 4-subset with three nearly collinear points (twice the triangle's area below (P/2)^2 px^2) is skipped;
- a model's inliers are the points it maps within the threshold (pixels); the first model with the most
  inliers wins (subsets in lexicographic order);
- the final model is the least-squares fit over that model's inliers, which are reported.
"""
from __future__ import annotations

from itertools import combinations

import numpy as np


def _dlt_rows(x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rows of A h = b for u ~ H x with h = (h00 h01 h02 h10 h11 h12 h20 h21), h22 = 1."""
    k = len(x)
    A = np.zeros((2 * k, 8))
    A[0::2, 0:2], A[0::2, 2] = x, 1.0
    A[1::2, 3:5], A[1::2, 5] = x, 1.0
    A[0::2, 6:8] = -x * u[:, 0:1]
    A[1::2, 6:8] = -x * u[:, 1:2]
    return A, u.reshape(-1)


def _as_matrix(h: np.ndarray) -> np.ndarray:
    return np.append(h, 1.0).reshape(3, 3)


def _map_errors(H: np.ndarray, x: np.ndarray, u: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """Squared distances (pixels, ``scale`` = (fu, fv)) between H x and u for homographies H [..., 3, 3]."""
    w = x @ np.swapaxes(H[..., 2:3, :2], -1, -2) + H[..., 2:3, 2:3]          # [..., k, 1]
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        p = (x @ np.swapaxes(H[..., :2, :2], -1, -2) + H[..., None, :2, 2]) / w
        e = (((p - u) * scale) ** 2).sum(axis=-1)
    return np.where(np.isfinite(e), e, np.inf)


_SUBSETS: dict = {}
_TRIANGLES = ((0, 1, 2), (0, 1, 3), (0, 2, 3), (1, 2, 3))


def _subsets(k: int) -> np.ndarray:
    """Every 4-subset of range(k), lexicographic (as nested loops i < j < l < m)."""
    if k not in _SUBSETS:
        _SUBSETS[k] = np.array(list(combinations(range(k), 4)), dtype=int).reshape(-1, 4)
    return _SUBSETS[k]


def _dlt_rows_batch(x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """_dlt_rows for a batch of 4-point sets x, u [s, 4, 2]: A [s, 8, 8], b [s, 8]."""
    s = len(x)
    A = np.zeros((s, 8, 8))
    A[:, 0::2, 0:2], A[:, 0::2, 2] = x, 1.0
    A[:, 1::2, 3:5], A[:, 1::2, 5] = x, 1.0
    A[:, 0::2, 6:8] = -x * u[..., 0:1]
    A[:, 1::2, 6:8] = -x * u[..., 1:2]
    return A, u.reshape(s, 8)


def homography(x: np.ndarray, u: np.ndarray, scale, threshold_px: float, min_cross_px2: float):
    """H (3x3, H22 = 1) mapping normalized points x [k, 2] to u [k, 2], and the inlier mask; (None, None)
    when no 4-subset is usable or the final least squares is singular.

    ``scale`` = (fu, fv) turns normalized distances into pixels (threshold, collinearity test).
    All subsets are solved at once (a batch of 8 x 8 systems), in the same order as the C's loops.
    """
    x, u, scale = np.asarray(x, float), np.asarray(u, float), np.asarray(scale, float)
    idx = _subsets(len(x))
    if len(idx) == 0:
        return None, None
    px = x[idx] * scale                                                     # [s, 4, 2]
    ok = np.ones(len(idx), bool)
    for i, j, k in _TRIANGLES:  # twice each triangle's area
        a, b = px[:, j] - px[:, i], px[:, k] - px[:, i]
        ok &= np.abs(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]) >= min_cross_px2
    idx = idx[ok]
    if len(idx) == 0:
        return None, None
    A, b = _dlt_rows_batch(x[idx], u[idx])
    good = np.abs(np.linalg.det(A)) > 0.0  # where np.linalg.solve would not raise
    if not good.any():
        return None, None
    A, b = A[good], b[good]
    h = np.linalg.solve(A, b[..., None])[..., 0]
    H = np.concatenate([h, np.ones((len(h), 1))], axis=1).reshape(-1, 3, 3)
    counts = (_map_errors(H, x, u, scale) <= threshold_px ** 2).sum(axis=1)
    best = int(np.argmax(counts))                                           # the first with the most
    inl = _map_errors(H[best], x, u, scale) <= threshold_px ** 2
    A, b = _dlt_rows(x[inl], u[inl])
    h, _, rank, _ = np.linalg.lstsq(A, b, rcond=None)
    if rank < 8 or not np.all(np.isfinite(h)):
        return None, None
    return _as_matrix(h), inl


def fit_similarity(src: np.ndarray, dst: np.ndarray) -> tuple[complex, complex]:
    """Least-squares dst ~ a src + t in complex form (a = s e^{j theta}); (0, mean) for a single point."""
    z, w = src[:, 0] + 1j * src[:, 1], dst[:, 0] + 1j * dst[:, 1]
    zc, wc = z - z.mean(), w - w.mean()
    q = float(np.sum(np.abs(zc) ** 2))
    a = complex(np.sum(np.conj(zc) * wc) / q) if q > 0.0 else 0j
    return a, complex(w.mean() - a * z.mean())


def similarity(src: np.ndarray, dst: np.ndarray, threshold_px: float):
    """(A [2, 3], inlier mask) of dst ~ s R src + t, by every pair of points; (None, None) without a pair."""
    src, dst = np.asarray(src, float), np.asarray(dst, float)
    z, w = src[:, 0] + 1j * src[:, 1], dst[:, 0] + 1j * dst[:, 1]
    pairs = np.array(list(combinations(range(len(z)), 2)), dtype=int).reshape(-1, 2)
    pairs = pairs[z[pairs[:, 1]] != z[pairs[:, 0]]]
    if len(pairs) == 0:
        return None, None
    i, j = pairs[:, 0], pairs[:, 1]
    a = (w[j] - w[i]) / (z[j] - z[i])                                       # exact through points i and j
    err = np.abs(a[:, None] * (z[None, :] - z[i, None]) + w[i, None] - w[None, :]) ** 2
    inl = err <= threshold_px ** 2
    best = inl[int(np.argmax(inl.sum(axis=1)))]                             # the first with the most
    if not best.any():
        return None, None
    a, t = fit_similarity(src[best], dst[best])
    return np.array([[a.real, -a.imag, t.real], [a.imag, a.real, t.imag]]), best
