"""The simulator against independent computations: rates vs ground truth, specific force, noise
statistics, camera poses, scenarios, determinism and the CLI."""
from __future__ import annotations

import math

import numpy as np
import pytest

from hoverfuse.pyref.datasets import asl
from hoverfuse.pyref.app import cli

from hoverfuse.pyref.sim import simulator
from hoverfuse.pyref.sim import trajectory
from hoverfuse.pyref.sim.simulator import ImuNoise

G = 9.81


# independent little quaternion kit (scalar first, Hamilton)
def qmul(a, b):
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def qexp(v):
    a = math.sqrt(v @ v)
    if a == 0.0:
        return np.array([1.0, 0.0, 0.0, 0.0])
    return np.r_[math.cos(a / 2), math.sin(a / 2) / a * v]


def rotmat(q):
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def rotvec_between(qa, qb):
    """Rotation vector of qa⁻¹ ⊗ qb, from the rotation matrices (independent of quaternion logs)."""
    R = rotmat(qa).T @ rotmat(qb)
    ang = math.acos(max(-1.0, min(1.0, (np.trace(R) - 1) / 2)))
    axis = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return axis * (0.5 if ang < 1e-8 else ang / (2 * math.sin(ang)))


def _sim(scenario="hover", duration=106.0, seed=0, noise=ImuNoise()):
    traj = trajectory.make_trajectory(scenario, duration, np.random.default_rng(seed))
    t = simulator.imu_timestamps(duration, 200.0)
    return traj, t, simulator.synthesize_imu(traj, t, np.random.default_rng(seed + 100), noise)


@pytest.mark.parametrize("scenario", ["hover", "spin", "aggressive"])
def test_true_rates_integrate_back_to_groundtruth(scenario):
    traj, t, sim = _sim(scenario, 40.0)
    q = sim.q[0].copy()
    worst = 0.0
    for k in range(1, len(t)):  # sample k covers (t_{k-1}, t_k]
        q = qmul(q, qexp(sim.omega[k] * ((t[k] - t[k - 1]) * 1e-9)))
        worst = max(worst, float(np.abs(q - sim.q[k]).max()))
    assert worst < 1e-12


def test_rates_are_body_rates_of_the_euler_angles():
    """ω_B = [φ̇ − ψ̇ sθ, θ̇ cφ + ψ̇ cθ sφ, −θ̇ sφ + ψ̇ cθ cφ] (Z-Y-X), at the midpoint of the interval
    each sample covers, which ends at its timestamp."""
    traj, t, sim = _sim("fast-yaw", 40.0)
    ts = (t - simulator.T0_NS) * 1e-9
    h = 1e-5
    mid = ts - 0.0025
    (r, p, y), (r1, p1, y1), (r0, p0, y0) = (traj.euler(mid), traj.euler(mid + h), traj.euler(mid - h))
    dr, dp, dy = (r1 - r0) / (2 * h), (p1 - p0) / (2 * h), (y1 - y0) / (2 * h)
    w = np.stack([dr - dy * np.sin(p), dp * np.cos(r) + dy * np.cos(p) * np.sin(r),
                  -dp * np.sin(r) + dy * np.cos(p) * np.cos(r)], axis=-1)
    # the constant-rate interval differs from the midpoint rate by ~ω''Δt²/24: ≤ 3e-5 at the sweep reversals
    assert np.abs(sim.omega - w).max() < 5e-5 and np.median(np.abs(sim.omega - w)) < 1e-6
    assert 0.49 < np.abs(sim.omega[:, 2]).max() < 0.52  # the sweeps run at 0.5 rad/s


