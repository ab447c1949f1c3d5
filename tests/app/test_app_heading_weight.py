"""The hover defaults of `hoverfuse run` (issue 11's hover targets): the improved visual yaw's σ inflated to
one independent heading per correlation time, the paper visual yaw's σ set by its random walk
(pyref/app/heading_weight.py), and the bias models' shorter gravity pre-filter (RunConfig.bias_accel_tau)."""
import math

import numpy as np
import pytest

from hoverfuse.pyref.app import estimators
from hoverfuse.pyref.app.heading_weight import paper_sigma_for, random_walk_sigma, sigma_scale_for, visual_sigma_scale
from hoverfuse.pyref.app.fusion import RunConfig
from hoverfuse.pyref.reference.bias_ekf import BiasEkf, BiasEkfSettings

G = 9.81
DT = 0.005


def test_scale_is_the_square_root_of_the_frames_per_correlation_time():
    t20 = 1_600_000_000_000_000_000 + np.arange(100, dtype=np.int64) * 50_000_000  # 20 Hz
    assert visual_sigma_scale(t20, 1.0) == pytest.approx(math.sqrt(20.0), rel=1e-12)
    assert visual_sigma_scale(t20, 0.25) == pytest.approx(math.sqrt(5.0), rel=1e-12)
    assert visual_sigma_scale(t20, 0.01) == 1.0   # shorter than a frame interval: frames are independent
    assert visual_sigma_scale(t20, 0.0) == 1.0    # 0 turns it off
    assert visual_sigma_scale(t20[:1], 1.0) == 1.0  # no rate to measure
    t_gap = np.concatenate([t20, t20[-1] + 10_000_000_000 + t20[:50] - t20[0]])  # a 10 s gap: the median rate
    assert visual_sigma_scale(t_gap, 1.0) == pytest.approx(math.sqrt(20.0), rel=1e-12)
    assert sigma_scale_for("bias-accel", t20, 1.0) == sigma_scale_for("bias", t20, 1.0) == visual_sigma_scale(t20, 1.0)
    assert sigma_scale_for("paper", t20, 1.0) == 1.0  # the 4-state filter forgets a heading within frames


def test_run_config_defaults_and_validation():
    c = RunConfig()
    assert c.visual_correlation_s == 0.5 and c.bias_accel_tau == 3.0 and c.visual_walk == 1e-4
    for bad in (dict(visual_correlation_s=math.nan), dict(visual_correlation_s=-1.0),
                dict(visual_walk=math.inf), dict(visual_walk=-1e-4)):
        with pytest.raises(ValueError):
            RunConfig(**bad).validate()


def test_bias_settings_take_the_librarys_pre_filter_tau():
    class Sensor:
        gyroscope_noise_density = gyroscope_random_walk = accelerometer_random_walk = 0.0

    class Imu:
        sensor = Sensor()

    assert estimators.bias_settings(Imu(), RunConfig()).accel_tau == BiasEkfSettings().accel_tau == 3.0
    assert estimators.bias_settings(Imu(), RunConfig(bias_accel_tau=0.5)).accel_tau == 0.5  # the option


def _keyframe_heading(rng, n_frames, per_key=20, key_sigma=6e-4, white=1e-4):
    """A visual yaw error like the improved mode's: each key (per_key frames) has an offset shared by all its
    frames, plus white noise per frame; the reported σ is honest per frame, sqrt(key_sigma² + white²)."""
    keys = np.arange(n_frames) // per_key
    err = rng.normal(0.0, key_sigma, keys[-1] + 1)[keys] + rng.normal(0.0, white, n_frames)
    return err, np.full(n_frames, math.hypot(key_sigma, white))


