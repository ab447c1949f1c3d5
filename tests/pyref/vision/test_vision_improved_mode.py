"""Visual yaw, mode "improved": IMU levelling, keyframes, poor floors, per-frame sigma.

Synthetic correspondences are projected by plain pinhole geometry written out here; rendered views
use the floor renderer (752x480, fu = fv = 458, ~1 m above the floor).
"""
import math

import numpy as np
import pytest

from hoverfuse.pyref.datasets import asl
from hoverfuse.pyref.evaluation import metrics as mt
from hoverfuse.pyref.vision.levelling import fit_similarity, level, robust_fit, tilt_from_up, tilt_matrix
from hoverfuse.pyref.app.fusion import RunConfig, run
from hoverfuse.pyref.sim.render import load_texture
from hoverfuse.pyref.sim.simulator import simulate
from hoverfuse.pyref.vision.visual_yaw import VisualYaw, VisualYawSettings
from support.rotations import rx
from support.views import DOWN, MPT, body_R, make_camera, quat_of, view


# ------------------------------------------------------------------------------ levelling
def project(cam, R_WB, p_WB, X):
    """Floor points X (n, 3) -> normalized camera coordinates, by the camera's pose."""
    R_WC = R_WB @ cam.R_BS
    c = p_WB + R_WB @ cam.T_BS[:3, 3]
    Xc = (X - c) @ R_WC  # rows: R_WC^T (X - c)
    return Xc[:, :2] / Xc[:, 2:]


def test_levelling_recovers_the_exact_yaw_under_tilt():
    rng = np.random.default_rng(0)
    cam = make_camera(rx(math.radians(3)) @ DOWN)  # also a mounting a few degrees off body -z
    for _ in range(5):
        ya, yb = rng.uniform(-3, 3, 2)
        (ra, pa), (rb, pb) = rng.uniform(-0.1, 0.1, (2, 2))  # up to ~6 deg of roll and pitch
        pos_a, pos_b = np.r_[rng.uniform(-1, 1, 2), 1.0], np.r_[rng.uniform(-1, 1, 2), 1.1]
        Ra, Rb = body_R(ya, ra, pa), body_R(yb, rb, pb)
        X = np.c_[pos_a[:2] + rng.uniform(-0.3, 0.3, (9, 2)), np.zeros(9)]
        xa, xb = project(cam, Ra, pos_a, X), project(cam, Rb, pos_b, X)
        sim = fit_similarity(level(xa, cam.R_BS, tilt_matrix(Ra)), level(xb, cam.R_BS, tilt_matrix(Rb)))
        assert math.remainder(-sim.beta - (yb - ya), 2 * math.pi) == pytest.approx(0.0, abs=1e-9)
        h_a, h_b = ((p + R @ cam.T_BS[:3, 3])[2] for p, R in ((pos_a, Ra), (pos_b, Rb)))
        assert sim.s == pytest.approx(h_a / h_b, abs=1e-9)  # the cameras' height ratio
        # the up vector alone levels too, but its minimal tilt differs from Ry Rx by a yaw of O(roll pitch)
        up = [R.T @ [0.0, 0.0, 1.0] for R in (Ra, Rb)]
        sim_up = fit_similarity(level(xa, cam.R_BS, tilt_from_up(up[0])), level(xb, cam.R_BS, tilt_from_up(up[1])))
        assert abs(math.remainder(-sim_up.beta - (yb - ya), 2 * math.pi)) < 0.01
        # neglecting the tilt (the paper's assumption) errs by much more
        unlev = fit_similarity(level(xa, cam.R_BS, np.eye(3)), level(xb, cam.R_BS, np.eye(3)))
        assert abs(math.remainder(-unlev.beta - (yb - ya), 2 * math.pi)) > 1e-3


def test_robust_fit_rejects_outliers_and_reports_the_rotation_error():
    rng = np.random.default_rng(1)
    a = rng.uniform(-0.8, 0.8, (9, 2))
    beta, sig = 0.3, 1e-3
    c, s = math.cos(beta), math.sin(beta)
    b = 1.02 * a @ np.array([[c, s], [-s, c]]) + [0.1, -0.05] + rng.normal(0, sig, a.shape)
    b[4] += 0.2  # a wrong peak
    fit = robust_fit(a, b, threshold=5 * sig, min_inliers=3, sigma_floor=0.0)
    assert not fit.inliers[4] and fit.inliers.sum() == 8
    assert fit.sim.beta == pytest.approx(beta, abs=4 * fit.sigma_beta)
    # the reported standard error matches the scatter over many noise draws
    betas = [robust_fit(a, 1.02 * a @ np.array([[c, s], [-s, c]]) + rng.normal(0, sig, a.shape), 5 * sig, 3,
                        0.0).sim.beta for _ in range(300)]
    assert np.std(betas) == pytest.approx(fit.sigma_beta, rel=0.35)


