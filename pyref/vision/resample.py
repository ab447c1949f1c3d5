"""Bicubic re-sampling of an image under an affine map, at exact coordinates.

Replaces ``cv2.warpAffine(img, A, (P, P), INTER_CUBIC | WARP_INVERSE_MAP)`` in the keyframe tracker:
OpenCV rounds every coordinate to 1/32 px and reads its weights from tables, which a C port would have to
copy bit for bit to agree. Here the weights are computed at the exact coordinate, with OpenCV's kernel
(Keys, a = -0.75) and the same weight formulas as firmware_c/hf_warp.c, so both agree to float precision.

out[r, c] = sum_{i,j} w_i(fy) w_j(fx) img[y0 - 1 + i, x0 - 1 + j],
x = A[0,0] c + A[0,1] r + A[0,2],  y = A[1,0] c + A[1,1] r + A[1,2],  x0 = floor(x), fx = x - x0.

Taps outside the image take the nearest edge pixel (replicate). The tracker never relies on it (its
_in_view keeps the 4x4 footprint 2 px inside the frame); it only makes every input defined. For the
same reason coordinates are first clamped to [-2, size + 1] (which changes no finite result: beyond
that every tap is already the edge pixel), and a NaN coordinate counts as -2, as in the C.
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np

CUBIC_A = -0.75  # OpenCV's INTER_CUBIC kernel


def cubic_weights(f: np.ndarray) -> np.ndarray:
    """The 4 tap weights (..., 4) for fractional offsets f in [0, 1), OpenCV's interpolateCubic formulas
    (the last weight is 1 minus the others, so the weights sum to 1 and a constant stays constant)."""
    a = CUBIC_A
    f = np.asarray(f, dtype=np.float64)
    g = 1.0 - f
    w0 = ((a * (f + 1.0) - 5.0 * a) * (f + 1.0) + 8.0 * a) * (f + 1.0) - 4.0 * a
    w1 = ((a + 2.0) * f - (a + 3.0)) * f * f + 1.0
    w2 = ((a + 2.0) * g - (a + 3.0)) * g * g + 1.0
    return np.stack([w0, w1, w2, 1.0 - w0 - w1 - w2], axis=-1)


def warp_cubic(img: np.ndarray, A: np.ndarray, P: int) -> np.ndarray:
    """(P, P) float64: img re-sampled bicubically at A [col, row, 1] for every output pixel (see above)."""
    return warp_cubic_many(img, np.asarray(A, dtype=np.float64).reshape(1, 2, 3), P)[0]


def warp_cubic_many(img: np.ndarray, A: np.ndarray, P: int) -> np.ndarray:
    """(n, P, P) float64: warp_cubic for each of the n maps A (n, 2, 3), in one vectorized pass."""
    img = np.asarray(img)
    A = np.asarray(A, dtype=np.float64).reshape(-1, 2, 3)
    h, w = img.shape
    c, r = _grid(int(P))
    x = _clamp(A[:, 0, 0:1] * c + (A[:, 0, 1:2] * r + A[:, 0, 2:3]), w).ravel()  # the C's order
    y = _clamp(A[:, 1, 0:1] * c + (A[:, 1, 1:2] * r + A[:, 1, 2:3]), h).ravel()
    x0, y0 = np.floor(x), np.floor(y)
    wx, wy = cubic_weights(x - x0).T, cubic_weights(y - y0).T  # (4, N): tap j's weight of every pixel
    cols = np.clip(x0.astype(np.intp) + _TAPS[:, None], 0, w - 1)      # (4, N) tap columns
    rows = np.clip(y0.astype(np.intp) + _TAPS[:, None], 0, h - 1) * w  # (4, N) tap row offsets
    flat = img.ravel()
    out = np.zeros(x.shape)
    for i in range(4):
        along = flat[rows[i] + cols[0]] * wx[0]  # tap row i interpolated along x
        for j in range(1, 4):
            along += flat[rows[i] + cols[j]] * wx[j]
        out += along * wy[i]
    return out.reshape(-1, P, P)


_TAPS = np.arange(-1, 3)


@lru_cache(maxsize=8)
def _grid(P: int) -> tuple[np.ndarray, np.ndarray]:
    """Output columns and rows, flattened row-major (float64)."""
    r, c = np.mgrid[0:P, 0:P].astype(np.float64)
    return c.ravel(), r.ravel()


def _clamp(x: np.ndarray, size: int) -> np.ndarray:
    """x limited to [-2, size + 1], NaN to -2 (the C's !(x >= -2) test)."""
    x = np.where(x >= -2.0, x, -2.0)
    return np.where(x <= size + 1.0, x, size + 1.0)
