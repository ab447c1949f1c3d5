"""The hover the bias filter's C tests feed (batch contract, M4F bit-exactness): a gentle turning hover with
a gyro bias, a still phase for the rest detector and a heading every 10th sample; each test then adds its
own hostile samples."""
import numpy as np


def hover_with_rest(n: int, seed: int, still: slice):
    """(gyro, acc, dt, yaw) of n samples at 200 Hz, the body still over `still` (seeded here)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.005
    bias = np.array([0.004, -0.003, 0.002])
    gyro = np.column_stack([0.05 * np.sin(0.7 * t), 0.04 * np.cos(0.5 * t), 0.4 * np.sin(0.2 * t)])
    gyro += bias + rng.normal(0, 2e-3, (n, 3))
    acc = np.array([0.0, 0.0, 9.81]) + rng.normal(0, 0.3, (n, 3))
    k = still.stop - still.start
    gyro[still] = bias + rng.normal(0, 2e-3, (k, 3))
    acc[still] = np.array([0.0, 0.0, 9.81]) + rng.normal(0, 0.02, (k, 3))
    dt = np.full(n, 0.005)
    yaw = np.full(n, np.nan)
    yaw[::10] = rng.normal(0, 0.05, len(yaw[::10]))
    return gyro, acc, dt, yaw
