"""The C visual yaw (firmware_c/visual/hf_visual.c, paper mode) against pyref's VisualYaw frame by frame, on the
simulator's scenarios (short here; full length: bench/visual_cross_check.py), and on rendered mountings.

Bounds: the same valid/invalid decision on >= 99.5 % of frames (a differing decision can only come from a
float rounding on a gate's or the RANSAC's threshold), |delta yaw change| <= 5e-6 rad per frame and
accumulated |delta yaw| <= 1e-5 rad. The C computes in float, pyref in float32 spectra and double fits: the
largest gaps measured over every case below are 7.7e-7 rad per frame and 1.3e-6 rad accumulated (both on
the low-texture floor, 46 frames; 1.3e-7 and 8.4e-7 on the textured scenarios), so the bounds are 6.5x and
7.7x them. A 10 % error in the sub-pixel offset moves a frame's yaw change by 1e-4 rad or more.
"""
import math

import numpy as np
import pytest

from hoverfuse.firmware_c.visual_binding import CVisualYaw
from hoverfuse.pyref.datasets import asl
from hoverfuse.pyref.sim.render import load_texture
from hoverfuse.pyref.sim.simulator import simulate
from hoverfuse.pyref.vision.camera import CameraModel
from hoverfuse.pyref.vision.visual_yaw import VisualYaw, VisualYawSettings
from support.views import EUROC_DISTORTION, MOUNTS, make_camera, view

DELTA_BOUND, YAW_BOUND = 5e-6, 1e-5  # rad: 6.5x and 7.7x the largest measured gaps (module docstring)


def compare(camera, frames, settings=None, fallback=None):
    """Per-frame (pyref, C) measurements of the same frames."""
    py, c = VisualYaw(camera, settings), CVisualYaw(camera, settings)
    out = []
    for i, f in enumerate(frames):
        fb = None if fallback is None else fallback(i)
        out.append((py.process(f, fallback_yaw=fb), c.process(f, fallback_yaw=fb)))
    return out


def assert_agree(pairs, min_valid):
    same = [a.reason == b.reason for a, b in pairs]
    assert np.mean(same) >= 0.995, [(i, a.reason, b.reason) for i, (a, b) in enumerate(pairs) if a.reason != b.reason]
    both = [(a, b) for a, b in pairs if a.valid and b.valid]
    assert len(both) >= min_valid
    for a, b in both:
        assert abs(a.delta - b.delta) <= DELTA_BOUND
        assert abs(a.yaw - b.yaw) <= YAW_BOUND
        assert a.n_inliers == b.n_inliers and a.n_patches_used == b.n_patches_used


@pytest.mark.parametrize("scenario", ["hover", "fast-yaw", "spin"])
def test_c_equals_pyref_on_simulated_scenarios(tmp_path, scenario):
    seq = simulate(tmp_path / scenario, duration=3.0, seed=3, scenario=scenario)
    cam = asl.read_camera(seq / "mav0" / "cam0")
    frames = [asl.load_frame(cam, i) for i in range(len(cam.files))]
    pairs = compare(cam.camera, frames)
    assert_agree(pairs, len(frames) - 1)
    if scenario == "spin":  # it does turn: the accumulated yaw moved
        assert abs(pairs[-1][0].yaw) > 0.5


def test_c_equals_pyref_on_low_texture(tmp_path):
    """The low-texture floor with the defaults gives few valid frames (1 of 60 in 3 s), too few to compare
    the measurements; a 4 x 4 grid with 4 inliers required keeps the same floor and gates but gives
    about 18 valid frames in 3 s, so 6.5 s gives at least 30 (46 measured), every frame's decision compared."""
    seq = simulate(tmp_path / "low-texture", duration=6.5, seed=3, scenario="low-texture")
    cam = asl.read_camera(seq / "mav0" / "cam0")
    frames = [asl.load_frame(cam, i) for i in range(len(cam.files))]
    pairs = compare(cam.camera, frames, VisualYawSettings(grid=(4, 4), min_inliers=4))
    assert_agree(pairs, 30)
    assert sum(not a.valid for a, _ in pairs) >= 30  # and its rejections: the texture is low


