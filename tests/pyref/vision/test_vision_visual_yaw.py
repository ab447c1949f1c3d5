"""Visual yaw (Algorithm 1) on rendered floors: mounting signs, accuracy, rejected frames, settings.

Views are rendered for a body pose: R_WC = R_WB R_BS, p_WC = p_WB + R_WB t_BS (752x480,
fu = fv = 458, (cu, cv) = (367, 248), ~1 m above the floor). Body yaw changes by a known dpsi.
"""
import math

import cv2
import numpy as np
import pytest

from hoverfuse.pyref.vision.camera import CameraModel
from hoverfuse.pyref.sim.render import load_texture
from hoverfuse.pyref.vision.visual_yaw import REASONS, VisualYaw, VisualYawSettings, YawMeasurement
from support.rotations import rx
from support.views import DOWN, EUROC_DISTORTION, MOUNTS, T_BS, body_R, make_camera, view


@pytest.fixture(scope="module")
def textures():
    return {name: load_texture(name) for name in ("brick", "grass", "gravel", "tiles")}


def measure(cam, a, b, settings=None, **kw) -> YawMeasurement:
    vy = VisualYaw(cam, settings)
    assert vy.process(a).reason == "first_frame"
    return vy.process(b, **kw)


# --------------------------------------------------------------------------- sign conventions
def test_image_rotation_direction_for_a_downward_camera(textures):
    """Body yaw +d (counter-clockwise seen from above): the camera turns by -d about its optical axis
    and the floor in the image turns by +d in (x right, y down) axes, i.e. clockwise on screen."""
    cam = make_camera(DOWN, t=(0.0, 0.0, 0.0))
    d = 0.05
    a, b = (view(textures["gravel"], cam, yaw, p=(0.3, -0.2, 1.0)) for yaw in (0.2, 0.2 + d))
    # independent of our code: OpenCV's phase correlation left and right of the principal point
    win = cv2.createHanningWindow((64, 64), cv2.CV_64F)
    (_, dy_right), _ = cv2.phaseCorrelate(a[216:280, 600:664].astype(float), b[216:280, 600:664].astype(float), win)
    (_, dy_left), _ = cv2.phaseCorrelate(a[216:280, 70:134].astype(float), b[216:280, 70:134].astype(float), win)
    r_right, r_left = 632 - 367 + 0.5, 102 - 367 + 0.5
    assert dy_right == pytest.approx(d * r_right, rel=0.05) and dy_right > 0  # right side moves down
    assert dy_left == pytest.approx(d * r_left, rel=0.05) and dy_left < 0     # left side moves up
    # the camera's own rotation about its optical axis is -d
    R_C1C2 = (body_R(0.2) @ DOWN).T @ (body_R(0.2 + d) @ DOWN)
    assert math.atan2(R_C1C2[1, 0] - R_C1C2[0, 1], R_C1C2[0, 0] + R_C1C2[1, 1]) == pytest.approx(-d)
    # and the measured body yaw change is +d
    m = measure(cam, a, b)
    assert m.valid and m.delta == pytest.approx(d, abs=1e-3)


@pytest.mark.parametrize("mount", list(MOUNTS))
@pytest.mark.parametrize("dpsi", [0.05, -0.05])
@pytest.mark.parametrize("tilt", [(0.0, 0.0), (math.radians(2), math.radians(-2))])
def test_mountings_give_the_body_yaw_change(textures, mount, dpsi, tilt):
    cam = make_camera(MOUNTS[mount])
    a = view(textures["brick"], cam, 0.3, *tilt, p=(0.3, -0.2, 1.0))
    b = view(textures["brick"], cam, 0.3 + dpsi, *tilt, p=(0.31, -0.195, 1.0))  # and 1 cm of drift
    m = measure(cam, a, b)
    assert m.valid and m.reason == "ok" and m.n_inliers >= 5
    assert m.delta == pytest.approx(dpsi, abs=2e-3)
    assert m.yaw == pytest.approx(dpsi, abs=2e-3)  # initial_yaw 0
    assert len(m.peaks) == 9 and np.all(m.peaks > 0.2)