def _yaw_coverage(scale, seconds=10.0, seed=3, per_key=20):
    """Fraction of samples after 4 s with |yaw error| ≤ 3σ_z, the filter at rest-free hover (level, still
    body, noisy IMU) fed the keyframe-correlated heading at 20 Hz with σ times ``scale``."""
    rng = np.random.default_rng(seed)
    n = int(seconds / DT)
    frames = np.arange(0, n, 10)
    err, sigma = _keyframe_heading(rng, len(frames), per_key)
    s = BiasEkfSettings(rest_gyro_threshold=1e-9)  # no zero-rate updates: the heading alone holds the yaw
    f = BiasEkf(s)
    f.init(np.array([0.0, 0.0, G]), 0.0)
    inside, j = [], 0
    for k in range(n):
        f.predict(rng.normal(0.0, s.gyro_noise_density / math.sqrt(DT), 3), DT)
        f.update_accel(np.array([0.0, 0.0, G]) + rng.normal(0.0, 0.02, 3))
        if j < len(frames) and frames[j] == k:
            f.update_heading(float(err[j]), float(sigma[j] * scale))
            j += 1
        if k * DT >= 4.0:
            q = f.q
            yaw = math.atan2(2 * (q[0] * q[3] + q[1] * q[2]), 1 - 2 * (q[2] ** 2 + q[3] ** 2))
            inside.append(abs(yaw) <= 3.0 * f.sigma()[2])
    return float(np.mean(inside))


@pytest.mark.parametrize("per_key", [5, 20])
def test_inflated_visual_sigma_covers_a_keyframe_correlated_heading_error(per_key):
    """Keys of 0.25 s and 1 s (5 and 20 frames at 20 Hz), four seeds each: with σ inflated by the pipeline's
    default (√10 at 20 Hz: a 0.5 s correlation time) every run keeps ≥ 95 % inside ±3σ; taking each frame as
    independent, the 1 s keys leave the mean coverage far below (the filter's yaw σ falls below its error).
    Keys longer than 1 s are not covered (bench/bias_filter.py --diagnose measures the scenarios')."""
    t20 = np.arange(100, dtype=np.int64) * 50_000_000
    scale = visual_sigma_scale(t20, RunConfig().visual_correlation_s)
    assert scale == pytest.approx(math.sqrt(10.0), rel=1e-12)
    weighted = [_yaw_coverage(scale, seed=s, per_key=per_key) for s in range(1, 5)]
    assert min(weighted) >= 0.95
    if per_key == 20:
        raw = [_yaw_coverage(1.0, seed=s, per_key=per_key) for s in range(1, 5)]
        assert np.mean(raw) < 0.85, raw


def _peak_tilt_error(tau, bias=4e-3, seconds=6.0):
    """Level, still body; the gyro reads a constant x bias the filter starts without (rest off): the
    pre-filtered gravity lags the gyro-propagated frame by about τ·g·bias until b_g is learnt."""
    s = BiasEkfSettings(accel_tau=tau, rest_gyro_threshold=1e-9, level_time=0.0)  # the lag from the first sample
    f = BiasEkf(s)
    f.init(np.array([0.0, 0.0, G]), 0.0)
    worst = 0.0
    for _ in range(int(seconds / DT)):
        f.predict(np.array([bias, 0.0, 0.0]), DT)
        f.update_accel(np.array([0.0, 0.0, G]))
        q = f.q
        worst = max(worst, abs(math.atan2(2 * (q[0] * q[1] + q[2] * q[3]), 1 - 2 * (q[1] ** 2 + q[2] ** 2))))
    return worst


def test_shorter_pre_filter_lags_less_while_the_gyro_bias_is_learnt():
    long, short = _peak_tilt_error(3.0), _peak_tilt_error(1.0)
    assert long > 2.0 * short
    assert short < 1.0 * 4e-3  # below the steady lag τ·bias (rad) of τ = 1 s: b_g is being learnt


