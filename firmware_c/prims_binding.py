"""ctypes access to the improved mode's reproducible primitives, for the tests: hf_warp (bicubic affine
re-sampling), hf_texture (key-window selection) and hf_camera (distortion both ways).

The functions live in the visual module's library: visual_binding.build, from visual/sources.mk.
"""
from __future__ import annotations

import ctypes
from functools import lru_cache
from pathlib import Path

import numpy as np

from hoverfuse.firmware_c.visual_binding import build, c_camera

HERE = Path(__file__).resolve().parent
MAX_WINDOWS = 16


@lru_cache(maxsize=None)
def library(extra_cflags: tuple[str, ...] = ()) -> ctypes.CDLL:
    """The visual module's library (visual/sources.mk, the same build as visual_binding.build)."""
    return ctypes.CDLL(str(build(extra_cflags)))


def _image(img) -> np.ndarray:
    a = np.asarray(img)
    if a.dtype != np.uint8 or a.ndim != 2:
        raise ValueError("expected a 2-D uint8 image")
    return a


def warp_cubic(img, A, P: int) -> np.ndarray:
    """hf_warp_cubic on a (possibly strided) uint8 image; (P, P) float32."""
    a = _image(img)
    if a.strides[1] != 1:
        a = np.ascontiguousarray(a)
    M = np.ascontiguousarray(np.asarray(A, dtype=np.float32).reshape(6))
    out = np.empty((P, P), np.float32)
    rc = library().hf_warp_cubic(a.ctypes.data_as(ctypes.c_void_p), a.shape[1], a.shape[0], a.strides[0],
                                 M.ctypes.data_as(ctypes.c_void_p), int(P), out.ctypes.data_as(ctypes.c_void_p))
    if rc != 0:
        raise ValueError(f"hf_warp_cubic returned {rc}")
    return out


def texture_select(img, P: int, n_windows: int, min_score: float, rel_score: float) -> np.ndarray:
    """hf_texture_select: (k, 2) int window corners (x, y); raises ValueError on the C's -1."""
    a = _image(img)
    if a.strides[1] != 1:
        a = np.ascontiguousarray(a)
    out = np.zeros((MAX_WINDOWS, 2), np.intc)
    n = library().hf_texture_select(a.ctypes.data_as(ctypes.c_void_p), a.shape[1], a.shape[0], a.strides[0],
                                    int(P), int(n_windows), ctypes.c_float(min_score), ctypes.c_float(rel_score),
                                    out.ctypes.data_as(ctypes.c_void_p))
    if n < 0:
        raise ValueError(f"hf_texture_select returned {n}")
    return out[:n].astype(np.int64)


def _map_points(fn, camera, points) -> np.ndarray:
    """fn(camera, a, b, &c, &d) of each row of points [k, 2] -> [k, 2] float32."""
    cam, c, d = c_camera(camera), ctypes.c_float(), ctypes.c_float()
    out = []
    for a, b in np.asarray(points, dtype=np.float32).reshape(-1, 2):
        fn(ctypes.byref(cam), ctypes.c_float(a), ctypes.c_float(b), ctypes.byref(c), ctypes.byref(d))
        out.append((c.value, d.value))
    return np.array(out, dtype=np.float32).reshape(-1, 2)


def camera_distort(camera, xn) -> np.ndarray:
    """hf_camera_distort of each row of xn [k, 2] (normalized) -> pixels [k, 2] float32."""
    return _map_points(library().hf_camera_distort, camera, xn)


def camera_normalize(camera, px) -> np.ndarray:
    """hf_camera_normalize of each row of px [k, 2] -> normalized [k, 2] float32."""
    return _map_points(library().hf_camera_normalize, camera, px)
