"""The C keyframe tracker (firmware_c/visual/hf_keyframe.c, mode "improved") against pyref's VisualYaw(mode="improved")
frame by frame, on short simulated scenarios (full length: bench/visual_cross_check.py --mode improved), on
rendered views with bad frames, settings, attitudes and an abrupt bank out of the key's view, through the
pipeline, and on hostile inputs under ASan/UBSan.

Bounds (issue 12): the same valid/invalid decision on >= 99.5 % of frames (here: every frame), |delta yaw change|
<= 1e-4 rad per frame, |delta accumulated yaw| <= 1e-3 rad, |delta sigma| <= 5 % relative; the same window
counts, inliers and key switches. The C computes in float, pyref in float32 spectra and double geometry; both
select the same windows (hf_texture / pyref texture.py) and re-sample with the same cubic (hf_warp / resample.py),
so the remaining differences are float rounding: ~3e-7 rad per frame on these sequences.
"""
import json
import math
from dataclasses import replace
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from hoverfuse.firmware_c.measure import qemu_marks
from hoverfuse.firmware_c.visual_binding import (STRICT_CFLAGS, VISUAL_INCLUDES, VISUAL_SOURCES, CKeyframeYaw, CVisualYaw,
                                                 keyframe_host_lines, write_keyframe_arm_inputs)
from hoverfuse.pyref.app.cli import main as cli
from hoverfuse.pyref.app.estimators import backend_used, make_visual
from hoverfuse.pyref.datasets import asl
from hoverfuse.pyref.evaluation import metrics as mt
from hoverfuse.pyref.sim.render import load_texture
from hoverfuse.pyref.sim.simulator import simulate
from hoverfuse.pyref.vision.camera import CameraModel
from hoverfuse.pyref.vision.keyframe import KeyframeSettings
from hoverfuse.pyref.vision.visual_yaw import VisualYaw, VisualYawSettings
from support.sanitized import run_sanitized
from support.views import EUROC_DISTORTION, body_R, make_camera, quat_of, view
from support.tools import copy_firmware

IMPROVED = VisualYawSettings(mode="improved")
DEFERRED = replace(IMPROVED, keyframe=replace(IMPROVED.keyframe, defer_key=True))
DRIVER = Path(__file__).parent / "keyframe_hostile.c"
ERR_ARG, OUT_OF_VIEW = 8, 9


def compare(camera, frames, settings=IMPROVED, attitude=None, up=None, fallback=None):
    """Per-frame (pyref, C) measurements of the same frames and inputs."""
    py, c = VisualYaw(camera, settings), CVisualYaw(camera, settings)
    assert isinstance(c, CKeyframeYaw)
    out = []
    for i, f in enumerate(frames):
        kw = dict(fallback_yaw=None if fallback is None else fallback(i),
                  attitude=None if attitude is None else attitude(i), up_body=None if up is None else up(i))
        out.append((py.process(f, **kw), c.process(f, **kw)))
    return out


def assert_agree(pairs, min_valid):
    assert [a.reason for a, _ in pairs] == [b.reason for _, b in pairs]
    both = [(a, b) for a, b in pairs if a.valid]
    assert len(both) >= min_valid
    for a, b in both:
        assert abs(a.delta - b.delta) <= 1e-4
        assert abs(a.yaw - b.yaw) <= 1e-3
        assert abs(a.sigma - b.sigma) <= 0.05 * a.sigma
        assert (a.n_inliers, a.n_patches_used, a.keyframe_switched) == (b.n_inliers, b.n_patches_used,
                                                                        b.keyframe_switched)
    # the per-window peaks, where a correlation ran: measured 1.8e-4 with the newest numpy and OpenCV, 3.2e-3
    # with the minimum ones (.ci/run's second leg: numpy 2.0, OpenCV 5.0; one window of the fast-yaw run
    # without attitude, the same with the whole or the 2-window second pass, cause not found); 3x the larger
    for a, b in pairs:
        assert len(a.peaks) == len(b.peaks) and np.allclose(a.peaks, b.peaks, atol=1e-2)


