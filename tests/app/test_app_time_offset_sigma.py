"""calibrate-time's standard errors against the spread of its estimates over many noise draws: visual
increments whose errors are correlated over neighbouring frames (as the paper-mode yaw's are in a flight,
where they follow the motion) make the white-noise standard error too small; the correlated one
(Newey-West over CORRELATION_LAGS frames) must match the spread."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from hoverfuse.pyref.app import time_offset
from hoverfuse.pyref.datasets import asl
from hoverfuse.pyref.sim import simulator

T0 = 1_600_000_000_000_000_000
A, W = 1.2, 2 * np.pi * 0.4  # rad/s, rad/s: a turn of 1.2 sin(W t) rad/s about body z


def _angle(t):
    return A / W * (1 - np.cos(W * t))


def _sequence() -> asl.Sequence:
    """10 s of IMU samples at 200 Hz, each the exact mean rate over its interval."""
    t = np.arange(2000) * 0.005
    gyro = np.zeros((len(t), 3))
    gyro[1:, 2] = np.diff(_angle(t)) / 0.005
    imu = asl.ImuData(T0 + np.arange(2000, dtype=np.int64) * 5_000_000, gyro, np.zeros((len(t), 3)),
                      asl.ImuSensor(200.0, 1e-4, None, 1e-3, None))
    cam = asl.CameraData(t_ns=None, files=[], camera=simulator.camera_model(64, 48))
    return asl.Sequence(root=Path("synthetic"), imu=imu, cam=cam, groundtruth=None)


def _increments(rng, sigma: float) -> time_offset.Increments:
    """Frame increments over (t - 50 ms, t], their error the mean of 3 neighbouring white draws: correlation
    2/3 at one frame, 1/3 at two, none beyond."""
    tb = np.arange(0.2, 9.8, 0.05)
    white = rng.normal(0.0, sigma * np.sqrt(3.0), len(tb) + 2)
    noise = (white[:-2] + white[1:-1] + white[2:]) / 3.0
    stamp = lambda x: T0 + np.round(x * 1e9).astype(np.int64)  # noqa: E731
    return time_offset.Increments(stamp(tb - 0.05), stamp(tb), _angle(tb) - _angle(tb - 0.05) + noise, len(tb))


def test_the_correlated_standard_error_matches_the_spread_and_the_white_one_does_not():
    """100 draws. The mean correlated σ against the estimates' spread: within 0.65-1.3x. Expected 0.88x:
    Bartlett's weights keep 1 + 2(0.75·2/3 + 0.5·1/3) = 2.33 of the noise's variance factor, 3, and
    √(2.33/3) = 0.88; a spread from 100 draws is itself 7 % uncertain, so 3 of those below is 0.70, and the
    fitted bias rate takes a little more (measured 0.81; 0.76-0.89 with three other seeds). The white σ
    against the spread: below 0.75x; expected √(1/3) = 0.58x, since the variance factor of this noise,
    1 + 2(2/3 + 1/3), is 3 (measured 0.55; 0.52-0.60 with three other seeds)."""
    seq = _sequence()
    rng = np.random.default_rng(7)
    fits = [time_offset.estimate(seq, _increments(rng, 1e-4)) for _ in range(100)]
    spread = float(np.std([f.offset_s for f in fits], ddof=1))
    corr = float(np.mean([f.sigma_corr_s for f in fits]))
    white = float(np.mean([f.sigma_s for f in fits]))
    assert 0.65 < corr / spread < 1.3
    assert white / spread < 0.75

