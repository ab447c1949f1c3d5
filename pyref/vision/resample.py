"""Bicubic re-sampling of an image under an affine map, OpenCV-style in integers, as the C does it.

Replaces ``cv2.warpAffine(img, A, (P, P), INTER_CUBIC | WARP_INVERSE_MAP)`` in the keyframe tracker, with
OpenCV's kernel (Keys, a = -0.75) and its kind of arithmetic: the map in fixed point, every coordinate's
fraction quantized to 2^-12 px (OpenCV: 1/32) and the tap weights read from a table of Q14 integers
(weight_table: cubic_weights at f = i / 4096, rounded, each row summing to 2^14 so a constant stays
constant). So the C (firmware_c/visual/hf_warp.c, which carries the same table) evaluates a pixel in exact
integer arithmetic, two 16-bit products an instruction on a Cortex-M4F, and gives this module's values
given the same map. For an 8-bit image:

Q = floor(2^20 A) (Q20, limited to +-2^30, NaN as -2^30),
X = Q[0,0] c + Q[0,1] r + Q[0,2],  Y = Q[1,0] c + Q[1,1] r + Q[1,2]   (exact integers, 2^-20 px),
x0 = X >> 20, fx = (X >> 8) & 4095 (the same for y);
s_i = sum_j W[fx, j] img[y0 - 1 + i, x0 - 1 + j]   (exact integers),
out[r, c] = floor(sum_i W[fy, i] s_i / 2^14) / 2^14.

Why 2^-20 and 2^-12: the tracker's maps are float32 in the C and float64 here, so their fixed-point
coefficients can differ by a unit, and a pixel whose coordinate lies that close to a table step is
re-sampled one step apart; both resolutions keep that well below the cross-check's bounds (at Q16 or with
a 1/256 px table the per-window peaks of C and pyref differ by more than 1e-3; here by about 2e-4, against
4e-5 with exact float coordinates). Taps outside the image take the nearest edge pixel (replicate). The
tracker never relies on it (its _in_view keeps the 4x4 footprint 2 px inside the frame); it only makes
every input defined. For the same reason coordinates are first clamped to [-2, size + 1] px (which changes
no finite result: beyond that every tap is already the edge pixel), as in the C. A float image (tests
only) is re-sampled with the same coordinates and weights in float64, without the floor.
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


FRAC_BITS = 12     # the weights tabulated every 2^-FRAC_BITS px
COORD_BITS = 20    # the map and the coordinates in Q20 (2^-20 px)
WEIGHT_BITS = 14   # the weights' fixed point: each table row sums to 2^WEIGHT_BITS


@lru_cache(maxsize=1)
def weight_table() -> np.ndarray:
    """(4096, 4) int64: the Q14 tap weights of f = i / 4096, cubic_weights rounded to nearest, the difference
    of the row's sum from 2^14 added to its largest weight (the first of equal ones). The C's table holds
    these numbers (tests/c/visual/test_warp_c.py compares them)."""
    n, one = 1 << FRAC_BITS, 1 << WEIGHT_BITS
    q = np.round(cubic_weights(np.arange(n) / n) * one).astype(np.int64)
    q[np.arange(n), np.argmax(q, axis=1)] += one - q.sum(axis=1)
    q.setflags(write=False)
    return q


def warp_cubic(img: np.ndarray, A: np.ndarray, P: int) -> np.ndarray:
    """(P, P) float64: img re-sampled bicubically at A [col, row, 1] for every output pixel (see above)."""
    return warp_cubic_many(img, np.asarray(A, dtype=np.float64).reshape(1, 2, 3), P)[0]


def warp_cubic_many(img: np.ndarray, A: np.ndarray, P: int) -> np.ndarray:
    """(n, P, P) float64: warp_cubic for each of the n maps A (n, 2, 3), in one vectorized pass.

    Why it is shaped so: a 64^2 window is only 4,096 pixels, so numpy's per-call overhead dominates; the 16
    taps of every pixel are read with one gather (a 4 x 4 table of flat offsets added to each pixel's top-left
    tap) instead of 16, and the weights with one table look-up per axis."""
    img = np.asarray(img)
    A = np.asarray(A, dtype=np.float64).reshape(-1, 2, 3)
    h, w = img.shape
    c, r = (v.astype(np.int64) for v in _grid(int(P)))
    Q = _fixed(A)
    X = _clamp(Q[:, 0, 0:1] * c + Q[:, 0, 1:2] * r + Q[:, 0, 2:3], w).ravel()  # Q20, exact integers
    Y = _clamp(Q[:, 1, 0:1] * c + Q[:, 1, 1:2] * r + Q[:, 1, 2:3], h).ravel()
    mask, tab, shift = (1 << FRAC_BITS) - 1, weight_table(), COORD_BITS - FRAC_BITS
    wx, wy = tab[(X >> shift) & mask].T, tab[(Y >> shift) & mask].T  # (4, N): tap j's weight of every pixel
    taps = _gather(img.ravel(), X >> COORD_BITS, Y >> COORD_BITS, h, w)  # (4, 4, N): row, col
    if np.issubdtype(taps.dtype, np.integer):  # exact integers, as the C
        along = (taps.astype(np.int64) * wx[None]).sum(axis=1)  # (4, N): each tap row along x
        out = ((along * wy).sum(axis=0) >> WEIGHT_BITS) / float(1 << WEIGHT_BITS)
    else:
        scale = 1.0 / (1 << WEIGHT_BITS)
        along = (taps.astype(np.float64) * (wx[None] * scale)).sum(axis=1)
        out = (along * (wy * scale)).sum(axis=0)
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


def _fixed(A: np.ndarray) -> np.ndarray:
    """The map in Q20 (int64): floor(2^20 a), limited to +-2^30, NaN as -2^30 (the C's fixed)."""
    a = np.asarray(A, dtype=np.float64) * float(1 << COORD_BITS)
    a = np.where(a >= -2.0 ** 30, a, -2.0 ** 30)
    return np.floor(np.where(a <= 2.0 ** 30, a, 2.0 ** 30)).astype(np.int64)


def _clamp(X: np.ndarray, size: int) -> np.ndarray:
    """Q20 coordinates limited to [-2, size + 1] px (the C's clamp_coordinate)."""
    return np.clip(X, -2 << COORD_BITS, (size + 1) << COORD_BITS)