def truth_attitude(seq):
    s = asl.read_sequence(seq)
    q, _ = mt.interpolate_groundtruth(s.groundtruth.t_ns, s.groundtruth.q, s.cam.t_ns)
    return s, q


@pytest.mark.parametrize("scenario, with_attitude", [("hover", True), ("fast-yaw", True), ("low-texture", True),
                                                     ("spin", True), ("spin", False), ("fast-yaw", False)])
def test_c_equals_pyref_on_simulated_scenarios(tmp_path, scenario, with_attitude):
    seq = simulate(tmp_path / scenario, duration=3.0, seed=3, scenario=scenario)
    s, q = truth_attitude(seq)
    frames = [asl.load_frame(s.cam, i) for i in range(len(s.cam.files))]
    pairs = compare(s.cam.camera, frames, attitude=(lambda i: q[i]) if with_attitude else None)
    assert_agree(pairs, 40)
    if scenario == "spin":  # it does turn, switching keys on the way (with the attitude's prediction; without, it
        # loses the key at the start of the spin and re-keys after max_failures)
        assert abs(pairs[-1][0].yaw) > 0.5 and any(b.keyframe_switched for _, b in pairs) == with_attitude
        py_yaw = [a.yaw for a, _ in pairs if a.valid]
        c_yaw = [b.yaw for _, b in pairs if b.valid]
        assert abs(py_yaw[-1] - c_yaw[-1]) <= 1e-4


def test_c_equals_pyref_under_a_rolling_shutter(tmp_path):
    """readout_frames on (the flight's 24 ms readout at 20 Hz): both move the points by the same flow."""
    seq = simulate(tmp_path / "flight", duration=4.0, seed=3, scenario="flight")
    s, q = truth_attitude(seq)
    frames = [asl.load_frame(s.cam, i) for i in range(len(s.cam.files))]
    settings = VisualYawSettings(mode="improved")
    settings.keyframe = replace(settings.keyframe, readout_frames=0.48)
    pairs = compare(s.cam.camera, frames, settings, attitude=lambda i: q[i])
    assert_agree(pairs, 70)
    assert sum(b.keyframe_switched for _, b in pairs) >= 3
    off = VisualYaw(s.cam.camera, IMPROVED)
    last_off = [off.process(f, attitude=q[i]) for i, f in enumerate(frames)][-1]
    # the correction is at work: it moves the last yaw by 0.014 rad (measured), far more than the C and pyref
    # differ (1e-3 above)
    assert abs(last_off.yaw - pairs[-1][1].yaw) > 5e-3


def test_bad_frames_failures_rekeys_and_reset_match():
    tex = load_texture("gravel")
    cam = make_camera()
    rng = np.random.default_rng(7)
    good = [view(tex, cam, 0.03 * i, p=(0.3 + 0.004 * i, -0.2, 1.0)) for i in range(8)]
    noise = np.clip(128 + rng.normal(0, 40, (480, 752)), 0, 255).astype(np.uint8)
    far = [view(tex, cam, 0.2 + 0.02 * i, p=(3.0 + 0.004 * i, 2.0, 1.0)) for i in range(4)]  # another floor
    frames = [good[0], good[1], np.zeros((480, 752), np.uint8), np.full((480, 752), 255, np.uint8),
              np.full((480, 752), 128, np.uint8), good[2], noise, good[3], far[0], good[4]] + [far[0]] * 10 + far[1:]
    yaws = [0.0, 0.03, 0.03, 0.03, 0.03, 0.06, 0.06, 0.09, 0.2, 0.12] + [0.2] * 10 + [0.22, 0.24, 0.26]
    # with the attitude, the re-key bridges the yaw by the filter's heading change instead
    with_q = compare(cam, frames, attitude=lambda i: quat_of(body_R(yaws[i])), fallback=lambda i: 5.0)
    assert_agree(with_q, 7)
    assert with_q[-1][1].yaw == pytest.approx(0.26, abs=2e-3) and abs(with_q[-1][0].yaw - with_q[-1][1].yaw) < 1e-4
    pairs = compare(cam, frames, fallback=lambda i: 5.0)
    reasons = {a.reason for a, _ in pairs}
    assert reasons >= {"first_frame", "ok", "dark", "saturated", "textureless", "weak_peaks"}, reasons
    assert_agree(pairs, 7)
    # max_failures weak frames re-key on the far floor with the fallback yaw, then measure from there
    assert pairs[-1][1].valid and pairs[-1][1].yaw == pytest.approx(5.0 + 0.06, abs=2e-3)
    assert abs(pairs[-1][0].yaw - pairs[-1][1].yaw) <= 1e-4
    py, c = VisualYaw(cam, IMPROVED), CVisualYaw(cam, IMPROVED)
    for vy in (py, c):
        vy.process(good[0])
        vy.reset(2.0)
    for f in good[1:4]:
        a, b = py.process(f), c.process(f)
        assert a.reason == b.reason and (not a.valid or abs(a.yaw - b.yaw) < 1e-5)
    assert b.valid and b.yaw == pytest.approx(2.0 + 0.03 * 2, abs=0.01)
    assert math.isnan(c.process(None).yaw) and c.counts["no_image"] == 1