@pytest.mark.parametrize("mode", ["paper", "similarity", "plane"])
@pytest.mark.parametrize("texture", ["grass", "gravel"])
def test_modes_and_textures(textures, mode, texture):
    rng = np.random.default_rng(1)
    for mount in ("down", "down_tilted"):
        cam = make_camera(MOUNTS[mount])
        for _ in range(2):
            dpsi, yaw = rng.uniform(-0.05, 0.05), rng.uniform(-3, 3)
            roll, pitch = rng.uniform(-0.035, 0.035, 2)
            p = np.r_[rng.uniform(-1, 1, 2), rng.uniform(0.8, 1.5)]
            a = view(textures[texture], cam, yaw, roll, pitch, p=p)
            b = view(textures[texture], cam, yaw + dpsi, roll, pitch, p=p + np.r_[rng.uniform(-0.02, 0.02, 2), 0])
            up = body_R(0.0, roll, pitch).T @ [0.0, 0.0, 1.0]  # world up in the body frame
            m = measure(cam, a, b, VisualYawSettings(mode=mode), up_body=up)
            assert m.valid and m.delta == pytest.approx(dpsi, abs=2e-3)


def test_paper_literal_settings_still_work(textures):
    """One pass, integer peaks, unweighted Eq. 11: coarser, but the same sign and scale."""
    literal = VisualYawSettings(refine=False, subpixel=False, lowpass=None, subpixel_method="foroosh")
    cam = make_camera(MOUNTS["down_turned_90"])
    for dpsi in (0.02, -0.03):
        a, b = view(textures["gravel"], cam, 1.0), view(textures["gravel"], cam, 1.0 + dpsi, p=(0.305, -0.2, 1.0))
        m = measure(cam, a, b, literal)
        assert m.valid and m.delta == pytest.approx(dpsi, abs=3e-3)


def test_plane_mode_removes_translation_leakage_of_a_tilted_mount(textures):
    """With the floor normal off the optical axis, translation leaks into the 2x2 reading (Eq. 8)."""
    cam = make_camera(MOUNTS["down_tilted"])
    rng = np.random.default_rng(2)
    err = {"paper": [], "plane": []}
    for _ in range(6):
        yaw, p = rng.uniform(-3, 3), np.r_[rng.uniform(-1, 1, 2), 1.0]
        v = rng.normal(size=2)
        a = view(textures["gravel"], cam, yaw, p=p)
        b = view(textures["gravel"], cam, yaw, p=p + np.r_[0.03 * v / np.linalg.norm(v), 0.0])  # 3 cm, no turn
        for mode in err:
            err[mode].append(abs(measure(cam, a, b, VisualYawSettings(mode=mode)).delta))
    assert max(err["plane"]) < 1e-3
    assert np.mean(err["plane"]) < 0.7 * np.mean(err["paper"])


@pytest.mark.parametrize("model, coeffs", [("radial-tangential", EUROC_DISTORTION),
                                           ("equidistant", (0.02, -0.01, 0.005, -0.001))])
def test_distorted_camera_points_are_undistorted(textures, model, coeffs):
    """Frames of a distorted camera, synthesized by sampling a wide pinhole render."""
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = DOWN, T_BS
    cam = CameraModel(752, 480, 458.0, 458.0, 367.0, 248.0, T_BS=T, distortion_model=model, distortion=coeffs)
    wide = make_camera(DOWN, width=1400, height=1000, cu=367.0 + 324, cv=248.0 + 260)
    u, v = np.meshgrid(np.arange(752, dtype=np.float64), np.arange(480, dtype=np.float64))
    pts = np.stack([u.ravel(), v.ravel()], axis=1).reshape(-1, 1, 2)
    D = np.array(coeffs)
    if model == "equidistant":
        und = cv2.fisheye.undistortPoints(pts, cam.K, D, P=cam.K)
    else:
        crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 1e-9)
        und = cv2.undistortPoints(pts, cam.K, D, R=None, P=cam.K, criteria=crit)
    und = und.reshape(480, 752, 2)
    mx, my = (und[..., 0] + 324).astype(np.float32), (und[..., 1] + 260).astype(np.float32)
    assert mx.min() > 0 and my.min() > 0 and mx.max() < 1399 and my.max() < 999

    def distorted(yaw, p):
        return cv2.remap(view(textures["gravel"], cam, yaw, p=p, render_cam=wide), mx, my, cv2.INTER_LINEAR)

    pinhole = make_camera(DOWN)  # the same frames read as if undistorted
    err_aware, err_ignored = [], []
    for dpsi in (0.04, -0.03, 0.02):
        a, b = distorted(0.1, (0.2, 0.1, 1.0)), distorted(0.1 + dpsi, (0.22, 0.09, 1.0))  # and 2 cm drift
        m = measure(cam, a, b)
        assert m.valid
        err_aware.append(abs(m.delta - dpsi))
        m = measure(pinhole, a, b)
        err_ignored.append(abs(m.delta - dpsi) if m.valid else np.inf)
    assert max(err_aware) < 5e-4 and max(err_ignored) > 3 * max(err_aware)


