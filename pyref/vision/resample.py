"""Bicubic re-sampling of an image under an affine map, at exact coordinates.

Replaces ``cv2.warpAffine(img, A, (P, P), INTER_CUBIC | WARP_INVERSE_MAP)`` in the keyframe tracker:
OpenCV rounds every coordinate to 1/32 px and reads its weights from tables, which a C port would have to
copy bit for bit to agree. Here the weights are computed at the exact coordinate, with OpenCV's kernel
(Keys, a = -0.75) and the same weight formulas as firmware_c/visual/hf_warp.c, so both agree to float precision.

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
    f = np.asarray(f, dtype=np.float64)
    return np.moveaxis(_weights(f.ravel()).reshape((4,) + f.shape), 0, -1)


def _weights(f: np.ndarray) -> np.ndarray:
    """cubic_weights of a flat f as (4, n), tap-major (each tap's weights contiguous, as the sums read them);
    computed in place, each formula's operations in its written order (the comments), so the bits are those
    of the plain expressions."""
    a = CUBIC_A
    w = np.empty((4, len(f)))
    _horner(f + 1.0, (a, -5.0 * a, 8.0 * a, -4.0 * a), w[0])   # ((a x - 5a) x + 8a) x - 4a, x = f + 1
    _horner(f, (a + 2.0, -(a + 3.0), 0.0, 1.0), w[1])          # ((a + 2) x - (a + 3)) x x + 1, x = f
    _horner(1.0 - f, (a + 2.0, -(a + 3.0), 0.0, 1.0), w[2])    # the same, x = 1 - f
    np.subtract(1.0, w[0], out=w[3])
    w[3] -= w[1]
    w[3] -= w[2]
    return w


def _horner(x: np.ndarray, c: tuple, out: np.ndarray) -> None:
    """out = ((c0 x + c1) x + c2) x + c3 in place (an exact + 0 where c2 is 0: the final + 1 absorbs its sign)."""
    np.multiply(x, c[0], out=out)
    out += c[1]
    out *= x
    out += c[2]
    out *= x
    out += c[3]


def warp_cubic(img: np.ndarray, A: np.ndarray, P: int) -> np.ndarray:
    """(P, P) float64: img re-sampled bicubically at A [col, row, 1] for every output pixel (see above)."""
    return warp_cubic_many(img, np.asarray(A, dtype=np.float64).reshape(1, 2, 3), P)[0]


def warp_cubic_many(img: np.ndarray, A: np.ndarray, P: int) -> np.ndarray:
    """(n, P, P) float64: warp_cubic for each of the n maps A (n, 2, 3), in one vectorized pass.

    Why it is shaped so: a 64^2 window is only 4,096 pixels, so numpy's per-call overhead dominates; the x and
    y weights are computed in one pass, and the 16 taps of every pixel are read with one gather (a 4 x 4 table
    of flat offsets added to each pixel's top-left tap) instead of 16, converted to double once. The sums run
    in a fixed order: along x tap by tap, then the rows weighted in turn."""
    img = np.asarray(img)
    A = np.asarray(A, dtype=np.float64).reshape(-1, 2, 3)
    h, w = img.shape
    c, r = _grid(int(P))
    x = _clamp(A[:, 0, 0:1] * c + (A[:, 0, 1:2] * r + A[:, 0, 2:3]), w).ravel()  # the C's order
    y = _clamp(A[:, 1, 0:1] * c + (A[:, 1, 1:2] * r + A[:, 1, 2:3]), h).ravel()
    n = len(x)
    xy = np.concatenate([x, y])
    xy0 = np.floor(xy)
    wxy = _weights(xy - xy0)
    wx, wy = wxy[:, :n], wxy[:, n:]  # (4, N): tap j's weight of every pixel
    taps = _gather(img.ravel(), xy0[:n].astype(np.intp), xy0[n:].astype(np.intp), h, w)  # (4, 4, N): row, col
    taps = taps.astype(np.float64)  # converted once: the products below then run on contiguous doubles
    along = taps[:, 0] * wx[0]  # each tap row interpolated along x
    for j in range(1, 4):
        along += taps[:, j] * wx[j]
    out = along[0] * wy[0]
    for i in range(1, 4):
        out += along[i] * wy[i]
    return out.reshape(-1, P, P)


def _gather(flat: np.ndarray, x0: np.ndarray, y0: np.ndarray, h: int, w: int) -> np.ndarray:
    """The 4 x 4 taps around every (x0, y0), (4, 4, N), replicating the edge pixels outside the image."""
    if x0.min() >= 1 and x0.max() <= w - 3 and y0.min() >= 1 and y0.max() <= h - 3:  # all inside: no clip
        return flat[((y0 - 1) * w + (x0 - 1)) + _offsets(w)]
    cols = np.clip(x0 + _TAPS[:, None], 0, w - 1)      # (4, N) tap columns
    rows = np.clip(y0 + _TAPS[:, None], 0, h - 1) * w  # (4, N) tap row offsets
    return flat[rows[:, None, :] + cols[None, :, :]]


@lru_cache(maxsize=8)
def _offsets(w: int) -> np.ndarray:
    """(4, 4, 1) flat offsets of the taps from the top-left one, in an image of width w."""
    return (np.arange(4)[:, None] * w + np.arange(4)[None, :])[:, :, None].astype(np.intp)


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