def test_tilted_views_with_attitude_up_vector_and_none_match():
    tex = load_texture("brick")
    cam = make_camera()
    poses = [(0.1 + 0.02 * i, 0.05 * math.sin(0.7 * i), -0.04 * math.cos(0.5 * i)) for i in range(8)]
    frames = [view(tex, cam, y, r, p, p=(0.3 + 0.005 * i, -0.2, 1.0)) for i, (y, r, p) in enumerate(poses)]
    R = [body_R(*pose) for pose in poses]
    for kw in (dict(attitude=lambda i: quat_of(R[i])), dict(up=lambda i: R[i].T @ [0.0, 0.0, 1.0]), {}):
        assert_agree(compare(cam, frames, **kw), 6)


@pytest.mark.parametrize("bad", [dict(attitude=[math.nan, 0.0, 0.0, 0.0]), dict(attitude=[0.0] * 4),
                                 dict(attitude=[1.0, math.inf, 0.0, 0.0]), dict(up_body=[0.0, math.nan, 1.0]),
                                 dict(up_body=[0.0, 0.0, 0.0])])
def test_a_bad_attitude_or_up_vector_is_refused_by_both_and_changes_nothing(bad):
    """Both raise ValueError before touching their state: the next frames give what they give without it."""
    tex = load_texture("brick")
    cam = make_camera()
    frames = [view(tex, cam, 0.1 + 0.02 * i, p=(0.3 + 0.005 * i, -0.2, 1.0)) for i in range(6)]
    R = [body_R(0.1 + 0.02 * i, 0.0, 0.0) for i in range(6)]
    good = lambda i: dict(attitude=quat_of(R[i])) if "attitude" in bad else dict(up_body=[0.0, 0.0, 1.0])  # noqa: E731
    for make in (lambda: VisualYaw(cam, IMPROVED), lambda: CVisualYaw(cam, IMPROVED)):
        clean, hit = make(), make()
        for i, f in enumerate(frames):
            if i in (0, 3):  # before the first key, and once keyed
                with pytest.raises(ValueError):
                    hit.process(f, **bad)
            a, b = clean.process(f, **good(i)), hit.process(f, **good(i))
            assert (a.reason, a.n_inliers) == (b.reason, b.n_inliers)
            assert a.yaw == b.yaw or (math.isnan(a.yaw) and math.isnan(b.yaw))
        assert a.valid


@pytest.mark.parametrize("model, coeffs", [("radial-tangential", EUROC_DISTORTION),
                                           ("equidistant", (0.02, -0.01, 0.005, -0.001))])
def test_c_undistorts_and_distorts_like_pyref(model, coeffs):
    tex = load_texture("brick")
    base = make_camera()
    cam = CameraModel(752, 480, 458.0, 458.0, 367.0, 248.0, T_BS=base.T_BS, distortion_model=model,
                      distortion=coeffs)
    frames = [view(tex, base, 0.1 + 0.03 * i, p=(0.2, 0.1 + 0.004 * i, 1.0)) for i in range(6)]
    assert_agree(compare(cam, frames, attitude=lambda i: quat_of(body_R(0.1 + 0.03 * i))), 5)