def test_noise_statistics_and_bias_from_written_files(tmp_path):
    out = simulator.simulate(tmp_path / "s", duration=5.0, seed=4)
    seq = asl.read_sequence(out)
    gt, imu = seq.groundtruth, seq.imu
    n = len(gt.t_ns) - 1
    omega = np.array([rotvec_between(gt.q[k - 1], gt.q[k]) / ((gt.t_ns[k] - gt.t_ns[k - 1]) * 1e-9)
                      for k in range(1, n + 1)])  # gyro sample k: the rate over (t_{k-1}, t_k]
    e_g = imu.gyro[1:] - omega - gt.gyro_bias[1:]
    assert abs(e_g.std() / (1.6968e-4 * math.sqrt(200.0)) - 1.0) < 0.1
    assert np.abs(e_g.mean(axis=0)).max() < 4 * e_g.std() / math.sqrt(n)
    # accel: specific force of finite-difference accelerations, plus the written bias, plus noise
    dt = 5e-3
    a_W = (gt.position[2:] - 2 * gt.position[1:-1] + gt.position[:-2]) / dt**2
    f = np.array([rotmat(gt.q[k]).T @ (a_W[k - 1] + [0, 0, G]) for k in range(1, n)])
    e_a = imu.accel[1:n] - gt.accel_bias[1:n] - f
    assert abs(e_a.std() / (2.0e-3 * math.sqrt(200.0)) - 1.0) < 0.1
    assert np.abs(e_a.mean(axis=0)).max() < 4 * e_a.std() / math.sqrt(n)
    # near hover the accelerometer reads about R_WBᵀ [0, 0, g]
    g_B = np.array([rotmat(q).T @ [0, 0, G] for q in gt.q])
    assert np.abs((imu.accel - g_B).mean(axis=0)).max() < 0.15
    # the yaml states the densities used
    s = imu.sensor
    assert (s.gyroscope_noise_density, s.gyroscope_random_walk) == (1.6968e-4, 1.9393e-5)
    assert (s.accelerometer_noise_density, s.accelerometer_random_walk, s.rate_hz) == (2.0e-3, 3.0e-3, 200.0)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_imu_only_yaw_drifts_a_few_tenths_of_a_radian(seed):
    traj, t, sim = _sim("hover", 106.0, seed)
    dt = 5e-3
    q = sim.q[0].copy()
    for k in range(1, len(t)):
        q = qmul(q, qexp(sim.gyro[k] * dt))
    yaw = lambda q: math.atan2(2 * (q[0] * q[3] + q[1] * q[2]), q[0]**2 + q[1]**2 - q[2]**2 - q[3]**2)
    err = abs((yaw(q) - yaw(sim.q[-1]) + math.pi) % (2 * math.pi) - math.pi)
    assert 0.1 < err < 0.5


def test_random_walk_statistics():
    """Bias increments per step have std = random-walk density · √Δt."""
    _, _, sim = _sim("hover", 60.0)
    for b, rw in ((sim.gyro_bias, 1.9393e-5), (sim.accel_bias, 3.0e-3)):
        d = np.diff(b, axis=0)
        assert abs(d.std() / (rw * math.sqrt(5e-3)) - 1.0) < 0.05


def test_scenario_shapes():
    t = np.arange(0, 106.0, 0.005)
    yaw = {s: trajectory.make_trajectory(s, 106.0, np.random.default_rng(0)).yaw(t) for s in trajectory.SCENARIOS}
    seg = trajectory.make_trajectory("hover", 106.0, np.random.default_rng(0)).yaw_segments
    assert abs(sum(abs(s.rate * (s.t_end - s.t_start)) for s in seg) - 1.4) < 0.05
    assert np.ptp(yaw["hover"][t < 40]) < 0.1  # yaw roughly constant for the first 40 s, as in the paper
    wrapped = np.angle(np.exp(1j * yaw["spin"]))
    assert np.ptp(yaw["spin"]) > 2 * np.pi and np.sum(np.abs(np.diff(wrapped)) > np.pi) >= 3
    assert np.array_equal(yaw["low-texture"], yaw["hover"])
    traj = trajectory.make_trajectory("hover", 106.0, np.random.default_rng(0))
    r, p, _ = traj.euler(t)
    pos = traj.position(t)
    assert 0.02 < np.abs(r).max() < 0.09 and 0.02 < np.abs(p).max() < 0.09  # a few degrees
    assert 0.8 < pos[:, 2].min() and pos[:, 2].max() < 1.2
    assert 0.1 < np.ptp(pos[:, 0]) < 0.8 and 0.1 < np.ptp(pos[:, 1]) < 0.8  # tens of cm of drift
    a = traj.acceleration(t)
    fd = (traj.position(t + 1e-4) - 2 * pos + traj.position(t - 1e-4)) / 1e-8
    assert np.abs(a - fd).max() < 1e-5  # the analytic second derivative


def test_short_flights_keep_maneuver_rates():
    short = trajectory.make_trajectory("fast-yaw", 5.0, np.random.default_rng(0))
    assert short.yaw_segments[0].t_start < 2.0 and short.yaw_segments[0].rate == 0.5