# ------------------------------------------------------------------------------------- sequences
@pytest.mark.parametrize("mount", ["down", "down_turned_90"])
def test_accumulated_yaw_over_a_rendered_sequence(textures, mount):
    cam = make_camera(MOUNTS[mount])
    vy = VisualYaw(cam, initial_yaw=0.5)
    errors = []
    for i in range(21):  # 20 steps of 0.02 rad, with wobble (<= 1.5 deg) and drift (6 cm)
        yaw = 0.5 + 0.02 * i
        img = view(textures["gravel"], cam, yaw, math.radians(1.5) * math.sin(i / 3),
                   math.radians(-1.0) * math.cos(i / 4), p=(0.2 + 0.003 * i, -0.1 + 0.002 * i, 1.0 + 0.002 * i))
        m = vy.process(img)
        if i == 0:
            assert m.reason == "first_frame" and not m.valid and math.isnan(m.yaw)
            continue
        assert m.valid
        errors.append(m.yaw - yaw)
    assert abs(errors[-1]) < 3e-3 and max(map(abs, errors)) < 3e-3
    assert vy.counts["ok"] == 20 and vy.counts["first_frame"] == 1


def test_rejected_frames_are_skipped_and_the_chain_continues(textures):
    cam = make_camera(DOWN)
    tex = textures["gravel"]
    vy = VisualYaw(cam, initial_yaw=1.0)
    assert vy.process(view(tex, cam, 1.0)).reason == "first_frame"
    m = vy.process(view(tex, cam, 1.02))
    assert m.valid and m.yaw == pytest.approx(1.02, abs=1e-3)
    bad = {"dark": np.zeros((480, 752), np.uint8), "saturated": np.full((480, 752), 255, np.uint8),
           "textureless": np.full((480, 752), 128, np.uint8), "no_image": None}
    for reason, img in bad.items():
        m = vy.process(img)
        assert not m.valid and m.reason == reason and math.isnan(m.yaw) and math.isnan(m.delta)
        assert vy.yaw == pytest.approx(1.02, abs=1e-3)  # no measurement, the state is untouched
    # the body kept turning during the gap: the next frame registers against the last good one
    m = vy.process(view(tex, cam, 1.06))
    assert m.valid and m.delta == pytest.approx(0.04, abs=1.5e-3) and m.yaw == pytest.approx(1.06, abs=2e-3)
    assert {r: vy.counts[r] for r in bad} == {r: 1 for r in bad}
    assert vy.counts["ok"] == 2 and set(vy.counts) == set(REASONS)


def test_weak_texture_gives_a_reason_not_a_wrong_yaw(textures):
    cam = make_camera(DOWN)
    rng = np.random.default_rng(3)
    vy = VisualYaw(cam)
    good = [view(textures["gravel"], cam, 0.02 * i) for i in range(4)]
    assert vy.process(good[0]).reason == "first_frame"
    assert vy.process(good[1]).valid
    # low-texture tiles under sensor noise (std 3): passes the frame gates, but not registration
    weak = view(textures["tiles"], cam, 0.04, noise=3.0, rng=rng)
    assert weak.std() > 2.0
    m = vy.process(weak, fallback_yaw=5.0)
    assert not m.valid and m.reason in ("weak_peaks", "too_few_inliers", "homography_failed")
    assert math.isnan(m.yaw) and vy.yaw == 5.0  # chain broken: re-anchored to the caller's yaw
    # the next good frame cannot register against the weak one either; without a fallback the
    # yaw keeps its value, and the frame after that registers normally
    m = vy.process(good[2])
    assert not m.valid and vy.yaw == 5.0
    m = vy.process(good[3])
    assert m.valid and m.yaw == pytest.approx(5.02, abs=1e-3)