def test_settings_are_honoured():
    tex = load_texture("grass")
    cam = make_camera()
    frames = [view(tex, cam, 0.02 * i, p=(0.3, -0.2 + 0.004 * i, 1.0)) for i in range(5)]
    for s in (VisualYawSettings(mode="improved", patch_size=32, grid=(4, 3)),
              VisualYawSettings(mode="improved", grid=(2, 3), lowpass=None),
              VisualYawSettings(mode="improved", patch_size=128, grid=(3, 2))):
        assert_agree(compare(cam, frames, s), 4)
    assert CVisualYaw(cam, IMPROVED).buffer_bytes == 185_352
    assert CVisualYaw(cam, VisualYawSettings(mode="improved", patch_size=32)).buffer_bytes == 47_624


def test_a_camera_too_small_to_ever_make_a_key_is_refused_at_setup():
    """128^2 windows with their P/4 margins fit 192 x 192 px exactly once: one candidate window, fewer than the
    3 a key needs, so every frame would be weak peaks; 320 x 193 px gives 3 and is accepted."""
    s = VisualYawSettings(mode="improved", patch_size=128)
    small = CameraModel(193, 193, 150.0, 150.0, 96.0, 96.0, T_BS=make_camera().T_BS)
    with pytest.raises(ValueError):
        CVisualYaw(small, s)
    wide = CameraModel(320, 193, 150.0, 150.0, 160.0, 96.0, T_BS=make_camera().T_BS)
    assert CVisualYaw(wide, s).buffer_bytes > 0


def test_uncached_key_spectra_give_the_same_bits_in_less_memory():
    tex = load_texture("brick")
    cam = make_camera()
    frames = [view(tex, cam, 0.2 + 0.03 * i, p=(0.3 + 0.006 * i, -0.2, 1.0)) for i in range(6)]
    frames.insert(3, np.zeros_like(frames[0]))
    cached, lean = CVisualYaw(cam, IMPROVED), CVisualYaw(cam, IMPROVED, cache_spectra=False)
    assert lean.buffer_bytes == 87_048 and cached.buffer_bytes == 185_352
    for i, f in enumerate(frames):
        q = quat_of(body_R(0.2 + 0.03 * i))
        a, b = cached.process(f, attitude=q), lean.process(f, attitude=q)
        assert a.reason == b.reason and np.array_equal(a.peaks, b.peaks)
        assert (a.yaw, a.delta, a.sigma) == (b.yaw, b.delta, b.sigma) if a.valid else not b.valid
    assert cached.counts["ok"] == 5


def test_the_pipeline_runs_the_improved_mode_in_c(tmp_path):
    assert backend_used("c", "improved") == "c"
    assert isinstance(make_visual(make_camera(), "improved", backend="c"), CKeyframeYaw)
    seq = simulate(tmp_path / "hover", duration=3.0, seed=12)
    runs = {}
    for backend in ("c", "python"):
        out = tmp_path / backend
        assert cli(["run", str(seq), "--out", str(out), "--no-progress", "--visual-mode", "improved",
                    "--visual-backend", backend]) == 0
        runs[backend] = (json.loads((out / "summary.json").read_text()),
                         np.loadtxt(out / "visual_yaw.csv", delimiter=",", skiprows=1))
    assert runs["c"][0]["visual_backend"] == "c" and runs["python"][0]["visual_backend"] == "python"
    c, py = runs["c"][1], runs["python"][1]
    assert np.array_equal(c[:, 2], py[:, 2]) and c[:, 2].sum() >= len(c) - 2
    ok = c[:, 2] == 1
    assert np.abs(c[ok, 1] - py[ok, 1]).max() < 1e-3


