"""The rolling shutter and exposure blur against independent computations: each row against whole-image
renders at that row's own capture times (averaged over the exposure), a pure yaw against the shear of
the global-shutter image that K·Rz(−ω·row·line_time)·K⁻¹ predicts, and zero motion against the
global-shutter image."""
from __future__ import annotations

import dataclasses

import cv2
import numpy as np

from hoverfuse.pyref.reference import quaternion as quat
from hoverfuse.pyref.sim import render, simulator, trajectory
from hoverfuse.pyref.sim.simulator import FrameRenderer, ImageEffects

MPT = 1.0 / 512.0
STILL = trajectory.Sinusoids((0.0,), (0.1,), (0.0,))


def _trajectory(yaw_rate, vx=0.0, height=1.0):
    x = trajectory.Sinusoids((vx,), (1.0 / (2 * np.pi),), (0.0,))  # x = vx·sin(t): velocity vx at t = 0
    z = trajectory.Sinusoids((0.0,), (0.1,), (0.0,), offset=height)
    turn = (trajectory.YawSegment(-10.0, 10.0, yaw_rate, 0.01),) if yaw_rate else ()
    return trajectory.Trajectory(x, STILL, z, STILL, STILL, STILL, turn)


def _camera(width=320, height=200, lever=True):
    cam = simulator.camera_model(width, height)
    if not lever:  # the camera centre on the yaw axis: a yaw only rotates the image about its centre
        T = cam.T_BS.copy()
        T[:3, 3] = 0.0
        cam = dataclasses.replace(cam, T_BS=T)
    return cam


def _renderer(traj, cam, **effects):
    fx = ImageEffects(blur_sigma_px=0.0, gain_amplitude=0.0, noise_sigma=0.0, **effects)
    return FrameRenderer(traj, cam, render.load_texture("brick"), MPT, fx, 0, render.render_floor)


def _global(traj, cam, t):
    """Independent whole-image render at time t (global shutter)."""
    R_WB = quat.to_rotation_matrix(traj.quaternion(t))
    p_WC = traj.position(t) + R_WB @ cam.T_BS[:3, 3]
    return render.render_floor(render.load_texture("brick"), cam, R_WB @ cam.R_BS, p_WC, MPT, supersample=2)


def test_zero_motion_leaves_the_image_unchanged():
    traj, cam = _trajectory(0.0), _camera()
    still = _renderer(traj, cam)(0, 0.5)
    shuttered = _renderer(traj, cam, exposure_s=0.008, rolling_shutter_s=0.024, subframes=9)(0, 0.5)
    assert np.array_equal(still, shuttered)


def test_each_row_is_the_average_of_renders_at_its_own_times():
    """Rolling shutter (24 ms) and blur (8 ms) on a fast turn with translation, against, for each row r,
    the mean of whole-image renders at t + r·line_time + the sub-exposure offsets."""
    traj, cam = _trajectory(1.5, vx=1.0), _camera(160, 100)
    t, readout, exposure = 0.3, 0.024, 0.008
    for step, tol_max, tol_mean in ((0.01, 0.05, 0.005), (0.25, 4.0, 0.4)):  # band of 1 row; the default bands
        r = _renderer(traj, cam, exposure_s=exposure, rolling_shutter_s=readout, subframes=5, row_step_px=step)
        n = r.subframes(t)
        assert n == 5
        offsets = (np.arange(n) / (n - 1) - 0.5) * exposure
        got = sum(r._render_at(t + dt) for dt in offsets) / np.float32(n)
        expected = np.empty_like(got)
        for row in range(cam.height):
            rt = t + row * readout / cam.height
            expected[row] = np.mean([_global(traj, cam, rt + dt)[row] for dt in offsets], axis=0)
        err = np.abs(got - expected)
        assert err.max() < tol_max and err.mean() < tol_mean, (step, err.max(), err.mean())
    glob = np.mean([_global(traj, cam, t + dt) for dt in offsets], axis=0)
    assert np.abs(glob - expected).mean() > 10 * tol_mean  # the rows' own times matter


def _sheared(glob, cam, rate_per_row):
    """The global image with row v rotated by a = rate_per_row · v about the principal point: pixel p of
    row v = global pixel K·Rz(−a)·K⁻¹·p (bilinear)."""
    K, K_inv = cam.K, np.linalg.inv(cam.K)
    u, v = np.meshgrid(np.arange(cam.width, dtype=float), np.arange(cam.height, dtype=float))
    c, s = np.cos(-rate_per_row * v), np.sin(-rate_per_row * v)
    x, y = K_inv[0, 0] * u + K_inv[0, 2], K_inv[1, 1] * v + K_inv[1, 2]
    mx, my = K[0, 0] * (c * x - s * y) + K[0, 2], K[1, 1] * (s * x + c * y) + K[1, 2]
    return cv2.remap(glob, mx.astype(np.float32), my.astype(np.float32), cv2.INTER_LINEAR)


def test_pure_yaw_shears_rows_by_the_predicted_angle():
    """A yaw rate ω about the optical axis (camera centre on the axis): row v is the global image at t
    rotated by ω·v·line_time. The shear rate fitted to the rolling-shutter image (grid search) against
    ω·line_time, and the rows' mismatch against the unsheared image."""
    traj, cam = _trajectory(1.5), _camera(lever=False)
    t, readout = 0.3, 0.024
    line_time = readout / cam.height
    rs = _renderer(traj, cam, rolling_shutter_s=readout, row_step_px=0.05)._render_at(t)
    glob = _global(traj, cam, t)
    inner = np.s_[20:-20, 20:-20]  # away from the border the remap cannot fill
    rates = np.linspace(-3e-4, 3e-4, 61)
    cost = [np.abs(rs - _sheared(glob, cam, k))[inner].mean() for k in rates]
    fitted = rates[int(np.argmin(cost))]
    assert abs(fitted - 1.5 * line_time) <= 1.5e-5  # 1.8e-4 rad per row, to ±1 grid step (8 %)
    assert min(cost) < 0.3 * np.abs(rs - glob)[inner].mean()  # the shear is several px at the bottom
    assert np.abs(rs - glob)[:10].mean() < 0.2 * np.abs(rs - glob)[-10:].mean()  # row 0 is at t itself


def test_band_rows_bound_the_motion_inside_a_band():
    traj, cam = _trajectory(1.5, vx=0.5), _camera()
    r = _renderer(traj, cam, rolling_shutter_s=0.024)
    band = r.band_rows(0.3)
    per_row = r.motion_px(0.3, 0.324) / cam.height
    assert 1 <= band < cam.height and band * per_row <= 0.25 < (band + 1) * per_row
    assert _renderer(_trajectory(0.0), cam, rolling_shutter_s=0.024).band_rows(0.3) == cam.height