def test_fusion_hands_the_filter_the_inflated_visual_sigma(tmp_path, monkeypatch):
    from hoverfuse.pyref.app import fusion, track
    from hoverfuse.pyref.sim.simulator import simulate
    seq = simulate(tmp_path / "hover", duration=1.0, seed=5, width=376, height=240)
    sigmas = {}

    def record(self, k, yaw, sigma, _orig=track.Track.heading):
        sigmas.setdefault(key, []).append(sigma)
        return _orig(self, k, yaw, sigma)

    monkeypatch.setattr(track.Track, "heading", record)
    for key, config in (("raw", RunConfig(visual_mode="improved", visual_correlation_s=0.0, progress=False)),
                        ("default", RunConfig(visual_mode="improved", progress=False)),
                        ("paper", RunConfig(model="paper", visual_mode="improved", progress=False)),
                        ("walk", RunConfig(visual_mode="paper", progress=False)),
                        ("paper walk", RunConfig(model="paper", visual_mode="paper", progress=False))):
        fusion.run(seq, tmp_path / key, config)
    # the first heading: same frame, same filter state before it, so the visual's σ is the same
    assert sigmas["raw"][0] > 0
    assert sigmas["default"][0] == pytest.approx(sigmas["raw"][0] * math.sqrt(10.0), rel=1e-9)  # 0.5 s at 20 Hz
    # paper mode: every heading gets the random walk's σ (the simulator's sensor.yaml noise), the 4-state
    # filter its own heading_sigma (None)
    walk = random_walk_sigma(np.arange(20) * 50_000_000, 1e-4, 1.6968e-4, 1.9393e-5)
    assert len(sigmas["walk"]) > 10 and sigmas["walk"] == pytest.approx([walk] * len(sigmas["walk"]), rel=1e-6)
    assert set(sigmas["paper walk"]) == {None}
    # the 4-state filter: not inflated. Its first keyframe is a frame earlier (no levelling window to wait
    # for) and its own attitude levels the frames, so the σ are other frames': equal medians within 20 %,
    # where the inflation would make them √10 = 3.2 times
    assert np.median(sigmas["paper"]) == pytest.approx(np.median(sigmas["raw"]), rel=0.2)


def test_random_walk_sigma_puts_the_filters_yaw_loop_at_the_spectral_crossover():
    """Independent check of σ = (q_v − q_g)/sqrt(q_b Δ): the steady-state Kalman filter of (yaw, bias) with
    that heading σ at 20 Hz (Riccati iteration) has its closed-loop natural frequency at the crossover
    ω_c = sqrt(q_b / (q_v − q_g)) of the visual walk's and the gyro's error spectra (the gyro's angle random
    walk only damps the loop), and 0.04 rad for the simulator's noise and a 1e-4 rad step."""
    dt, step, density, walk = 0.05, 1e-4, 1.6968e-4, 1.9393e-5
    t = np.arange(50, dtype=np.int64) * 50_000_000
    sigma = random_walk_sigma(t, step, density, walk)
    assert sigma == pytest.approx(0.0395, abs=5e-4)
    q_v, q_g, q_b = step ** 2 / dt, density ** 2, walk ** 2
    F, H = np.array([[1.0, -dt], [0.0, 1.0]]), np.array([[1.0, 0.0]])
    Q = np.diag([q_g * dt, q_b * dt])
    P = np.eye(2)
    for _ in range(20000):
        P = F @ P @ F.T + Q
        K = P @ H.T / (H @ P @ H.T + sigma ** 2)
        P = (np.eye(2) - K @ H) @ P
    poles = np.log(np.linalg.eigvals((np.eye(2) - K @ H) @ F).astype(complex)) / dt
    omega_n = math.sqrt(abs(poles[0] * poles[1]))
    assert omega_n == pytest.approx(math.sqrt(q_b / (q_v - q_g)), rel=1e-6)
    assert math.isnan(random_walk_sigma(t, 1e-5, density, walk))  # a walk below the gyro's: no crossover
    assert math.isnan(random_walk_sigma(t, 0.0, density, walk))  # no step
    assert math.isnan(random_walk_sigma(t[:1], step, density, walk))  # no frame rate


def test_paper_sigma_applies_to_the_bias_models_in_paper_mode_only_and_never_below_heading_sigma():
    t = np.arange(50, dtype=np.int64) * 50_000_000
    s = BiasEkfSettings(gyro_noise_density=1.6968e-4, gyro_random_walk=1.9393e-5, heading_sigma=0.01)
    walk = random_walk_sigma(t, 1e-4, s.gyro_noise_density, s.gyro_random_walk)
    assert paper_sigma_for("bias", "paper", t, 1e-4, s) == paper_sigma_for("bias-accel", "paper", t, 1e-4, s) == walk
    assert paper_sigma_for("paper", "paper", t, 1e-4, s) is None  # the 4-state filter: its heading_sigma
    assert paper_sigma_for("bias", "improved", t, 1e-4, s) is None  # improved frames carry their own σ
    assert paper_sigma_for("bias", "paper", t, 1e-5, s) is None  # no crossover: heading_sigma
    small = random_walk_sigma(t, 5e-5, s.gyro_noise_density, s.gyro_random_walk)
    assert 0 < small < s.heading_sigma and paper_sigma_for("bias", "paper", t, 5e-5, s) == s.heading_sigma
