"""hf_robust.c's entry points against pyref/vision/robust_fit.py on constructed correspondences with known
outliers: the homography and the similarity by exhaustive RANSAC, and the least-squares similarity. Both
try every minimal sample in the same order, so the inlier sets must be equal and the models equal to
float rounding; each is also checked against the model the points were made with."""
import ctypes

import numpy as np
import pytest

from hoverfuse.firmware_c import prims_binding
from hoverfuse.pyref.vision import robust_fit

VP = ctypes.c_void_p
MIN_CROSS_PX2 = 16.0 ** 2  # (P/2)^2 px^2 for 32 px patches: pyref's collinearity rule
SCALE = (460.0, 460.0)  # focal lengths (px): normalized distances to pixels, as the visual yaw passes them


def ptr(a):
    return a.ctypes.data_as(VP)


def grid(k_side=3, half=0.3):
    """A k_side x k_side grid of normalized image points, as the visual yaw's patch centres."""
    g = np.linspace(-half, half, k_side)
    return np.array([(x, y) for y in g for x in g], float)


def apply_h(H, x):
    p = np.c_[x, np.ones(len(x))] @ H.T
    return p[:, :2] / p[:, 2:]


def c_homography(x, u, threshold_px, min_cross_px2):
    lib = prims_binding.library()
    xf, uf = np.ascontiguousarray(x, np.float32), np.ascontiguousarray(u, np.float32)
    scale, M, inl = np.array(SCALE, np.float32), np.empty(9, np.float32), np.zeros(len(x), np.uint8)
    n = lib.hf_robust_homography(ptr(xf), ptr(uf), len(x), ptr(scale), ctypes.c_float(threshold_px),
                                 ctypes.c_float(min_cross_px2), ptr(M), ptr(inl))
    return n, M.reshape(3, 3).astype(float), inl.astype(bool)


def c_similarity(src, dst, threshold):
    lib = prims_binding.library()
    s, d = np.ascontiguousarray(src, np.float32), np.ascontiguousarray(dst, np.float32)
    A, inl = np.empty(6, np.float32), np.zeros(len(src), np.uint8)
    n = lib.hf_robust_similarity(ptr(s), ptr(d), len(src), ctypes.c_float(threshold), ptr(A), ptr(inl))
    return n, A.reshape(2, 3).astype(float), inl.astype(bool)


def truth_homography(yaw):
    """A rotation about the optical axis with a little tilt (perspective terms) and a shift."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.02], [s, c, -0.01], [0.05, -0.03, 1.0]])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_homography_equals_pyrefs_and_the_truth(seed):
    """9 points, 2 made outliers, sub-pixel noise: the same inliers as pyref (the outliers out), M equal to
    pyref's H to float rounding, and to the true H to the noise's effect."""
    rng = np.random.default_rng(seed)
    x = grid()
    H = truth_homography(rng.uniform(-0.3, 0.3))
    u = apply_h(H, x) + rng.normal(0, 0.2 / SCALE[0], x.shape)  # 0.2 px noise
    bad = rng.choice(len(x), 2, replace=False)
    u[bad] += 30.0 / SCALE[0]  # 30 px off
    n, M, inl = c_homography(x, u, 2.0, MIN_CROSS_PX2)
    H_ref, inl_ref = robust_fit.homography(x, u, SCALE, 2.0, MIN_CROSS_PX2)
    assert H_ref is not None and n == int(inl_ref.sum()) == len(x) - 2
    assert np.array_equal(inl, inl_ref) and not inl[bad].any()
    # the C's float32 solve against pyref's float64: measured 1.2e-7 to 3.1e-7 over seeds 0-5
    np.testing.assert_allclose(M, H_ref, rtol=0, atol=3e-6)
    # the 0.2 px noise's effect on the fit: measured 1.1e-3 to 2.8e-3 over seeds 0-5
    np.testing.assert_allclose(M, H, rtol=0, atol=1e-2)


def test_homography_of_collinear_points_is_refused():
    """Every 4-subset with a collinear triple is skipped: points on a line give -1, as pyref gives None."""
    x = np.c_[np.linspace(-0.3, 0.3, 6), np.zeros(6)]
    n, _, _ = c_homography(x, x.copy(), 2.0, MIN_CROSS_PX2)
    assert n == -1 and robust_fit.homography(x, x.copy(), SCALE, 2.0, MIN_CROSS_PX2) == (None, None)


@pytest.mark.parametrize("seed", [3, 4])
def test_similarity_equals_pyrefs_and_the_truth(seed):
    """dst = s R src + t with one gross outlier: the same inliers as pyref, A equal to pyref's to float
    rounding, and the true scale and angle recovered."""
    rng = np.random.default_rng(seed)
    src = rng.uniform(-20, 20, (8, 2))
    ang, s, t = rng.uniform(-1, 1), rng.uniform(0.9, 1.1), rng.uniform(-5, 5, 2)
    R = s * np.array([[np.cos(ang), -np.sin(ang)], [np.sin(ang), np.cos(ang)]])
    dst = src @ R.T + t + rng.normal(0, 0.05, src.shape)
    dst[5] += (15.0, -12.0)
    n, A, inl = c_similarity(src, dst, 1.0)
    A_ref, inl_ref = robust_fit.similarity(src, dst, 1.0)
    assert n == int(inl_ref.sum()) == 7 and np.array_equal(inl, inl_ref) and not inl[5]
    # float32 against float64: measured 1.3e-7 to 1.1e-6 over seeds 3-7 (|src| up to 20)
    np.testing.assert_allclose(A, A_ref, rtol=0, atol=1e-5)
    # the 0.05 noise's effect on s R: measured 3.6e-4 to 1.3e-3 over seeds 3-7
    np.testing.assert_allclose(A[:, :2], R, rtol=0, atol=5e-3)


def test_least_squares_similarity_equals_pyrefs():
    """hf_robust_fit_similarity over a mask: pyref's fit_similarity over the same points."""
    rng = np.random.default_rng(5)
    src, dst = rng.uniform(-10, 10, (7, 2)), rng.uniform(-10, 10, (7, 2))
    mask = np.array([1, 1, 0, 1, 1, 0, 1], np.uint8)
    a, t = np.empty(2, np.float32), np.empty(2, np.float32)
    s32, d32 = np.ascontiguousarray(src, np.float32), np.ascontiguousarray(dst, np.float32)
    prims_binding.library().hf_robust_fit_similarity(ptr(s32), ptr(d32), 7, ptr(mask), ptr(a), ptr(t))
    a_ref, t_ref = robust_fit.fit_similarity(src[mask == 1], dst[mask == 1])
    # float32 sums against float64: measured 3e-8 (a) and 1.2e-7 (t)
    np.testing.assert_allclose(a, [a_ref.real, a_ref.imag], rtol=0, atol=3e-7)
    np.testing.assert_allclose(t, [t_ref.real, t_ref.imag], rtol=0, atol=1e-6)