@pytest.fixture(scope="module")
def hostile_lines(tmp_path_factory):
    if shutil.which("gcc") is None:
        pytest.skip("no gcc")
    exe = tmp_path_factory.mktemp("kf_hostile") / "keyframe_hostile"
    # the driver's texture generator converts freely (no -Wconversion); the library is built strict
    flags = [f for f in STRICT_CFLAGS if f != "-Wconversion"] + list(VISUAL_INCLUDES)
    out = run_sanitized([DRIVER, *VISUAL_SOURCES], exe, flags)
    return [line.split() for line in out.splitlines()]


def test_hostile_setup_is_rejected(hostile_lines):
    got = {name: int(st) for name, st, *_ in hostile_lines if name.startswith("setup_")}
    assert got == {k: ERR_ARG for k in ("setup_zero_focal", "setup_negative_focal", "setup_nan_focal",
                                         "setup_image_smaller_than_window", "setup_too_many_candidates",
                                         "setup_small_buffer", "setup_null", "setup_null_buffer", "setup_nan_yaw",
                                         "setup_bad_settings", "setup_long_readout", "setup_nan_readout",
                                         "setup_bad_defer_key")}


def test_hostile_arguments_leave_the_state_bit_identical(hostile_lines):
    cases = {"null_frame", "null_state", "zero_size", "stride_below_width", "frame_smaller_than_windows",
             "negative_size", "nan_attitude", "zero_attitude", "inf_up", "zero_up"}
    seen = [(name, int(st), int(same)) for name, st, same, _ in hostile_lines if name in cases]
    assert {n for n, _, _ in seen} == cases and len(seen) == 2 * len(cases)  # before and after the first key
    assert all(st == ERR_ARG and same == 1 for _, st, same in seen), seen
    assert not any(line[0] == "STATE" for line in hostile_lines)


def test_hostile_frames_get_a_status_and_the_yaw_stays_finite(hostile_lines):
    got = {}
    for name, st, _, finite in hostile_lines:
        if name in ("counts", "buffer_bytes"):
            continue
        got.setdefault(name, []).append(int(st))
        assert finite == "1", name
    assert got["first_frame"] == [1] and got["textured_moved"] == [0]
    assert got["all_black"] == [2] and got["all_white"] == [3] and got["pure_noise"] == [4]
    assert all(st in (1, 5, 6, 7, OUT_OF_VIEW) for st in got["random_bytes"]), got["random_bytes"]  # no yaw
    assert got["after_reset"] == [1] and got["after_reset_moved"] == [0]
    counts = next(line for line in hostile_lines if line[0] == "counts")
    assert counts[1:] == ["2", "1", "0"]


ARM_TOOLS = ("arm-none-eabi-gcc", "arm-none-eabi-objcopy", "qemu-system-arm", "make")


