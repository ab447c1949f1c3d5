"""Texture-chosen key windows for the improved mode, computed so a float C (firmware_c/visual/hf_texture.c) makes
the same choice.

Candidates sit on a half-window grid; each is scored by the smaller eigenvalue of the structure tensor
(Shi-Tomasi: high only with gradients in two directions, so a lone grout line or a uniform tile scores
low) of the 2x-downsampled image around its centre, and the best are taken greedily with a minimum spacing
that shrinks until enough windows are found.

It is the computation OpenCV did before (INTER_AREA 2x resize, Sobel ksize 3 scale 1/8, boxFilter of
(P/2, P/2) with its default anchor and BORDER_REFLECT_101), carried out so every step is reproducible:
- for an 8-bit (integer-valued) image everything up to the box sums is integer arithmetic, exact here in
  float64 and in the C in int32/int64: 2x2 block sums q (the means times 4), Sobel of q (the gradient times
  32), products and box sums. Only then are the three tensor entries rounded to float32, and the eigenvalue
  and the thresholds are evaluated in float32 with the C's operations in the C's order, so the scores are
  bit-identical;
- the order is stable: score descending, ties by candidate index (row-major over the grid);
- the spacing is float32 arithmetic on exact integer distances.
A 2x2 block mean is INTER_AREA's result for even sizes; for an odd width or height the last column or row
is dropped (OpenCV would then blend unevenly).
"""
from __future__ import annotations

import numpy as np

F = np.float32


def candidates(width: int, height: int, P: int) -> np.ndarray:
    """(n, 2) int window corners (x, y), row-major: a half-window grid P/4 clear of the border."""
    margin = P // 4
    xs = np.arange(margin, width - P - margin + 1, P // 2)
    ys = np.arange(margin, height - P - margin + 1, P // 2)
    return np.array([(x, y) for y in ys for x in xs], dtype=np.int64).reshape(-1, 2)


def half_sums(img: np.ndarray) -> np.ndarray:
    """2x2 block sums (H//2, W//2) in float64 (4x INTER_AREA's 2x downsample)."""
    a = np.asarray(img, dtype=np.float64)
    h, w = a.shape[0] // 2 * 2, a.shape[1] // 2 * 2
    a = a[:h, :w]
    return a[0::2, 0::2] + a[0::2, 1::2] + a[1::2, 0::2] + a[1::2, 1::2]


def sobel(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unscaled 3x3 Sobel x and y of q with reflect-101 borders (cv2.Sobel ksize 3, scale 1)."""
    p = np.pad(q, 1, mode="reflect")  # numpy's "reflect" is OpenCV's BORDER_REFLECT_101
    h, w = q.shape
    dx = p[:, 2:] - p[:, :-2]                       # (h + 2, w)
    gx = dx[0:h] + 2.0 * dx[1:h + 1] + dx[2:h + 2]
    sy = p[:, 0:w] + 2.0 * p[:, 1:w + 1] + p[:, 2:w + 2]  # (h + 2, w)
    gy = sy[2:h + 2] - sy[0:h]
    return gx, gy


def box_sums_at(m: np.ndarray, k: int, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """Sum of m over the k x k box of cv2.boxFilter's default anchor (k // 2) at each (rows, cols): rows
    r - k//2 .. r - k//2 + k - 1, reflect-101 beyond the border; float64, exact for integer values."""
    a = k // 2
    p = np.pad(m, ((a, k - a), (a, k - a)), mode="reflect")
    s = np.zeros((p.shape[0] + 1, p.shape[1] + 1))
    s[1:, 1:] = p.cumsum(0).cumsum(1)  # integral image (exact: integers far below 2^53)
    return s[rows + k, cols + k] - s[rows, cols + k] - s[rows + k, cols] + s[rows, cols]


def min_eigenvalue(a, b, c):
    """Smaller eigenvalue of [[a, b], [b, c]] in float32, the C's expression term by term."""
    a, b, c = F(a), F(b), F(c)
    d = a - c
    return F(0.5) * (a + c) - np.sqrt(F(0.25) * (d * d) + b * b)


def scores(img: np.ndarray, P: int, cand: np.ndarray) -> np.ndarray:
    """Shi-Tomasi score (float32) of each candidate: the mean structure tensor of the half-resolution
    gradients (grey / half-pixel, Sobel scale 1/8) over the k = P/2 box at the window's centre."""
    q = half_sums(img)
    gx, gy = sobel(q)
    k = P // 2
    cx = np.clip((cand[:, 0] + P // 2) // 2, 0, q.shape[1] - 1)
    cy = np.clip((cand[:, 1] + P // 2) // 2, 0, q.shape[0] - 1)
    sums = [box_sums_at(m, k, cy, cx) for m in (gx * gx, gx * gy, gy * gy)]
    scale = F(1.0) / F(1024 * k * k)  # (gradient * 32)^2 summed over k^2 pixels -> mean of gradient^2
    a, b, c = (s.astype(np.float32) * scale for s in sums)
    return min_eigenvalue(a, b, c)


def spaced(order: np.ndarray, cand: np.ndarray, n_windows: int, width: int, height: int, P: int) -> list[int]:
    """Greedy choice along `order`: a candidate joins if it is at least `spacing` from every chosen one;
    the spacing starts at 0.4 diag / sqrt(n) and shrinks by 0.7 while windows are missing (>= P/2)."""
    chosen: list[int] = []
    spacing = F(0.4) * np.sqrt(F(width * width + height * height)) / np.sqrt(F(n_windows))
    while len(chosen) < n_windows and spacing >= F(P / 2):
        for i in order:
            if len(chosen) >= n_windows:
                break
            if i in chosen:
                continue
            d = cand[chosen] - cand[i]
            if np.all(np.sqrt((d * d).sum(axis=1).astype(np.float32)) >= spacing):
                chosen.append(int(i))
        spacing = F(spacing * F(0.7))
    return chosen


def select_windows(img: np.ndarray, P: int, n_windows: int, min_score: float, rel_score: float) -> np.ndarray:
    """Window corners (k, 2) int (x, y), k <= n_windows, best-textured first, spread by a minimum spacing;
    only candidates scoring >= max(min_score, rel_score * best)."""
    h, w = np.asarray(img).shape
    cand = candidates(w, h, P)
    if len(cand) == 0 or n_windows <= 0:
        return np.zeros((0, 2), np.int64)
    sc = scores(img, P, cand)
    order = np.argsort(-sc, kind="stable")
    thr = max(F(min_score), F(rel_score) * sc.max())
    order = order[sc[order] >= thr]
    chosen = spaced(order, cand, n_windows, w, h, P)
    return cand[chosen] if chosen else np.zeros((0, 2), np.int64)