# ------------------------------------------------------------------------------ rendered sequences
@pytest.fixture(scope="module")
def textures():
    return {name: load_texture(name, MPT) for name in ("gravel", "tiles")}


def test_keyframe_switching_keeps_the_yaw_continuous(textures):
    """A drift of 2 cm per frame moves the key windows out of view: several switches, no jump."""
    cam = make_camera()
    vy = VisualYaw(cam, VisualYawSettings(mode="improved"), initial_yaw=0.4)
    errors, switches, steps = [], 0, []
    for i in range(40):
        yaw, roll, pitch = 0.4 + 0.015 * i, 0.03 * math.sin(i / 4), -0.02 * math.cos(i / 5)
        R = body_R(yaw, roll, pitch)
        m = vy.process(view(textures["gravel"], cam, yaw, roll, pitch, p=(0.02 * i, -0.01 * i, 1.0)),
                       attitude=quat_of(R))
        if i == 0:
            assert m.reason == "first_frame"
            continue
        assert m.valid and m.sigma > 0
        errors.append(m.yaw - yaw)
        steps.append(m.delta)
        switches += m.keyframe_switched
    assert switches >= 3
    assert max(map(abs, errors)) < 1e-3
    np.testing.assert_allclose(steps, 0.015, atol=5e-4)  # each step, including across switches


def test_low_texture_floor_gives_skips_not_wrong_yaw(textures):
    """Half a metre above large tiles: mostly one uniform tile and a grout line in view."""
    cam = make_camera()
    rng = np.random.default_rng(5)
    vy = VisualYaw(cam, VisualYawSettings(mode="improved"))
    valid, skipped = 0, 0
    for i in range(30):
        yaw = 0.01 * i
        p = (0.05 + 0.004 * i, 0.1 + 0.003 * i, 0.5)
        m = vy.process(view(textures["tiles"], cam, yaw, p=p, noise=2.0, rng=rng), attitude=quat_of(body_R(yaw)))
        if m.valid:
            valid += 1
            assert abs(m.yaw - yaw) < 0.01
        elif m.reason != "first_frame":
            skipped += 1
    assert skipped >= 10
    assert vy.counts["ok"] == valid


# ------------------------------------------------------------------------------ simulated flights
def replay(seq, mode):
    """Visual yaw of every frame with the ground-truth attitude; errors after the first offset."""
    s = asl.read_sequence(seq)
    q_gt, _ = mt.interpolate_groundtruth(s.groundtruth.t_ns, s.groundtruth.q, s.cam.t_ns)
    psi = np.unwrap(mt.euler_from_quat(q_gt)[:, 2])
    vy = VisualYaw(s.cam.camera, VisualYawSettings(mode=mode))
    ys = []
    for i in range(len(s.cam.t_ns)):
        m = vy.process(asl.load_frame(s.cam, i), attitude=q_gt[i], up_body=None)
        ys.append(m.yaw if m.valid else np.nan)
    ys = np.array(ys)
    ok = ~np.isnan(ys)
    e = ys[ok] - psi[ok]
    return e - e[0], ys[ok]


@pytest.fixture(scope="module")
def short_hover(tmp_path_factory):
    return simulate(tmp_path_factory.mktemp("imp") / "hover", duration=8.0, seed=4)


def test_improved_beats_the_paper_mode_on_a_simulated_hover(short_hover):
    e_imp, _ = replay(short_hover, "improved")
    e_pap, _ = replay(short_hover, "paper")
    rmse = lambda e: float(np.sqrt(np.mean(e ** 2)))  # noqa: E731
    assert len(e_imp) == len(e_pap) == 159
    assert rmse(e_imp) < 1e-3
    assert rmse(e_imp) * 3 < rmse(e_pap)


def test_spin_across_the_wrap_has_no_jump(tmp_path):
    seq = simulate(tmp_path / "spin", duration=7.0, seed=2, scenario="spin")
    e, ys = replay(seq, "improved")
    assert ys.max() - ys.min() > 2.5 and ys.max() > math.pi  # unwrapped, past +pi
    assert np.abs(e).max() < 3e-3


def test_pipeline_improved_mode(short_hover, tmp_path):
    summary = run(short_hover, tmp_path, RunConfig(visual_mode="improved", backend="python", progress=False))
    # all but two: the first keyframe waits a frame for the filter's tilt (fusion.LEVEL_TILT_SIGMA)
    assert summary["frames"]["valid_visual_yaw"] == summary["frames"]["total"] - 2
    vis = np.loadtxt(tmp_path / "visual_yaw.csv", delimiter=",", skiprows=1)
    s = asl.read_sequence(short_hover)
    q_gt, _ = mt.interpolate_groundtruth(s.groundtruth.t_ns, s.groundtruth.q, s.cam.t_ns)
    e = vis[2:, 1] - np.unwrap(mt.euler_from_quat(q_gt)[:, 2])[2:]  # from the first keyframe, frame 1
    assert np.abs(e - e[0]).max() < 2e-3  # levelled with the filter's (not the true) attitude
