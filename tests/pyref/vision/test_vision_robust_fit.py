"""pyref's deterministic robust fits and undistortion against independent computations (OpenCV)."""
import cv2
import numpy as np
import pytest

from hoverfuse.pyref.vision import robust_fit
from hoverfuse.pyref.vision.camera import CameraModel


def test_homography_recovers_a_known_map_and_rejects_outliers():
    rng = np.random.default_rng(0)
    H = np.array([[0.99, -0.05, 0.01], [0.05, 0.99, -0.02], [0.01, -0.02, 1.0]])
    g = np.linspace(-0.7, 0.7, 3)
    x = np.array([(a, b) for b in g for a in g]) + rng.normal(0, 0.01, (9, 2))
    u = np.c_[x, np.ones(9)] @ H.T
    u = u[:, :2] / u[:, 2:]
    u[4] += 0.05                      # one outlier (~23 px at f = 458)
    M, inl = robust_fit.homography(x, u, (458.0, 458.0), 1.0, 32.0 ** 2)
    assert inl.tolist() == [True] * 4 + [False] + [True] * 4
    np.testing.assert_allclose(M, H, atol=1e-9)
    # OpenCV on the same points (pixels) agrees
    K = np.array([[458.0, 0, 367.0], [0, 458.0, 248.0], [0, 0, 1]])
    px = lambda p: p * 458.0 + [367.0, 248.0]  # noqa: E731
    Hcv, mask = cv2.findHomography(px(x), px(u), cv2.RANSAC, 1.0)
    Mcv = np.linalg.inv(K) @ Hcv @ K
    np.testing.assert_allclose(Mcv / Mcv[2, 2], H, atol=1e-6)
    assert mask.ravel().tolist() == inl.astype(int).tolist()


def test_homography_skips_collinear_subsets_and_fails_without_a_usable_one():
    x = np.array([[0.0, 0.0], [0.3, 0.0], [0.6, 0.0], [0.9, 0.001]])
    assert robust_fit.homography(x, x, (458.0, 458.0), 1.0, 32.0 ** 2) == (None, None)


def test_similarity_by_pairs():
    rng = np.random.default_rng(1)
    src = rng.uniform(0, 700, (9, 2))
    a, t = 1.01 * np.exp(0.05j), 3.0 - 2.0j
    w = a * (src[:, 0] + 1j * src[:, 1]) + t
    dst = np.c_[w.real, w.imag]
    dst[2] += 10.0
    A, inl = robust_fit.similarity(src, dst, 3.0)
    assert inl.sum() == 8 and not inl[2]
    np.testing.assert_allclose(A, [[a.real, -a.imag, t.real], [a.imag, a.real, t.imag]], atol=1e-9)


@pytest.mark.parametrize("model, coeffs", [("radial-tangential", (-0.28340811, 0.07395907, 0.00019359, 1.76e-05)),
                                           ("radial-tangential", (-0.2, 0.05, 0.001, -0.001, 0.01)),
                                           ("equidistant", (0.02, -0.01, 0.005, -0.001))])
def test_normalized_points_match_opencv(model, coeffs):
    cam = CameraModel(752, 480, 458.0, 457.0, 367.0, 248.0, distortion_model=model, distortion=coeffs)
    u, v = np.meshgrid(np.linspace(0, 751, 9), np.linspace(0, 479, 7))
    pts = np.c_[u.ravel(), v.ravel()]
    D = np.array(coeffs)
    if model == "equidistant":
        ref = cv2.fisheye.undistortPoints(pts.reshape(-1, 1, 2), cam.K, D).reshape(-1, 2)
    else:
        crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-15)
        ref = cv2.undistortPoints(pts.reshape(-1, 1, 2), cam.K, D, criteria=crit).reshape(-1, 2)
    np.testing.assert_allclose(cam.normalized(pts), ref, atol=2e-6)  # 1e-3 px