@pytest.mark.parametrize("mount", list(MOUNTS))
def test_c_equals_pyref_on_rendered_mountings(mount):
    tex = load_texture("gravel")
    cam = make_camera(MOUNTS[mount])
    frames = [view(tex, cam, 0.3 + 0.04 * i, p=(0.3 + 0.005 * i, -0.2, 1.0)) for i in range(6)]
    assert_agree(compare(cam, frames), 5)


@pytest.mark.parametrize("model, coeffs", [("radial-tangential", EUROC_DISTORTION),
                                           ("equidistant", (0.02, -0.01, 0.005, -0.001))])
def test_c_undistorts_like_pyref(model, coeffs):
    tex = load_texture("brick")
    base = make_camera(MOUNTS["down"])
    cam = CameraModel(752, 480, 458.0, 458.0, 367.0, 248.0, T_BS=base.T_BS, distortion_model=model,
                      distortion=coeffs)
    frames = [view(tex, base, 0.1 + 0.03 * i, p=(0.2, 0.1 + 0.004 * i, 1.0)) for i in range(5)]
    assert_agree(compare(cam, frames), 4)


def test_rejections_and_fallback_match():
    tex = load_texture("gravel")
    cam = make_camera(MOUNTS["down"])
    rng = np.random.default_rng(5)
    good = [view(tex, cam, 0.02 * i) for i in range(6)]
    noise = np.clip(128 + rng.normal(0, 3, (480, 752)), 0, 255).astype(np.uint8)
    frames = [good[0], good[1], np.zeros((480, 752), np.uint8), np.full((480, 752), 255, np.uint8),
              np.full((480, 752), 128, np.uint8), good[2], noise, good[3], good[4], good[5]]
    pairs = compare(cam, frames, fallback=lambda i: 5.0)
    assert [a.reason for a, _ in pairs] == [b.reason for _, b in pairs]
    assert {a.reason for a, _ in pairs} >= {"first_frame", "ok", "dark", "saturated", "textureless"}
    assert_agree(pairs, 3)
    assert pairs[-1][1].yaw == pytest.approx(pairs[-1][0].yaw, abs=1e-5) and pairs[-1][1].yaw > 4.9


def test_settings_are_honoured():
    tex = load_texture("grass")
    cam = make_camera(MOUNTS["down"])
    frames = [view(tex, cam, 0.02 * i, p=(0.3, -0.2 + 0.003 * i, 1.0)) for i in range(4)]
    for s in (VisualYawSettings(refine=False), VisualYawSettings(subpixel=False, lowpass=None, refine=False),
              VisualYawSettings(patch_size=32, grid=(4, 3)), VisualYawSettings(margin_px=40, min_inliers=6)):
        assert_agree(compare(cam, frames, s), 3)
    with pytest.raises(ValueError):
        CVisualYaw(cam, VisualYawSettings(mode="plane"))  # C modes: paper, improved (test_keyframe_c.py)
    assert math.isnan(CVisualYaw(cam).process(None).yaw)


def test_uncached_spectra_give_the_same_bits_in_less_memory():
    tex = load_texture("brick")
    cam = make_camera(MOUNTS["down_tilted"])
    frames = [view(tex, cam, 0.2 + 0.03 * i, p=(0.3 + 0.006 * i, -0.2, 1.0)) for i in range(6)]
    frames.insert(3, np.zeros_like(frames[0]))
    cached, lean = CVisualYaw(cam), CVisualYaw(cam, cache_spectra=False)
    assert lean.buffer_bytes == 104_170 and cached.buffer_bytes == 190_956
    for f in frames:
        a, b = cached.process(f), lean.process(f)
        assert a.reason == b.reason and np.array_equal(a.peaks, b.peaks)
        assert (a.yaw == b.yaw and a.delta == b.delta) if a.valid else not b.valid
    assert cached.counts["ok"] == 5