@pytest.mark.skipif(any(shutil.which(t) is None for t in ARM_TOOLS), reason="no ARM toolchain or QEMU")
def test_qemu_cortex_m4f_keyframe_tracker_equals_host_float_build_and_stays_in_budget(tmp_path):
    """m4f/keyframe_main.c on QEMU mps2-an386 prints the host float build's bits frame by frame (a key, valid
    frames, a dark one); the deterministic instruction counts are held to a budget (bench/keyframe_m4f.py
    reports them, docs/figures.md; tests/m4f/test_keyframe_m4f.py holds them to the M4F's)."""
    seq = simulate(tmp_path / "spin", duration=0.2, seed=6, scenario="spin")
    s, q = truth_attitude(seq)
    frames = [asl.load_frame(s.cam, i) for i in range(len(s.cam.files))]
    frames.insert(2, np.zeros_like(frames[0]))
    q = [q[0], q[1], q[1], *q[2:]]
    work = tmp_path / "firmware_c"
    copy_firmware(work)
    buffer = write_keyframe_arm_inputs(tmp_path / "inputs", s.cam.camera, IMPROVED, frames, q)
    r = subprocess.run(["make", "-C", str(work), "arm-keyframe", f"ARM_INPUTS={tmp_path / 'inputs'}"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-3000:]
    elf = work / "build" / "arm" / "hf_keyframe_check.elf"
    run = subprocess.run(["qemu-system-arm", "-M", "mps2-an386", "-nographic", "-semihosting-config",
                          "enable=on,target=native", "-kernel", str(elf)], capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-2000:]
    arm, host = run.stderr.splitlines(), keyframe_host_lines(s.cam.camera, IMPROVED, frames, q)
    assert len(arm) == len(host) == len(frames)
    for k, (a, h) in enumerate(zip(arm, host)):
        assert a == h, f"frame {k}: Cortex-M4F and host differ\narm:  {a}\nhost: {h}"
    assert [int(line.split()[0], 16) for line in host] == [1, 0, 2] + [0] * (len(frames) - 3)
    marks = qemu_marks(elf, timeout=600)
    per_frame = [b - a for a, b in zip(marks[0::2], marks[1::2])]
    valid = [n for k, n in enumerate(per_frame) if k not in (0, 2)]
    # a pass of 9 x 64^2 windows is 5.3-6.0 M (measured; bench/keyframe_m4f.py), a frame at most a pass, a partial
    # second pass and a new key (6.7 M); a count below half a pass would mean the marks missed the work
    assert max(valid) <= 6_000_000 + 2_000_000 + 6_700_000 and min(valid) > 2_600_000, per_frame
    nm = subprocess.run(["arm-none-eabi-nm", "-S", str(elf)], capture_output=True, text=True, check=True).stdout
    state = [int(line.split()[1], 16) for line in nm.splitlines() if line.split()[-1:] == ["k"]]
    # the RAM hf_keyframe.h's formula gives (185,352 + the state, 3,336 B), under the 192 KiB an M4F target allows
    assert state == [3_336] and buffer + state[0] == 188_688 <= 196_608


def bank_views():
    """Twelve views of gravel turning 0.02 rad a frame, banked by 0.8 rad on frames 4-7: (camera, frames, body
    rotations, yaws)."""
    tex, cam = load_texture("gravel"), make_camera()
    rolls = [0.0] * 4 + [0.8] * 4 + [0.0] * 4
    yaws = [0.02 * i for i in range(len(rolls))]
    frames = [view(tex, cam, y, roll=r, p=(0.3 + 0.003 * i, -0.2, 1.0)) for i, (y, r) in enumerate(zip(yaws, rolls))]
    return cam, frames, [body_R(y, r) for y, r in zip(yaws, rolls)], yaws


def test_out_of_view_rekeys_match():
    """A key leaves the view only when the prediction jumps: a steady motion is tracked and the key switched
    while it still registers, and a jump of the image itself fails the correlation first (weak peaks). So: an
    abrupt bank of 0.8 rad (frames 4 and 8, from and back to level; f tan 0.8 = 471 px, beyond the half width)
    that the attitude (or the up vector) reports. Both trackers find fewer than min_inliers key windows in
    the predicted view, re-key on that frame (yaw bridged by the filter's heading change; with the up vector
    only, the fallback), and measure from the new key; the same statuses and yaws frame by frame."""
    cam, frames, R, yaws = bank_views()
    expected = ["first_frame", "ok", "ok", "ok", "out_of_view", "ok", "ok", "ok", "out_of_view", "ok", "ok", "ok"]
    with_q = compare(cam, frames, attitude=lambda i: quat_of(R[i]), fallback=lambda i: 5.0)
    assert [b.reason for _, b in with_q] == expected
    assert_agree(with_q, 9)
    assert with_q[-1][1].yaw == pytest.approx(yaws[-1], abs=1e-3)  # the re-keys lost nothing
    with_up = compare(cam, frames, up=lambda i: R[i].T @ [0.0, 0.0, 1.0], fallback=lambda i: 5.0 + 0.1 * i)
    assert [b.reason for _, b in with_up] == expected
    assert_agree(with_up, 9)
    # re-keyed at frame 8 on the fallback 5.8, then three frames of 0.02 rad
    assert with_up[-1][1].yaw == pytest.approx(5.8 + 0.06, abs=1e-3)


def test_deferred_switches_match_and_no_frame_both_measures_and_keys(tmp_path):
    """defer_key: a key asked for on a frame is made on the next one, which gives no measurement
    ("first_frame"), its yaw bridged by the attitude's yaw change. On the spin (the first test's, which switches
    keys) both trackers agree frame by frame; no valid frame switched, each key after the first follows a
    measured frame, and the chain stays on the truth: its last yaw within 1e-3 rad of it (measured 1.6e-4; with
    the switches made at once 0.8e-4)."""
    seq = simulate(tmp_path / "spin", duration=3.0, seed=3, scenario="spin")
    s, q = truth_attitude(seq)
    frames = [asl.load_frame(s.cam, i) for i in range(len(s.cam.files))]
    pairs = compare(s.cam.camera, frames, DEFERRED, attitude=lambda i: q[i])
    assert_agree(pairs, 40)
    reasons = [b.reason for _, b in pairs]
    keyed = [i for i, r in enumerate(reasons) if r == "first_frame"]
    assert keyed[0] == 0 and len(keyed) >= 2 and all(reasons[i - 1] == "ok" for i in keyed[1:]), reasons
    assert not any(b.keyframe_switched for _, b in pairs)
    truth = np.unwrap(np.arctan2(2 * (q[:, 0] * q[:, 3] + q[:, 1] * q[:, 2]),
                                 q[:, 0] ** 2 + q[:, 1] ** 2 - q[:, 2] ** 2 - q[:, 3] ** 2))
    last = max(i for i, (_, b) in enumerate(pairs) if b.valid)
    assert abs(truth[last] - truth[0]) > 0.5  # it turned
    assert pairs[last][1].yaw == pytest.approx(truth[last] - truth[0], abs=1e-3)


def test_deferred_out_of_view_rekeys_match():
    """The banks of test_out_of_view_rekeys_match with defer_key: each out-of-view frame asks for a key that the
    next frame makes without being measured, so the statuses shift by one frame. With the attitude the re-key
    is bridged by its yaw change and loses nothing; with the up vector only, it takes the keying frame's
    fallback (5.9 on frame 9), then two frames of 0.02 rad."""
    cam, frames, R, yaws = bank_views()
    expected = ["first_frame", "ok", "ok", "ok", "out_of_view", "first_frame", "ok", "ok", "out_of_view",
                "first_frame", "ok", "ok"]
    with_q = compare(cam, frames, DEFERRED, attitude=lambda i: quat_of(R[i]), fallback=lambda i: 5.0)
    assert [b.reason for _, b in with_q] == expected
    assert_agree(with_q, 7)
    assert with_q[-1][1].yaw == pytest.approx(yaws[-1], abs=1e-3)
    with_up = compare(cam, frames, DEFERRED, up=lambda i: R[i].T @ [0.0, 0.0, 1.0], fallback=lambda i: 5.0 + 0.1 * i)
    assert [b.reason for _, b in with_up] == expected
    assert_agree(with_up, 7)
    assert with_up[-1][1].yaw == pytest.approx(5.9 + 0.04, abs=1e-3)


def test_a_defer_key_other_than_a_flag_is_refused_as_the_c_refuses_it():
    """The C takes 0 or 1 (setup_bad_defer_key above); pyref refuses the same rather than reading 2 as true."""
    with pytest.raises(ValueError, match="defer_key"):
        KeyframeSettings(defer_key=2)


def test_a_deferred_switch_without_an_attitude_is_bridged_at_constant_velocity():
    """No attitude: the skipped frame's yaw change is the measured velocity's. Views turning 0.03 rad and moving
    4 cm a frame switch keys twice (deferred: frames 4 and 12 make them); both trackers agree, and the last yaw
    is the truth within 1e-3 rad (measured 2e-5; without the bridge a frame's 0.03 rad would be missing)."""
    tex, cam = load_texture("gravel"), make_camera()
    frames = [view(tex, cam, 0.03 * i, p=(0.3 + 0.04 * i, -0.2, 1.0)) for i in range(14)]
    pairs = compare(cam, frames, DEFERRED)
    assert_agree(pairs, 10)
    assert [i for i, (_, b) in enumerate(pairs) if b.reason == "first_frame"] == [0, 4, 12]
    assert pairs[-1][1].yaw == pytest.approx(0.03 * 13, abs=1e-3)