def test_unrelated_noise_frames_never_give_a_yaw():
    cam = make_camera(DOWN)
    rng = np.random.default_rng(4)
    vy = VisualYaw(cam)
    for _ in range(40):
        assert not vy.process(np.clip(128 + rng.normal(0, 3, (480, 752)), 0, 255).astype(np.uint8)).valid
    assert vy.counts["ok"] == 0 and vy.counts["weak_peaks"] + vy.counts["too_few_inliers"] >= 38


# ------------------------------------------------------------------------------- API and settings
def test_grid_inputs_and_reset(textures):
    cam = make_camera(DOWN)
    vy = VisualYaw(cam)
    np.testing.assert_allclose(np.unique(vy.centres[:, 0]), [31.5, 375.5, 719.5])  # margin 0: full width
    np.testing.assert_allclose(np.unique(vy.centres[:, 1]), [31.5, 239.5, 447.5])
    narrow = VisualYaw(cam, VisualYawSettings(margin_px=100, grid=(4, 2)))
    assert len(narrow.centres) == 8 and narrow.centres[:, 0].min() == 131.5
    a, b = view(textures["grass"], cam, 0.0), view(textures["grass"], cam, 0.03)
    m_grey = measure(cam, a, b)
    m_bgr = measure(cam, cv2.cvtColor(a, cv2.COLOR_GRAY2BGR), cv2.cvtColor(b, cv2.COLOR_GRAY2BGR))
    m_u16 = measure(cam, a.astype(np.uint16) * 257, b.astype(np.uint16) * 257)
    m_float = measure(cam, a.astype(np.float32), b.astype(np.float32))
    assert m_grey.delta == pytest.approx(m_bgr.delta, abs=1e-6) == pytest.approx(m_float.delta, abs=1e-6)
    assert m_u16.delta == pytest.approx(m_grey.delta, abs=1e-4)
    with pytest.raises(ValueError, match="image is"):
        vy.process(np.zeros((240, 376), np.uint8))
    vy.process(a)
    vy.reset(yaw=2.0)
    assert vy.process(b).reason == "first_frame" and vy.yaw == 2.0
    buf = a.copy()  # a caller reusing its frame buffer must not corrupt the reference
    vy2 = VisualYaw(cam)
    vy2.process(buf)
    buf[:] = b
    assert vy2.process(buf).delta == pytest.approx(0.03, abs=1.5e-3)


@pytest.mark.parametrize("bad", [dict(patch_size=48), dict(patch_size=4), dict(grid=(1, 3)), dict(grid=(3,)),
                                 dict(margin_px=-1), dict(subpixel_method="spline"), dict(lowpass=0.0),
                                 dict(ransac_threshold_px=0.0), dict(min_inliers=3), dict(min_inliers=10),
                                 dict(min_peak=1.0), dict(min_peak_ratio=0.9), dict(dark_mean=250.0),
                                 dict(min_std=-1.0), dict(max_scale_change=0.0), dict(max_perspective=0.0),
                                 dict(hover_check_px=0.0), dict(mode="orb")])
def test_settings_validation(bad):
    with pytest.raises(ValueError):
        VisualYawSettings(**bad).validate()
    with pytest.raises(ValueError):
        VisualYaw(make_camera(DOWN), VisualYawSettings(**bad))


def test_camera_checks():
    with pytest.raises(ValueError, match="optical axis"):
        VisualYaw(make_camera(rx(math.pi / 2)))  # looking along body y: no yaw from it
    with pytest.raises(ValueError, match="do not fit"):
        VisualYaw(make_camera(DOWN), VisualYawSettings(patch_size=512))
    assert VisualYawSettings().validate().patch_size == 64
