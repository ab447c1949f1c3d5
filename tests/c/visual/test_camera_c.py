"""The camera's forward map (normalized -> pixel): pyref's CameraModel.pixels (numpy) against
cv2.projectPoints / cv2.fisheye.distortPoints, the C's hf_camera_distort against both, and the round
trip through the inverse (CameraModel.normalized / hf_camera_normalize)."""
import cv2
import numpy as np
import pytest

from hoverfuse.firmware_c.prims_binding import camera_distort, camera_normalize
from hoverfuse.pyref.vision.camera import CameraModel

EUROC = CameraModel(752, 480, 458.654, 457.296, 367.215, 248.375,
                    distortion=(-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05))
EUROC_K3 = CameraModel(752, 480, 458.654, 457.296, 367.215, 248.375,
                       distortion=(-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05, 0.01))
TUMVI = CameraModel(512, 512, 190.978, 190.973, 254.932, 256.897, distortion_model="equidistant",
                    distortion=(0.0034823894, 0.0007150348, -0.0020532361, 0.0002029367))
STRONG_FISHEYE = CameraModel(752, 480, 300.0, 300.0, 376.0, 240.0, distortion_model="equidistant",
                             distortion=(0.02, -0.01, 0.005, -0.001))
CAMERAS = {"euroc": EUROC, "euroc_k3": EUROC_K3, "tumvi": TUMVI, "fisheye": STRONG_FISHEYE}


def image_points(cam, n, seed):
    """Pixels spread over the frame, inside the disk of radius 0.45 min(width, height) about the centre:
    the whole EuRoC frame but corners, and within ~75 deg of the axis for TUM VI's 190 deg fisheye (whose
    corners lie beyond the hemisphere, where the inverse is not defined)."""
    rng = np.random.default_rng(seed)
    r = 0.45 * min(cam.width, cam.height) * np.sqrt(rng.uniform(0, 1, n))
    a = rng.uniform(-np.pi, np.pi, n)
    px = np.column_stack([cam.cu + r * np.cos(a), cam.cv + r * np.sin(a)])
    wide = rng.uniform([0, 0], [cam.width - 1, cam.height - 1], (n, 2))
    return px if cam.distortion_model == "equidistant" else np.concatenate([px, wide])


def normalized_points(cam, n, seed):
    """Normalized points of image_points (through the inverse)."""
    return cam.normalized(image_points(cam, n, seed))


def opencv_pixels(cam, xn):
    K, d = cam.K, np.asarray(cam.distortion, dtype=float)
    if cam.distortion_model == "equidistant":
        return cv2.fisheye.distortPoints(xn.reshape(-1, 1, 2), K, d).reshape(-1, 2)
    obj = np.column_stack([xn, np.ones(len(xn))]).reshape(-1, 1, 3)
    return cv2.projectPoints(obj, np.zeros(3), np.zeros(3), K, d)[0].reshape(-1, 2)


@pytest.mark.parametrize("name", list(CAMERAS))
def test_pyref_pixels_equal_opencv(name):
    cam = CAMERAS[name]
    xn = normalized_points(cam, 500, seed=1)
    assert np.abs(cam.pixels(xn) - opencv_pixels(cam, xn)).max() < 1e-9


@pytest.mark.parametrize("name", list(CAMERAS))
def test_c_distort_equals_opencv_and_pyref_to_float_precision(name):
    cam = CAMERAS[name]
    xn = normalized_points(cam, 300, seed=2)
    c = camera_distort(cam, xn)
    ref = cam.pixels(xn.astype(np.float32).astype(np.float64))  # the C sees float inputs
    # float: |u| < 800 px (ulp 6e-5) over ~20 roundings; hf_trig_atan2 within 3 ulp
    assert np.abs(c - ref).max() < 1e-3
    assert np.abs(c - opencv_pixels(cam, xn)).max() < 2e-3


@pytest.mark.parametrize("name", list(CAMERAS))
def test_round_trips_through_the_inverse(name):
    cam = CAMERAS[name]
    px = image_points(cam, 200, seed=3)
    assert np.abs(cam.pixels(cam.normalized(px)) - px).max() < 1e-6
    assert np.abs(camera_distort(cam, camera_normalize(cam, px)) - px).max() < 5e-3


def test_pinhole_and_the_centre_and_non_finite_points():
    pin = CameraModel(752, 480, 458.0, 457.0, 367.0, 248.0)
    xn = np.array([[0.1, -0.2], [0.0, 0.0], [-0.5, 0.3]])
    expected = xn * [458.0, 457.0] + [367.0, 248.0]
    assert np.allclose(pin.pixels(xn), expected, rtol=0, atol=1e-12)
    assert np.allclose(camera_distort(pin, xn), expected, rtol=0, atol=1e-4)
    for cam in (EUROC, TUMVI):  # the optical axis maps to the principal point (fisheye: the r < 1e-8 branch)
        assert np.allclose(cam.pixels([[0.0, 0.0]]), [[cam.cu, cam.cv]], atol=1e-12)
        assert np.allclose(camera_distort(cam, [[0.0, 0.0]]), [[cam.cu, cam.cv]], atol=1e-4)
        out = cam.pixels([[np.nan, 0.1], [0.1, 0.2]])
        assert np.all(np.isnan(out[0])) and np.all(np.isfinite(out[1]))


def test_normalized_inverts_pixels_where_opencv_stops_early():
    """Why the keyframe tracker undistorts with CameraModel.normalized (the C's 20 fixed iterations): at
    EuRoC's corners cv2.undistortPoints' 5 iterations are tenths of a pixel off."""
    px = np.array([[x, y] for x in np.linspace(0, 751, 12) for y in np.linspace(0, 479, 8)])
    ours = EUROC.normalized(px)
    opencv = cv2.undistortPoints(px.reshape(-1, 1, 2), EUROC.K, np.asarray(EUROC.distortion)).reshape(-1, 2)
    assert np.abs(EUROC.pixels(ours) - px).max() < 1e-6
    assert np.abs(EUROC.pixels(opencv) - px).max() > 0.1