def test_camera_poses_follow_groundtruth_and_mounting():
    """Stub renderer: records the pose each frame was rendered at."""
    traj = trajectory.make_trajectory("fast-yaw", 106.0, np.random.default_rng(0))
    cam = simulator.camera_model(roll_deg=30.0)
    calls = []

    def stub(texture, camera, R_WC, p_WC, metres_per_texel, supersample=2, origin=(0.0, 0.0)):
        calls.append((R_WC, p_WC))
        return np.full((camera.height, camera.width), 100.0, np.float32)

    fx = simulator.ImageEffects(exposure_s=5e-3, subframes=5, subframe_step_px=0.25)
    r = simulator.FrameRenderer(traj, cam, np.zeros((4, 4), np.float32), 0.002, fx, 0, stub)
    assert abs(traj.yaw(40.0 + 1e-3) - traj.yaw(40.0 - 1e-3)) > 0.9e-3  # mid-sweep, 0.5 rad/s
    img = r(7, 40.0)  # 0.5 rad/s × 5 ms × 458 px ≈ 1.15 px: 5 renders at 0.25 px apart
    assert img.dtype == np.uint8 and img.shape == (480, 752) and len(calls) == 5
    assert r.subframes(10.0) == 1  # before the sweeps the image moves < 0.25 px in 5 ms
    c, s = math.cos(math.radians(30)), math.sin(math.radians(30))
    R_BS = np.diag([1.0, -1, -1]) @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    for (R_WC, p_WC), dt in zip(calls, np.linspace(-2.5e-3, 2.5e-3, 5)):
        R_WB = rotmat(traj.quaternion(40.0 + dt))
        assert np.allclose(R_WC, R_WB @ R_BS, atol=1e-14)
        assert np.allclose(p_WC, traj.position(40.0 + dt) + R_WB @ [0.02, 0.0, -0.03], atol=1e-14)
        assert R_WC[2, 2] < -0.99  # optical axis points down
    # effects on a flat grey: gain within ±5 %, noise σ ≈ 2 grey levels, deterministic per (seed, frame)
    assert abs(img.mean() / 100.0 - 1.0) <= 0.051 and abs(img.std() / 2.0 - 1.0) < 0.1
    assert np.array_equal(img, r(7, 40.0)) and not np.array_equal(img, r(8, 40.0))


def test_determinism_and_rendered_frames(tmp_path):
    a = simulator.simulate(tmp_path / "a", duration=1.0, seed=5, scenario="fast-yaw")
    b = simulator.simulate(tmp_path / "b", duration=1.0, seed=5, scenario="fast-yaw", workers=1)  # threads don't matter
    c = simulator.simulate(tmp_path / "c", duration=1.0, seed=6, scenario="fast-yaw")
    files = sorted(p.relative_to(a) for p in a.rglob("*") if p.is_file())
    assert len(files) == 20 + 8  # frames + 3 csv + 3 sensor.yaml + simulation.yaml + truth/imu_biases.csv
    assert sorted(p.relative_to(b) for p in b.rglob("*") if p.is_file()) == files
    for f in files:
        assert (a / f).read_bytes() == (b / f).read_bytes(), f
    assert (a / "mav0/imu0/data.csv").read_bytes() != (c / "mav0/imu0/data.csv").read_bytes()
    seq = asl.read_sequence(a)
    img = asl.load_frame(seq.cam, 10)
    assert img.std() > 10  # textured brick floor, not blank


def test_cli_simulate_produces_a_readable_sequence(tmp_path, capsys):
    out = tmp_path / "seq"
    assert cli.main(["simulate", str(out), "--duration", "2", "--scenario", "low-texture", "--seed", "1",
                     "--camera-roll-deg", "90", "--width", "376", "--height", "240"]) == 0
    seq = asl.read_sequence(out)
    assert len(seq.imu.t_ns) == 400 and len(seq.cam.t_ns) == 40
    assert np.array_equal(seq.cam.t_ns, seq.imu.t_ns[::10]) and np.all(np.diff(seq.imu.t_ns) == 5_000_000)
    cam = seq.cam.camera
    assert (cam.width, cam.height) == (376, 240) and abs(cam.fu - 458.654 / 2) < 1e-12
    assert np.allclose(cam.R_BS, [[0, -1, 0], [-1, 0, 0], [0, 0, -1]], atol=1e-15)
    assert asl.load_frame(seq.cam, 39).shape == (240, 376)
    assert "texture: tiles" in (out / "simulation.yaml").read_text()
    # a second run into the same folder needs --overwrite
    assert cli.main(["simulate", str(out), "--duration", "1"]) == 2
    assert "already exists" in capsys.readouterr().err
    assert cli.main(["simulate", str(out), "--duration", "1", "--overwrite"]) == 0
    assert len(asl.read_sequence(out).cam.t_ns) == 20


def test_bad_arguments(tmp_path):
    with pytest.raises(ValueError, match="whole number"):
        simulator.simulate(tmp_path / "x", duration=1.0, cam_rate=30.0)
    with pytest.raises(ValueError, match="unknown scenario"):
        simulator.simulate(tmp_path / "x", duration=1.0, scenario="loop")
