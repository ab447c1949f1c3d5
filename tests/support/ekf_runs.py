"""The paper filter's test sequences and the C-against-pyref tolerances that several test files share."""
import numpy as np

from hoverfuse.pyref.reference.ekf import error_covariance
from hoverfuse.pyref.sim.simulator import imu_timestamps, synthesize_imu
from hoverfuse.pyref.sim.trajectory import make_trajectory

# Tolerances (issue #2). Double: both sides round the same exact algebra in double, and the filter is
# contractive, so differences stay at a few ulps of q and P. Float: storing q in float adds ~6e-8 of
# rounding per step in every direction. Tilt rounding is pulled back by every accelerometer update, but
# yaw rounding only by the heading updates, so it random-walks with their time constant τ (in steps):
# |Δq| ~ 6e-8·√(τ/2). With the pipeline's settings (test_ekf_cross_check.SETTINGS) τ ≈ 300 and the gap stays ~1e-6; with
# 20x less process noise and 2x more heading noise, τ ≈ 5000 and it reaches ~1e-5.
DOUBLE_TOL = 1e-12
FLOAT_TOL = 1e-5

# Covariances (P and Σ), relative to each step's max|P_ref| (tests/support/compare.py). Double: measured 4e-14 here
# (1e-10 is the bound, a 1000x margin that still sees any change of formula). Float: Σ carries the
# same random walk of ~6e-8 relative rounding per step as q, and P = E(q) Σ E(q)ᵀ adds 2|Δq|; measured
# 8e-6 on this run, 2.5e-5 on the gated one: 1e-4 bounds both, 10x below the 1e-3.
DOUBLE_COV_TOL = 1e-10
FLOAT_COV_TOL = 1e-4


def hover(n, seed=3):
    rng = np.random.default_rng(seed)
    t_ns = imu_timestamps(n / 200.0, 200.0)
    sim = synthesize_imu(make_trajectory("hover", n / 200.0, rng), t_ns, rng)
    q = sim.q
    yaw_true = np.arctan2(2 * (q[:, 0] * q[:, 3] + q[:, 1] * q[:, 2]),
                          q[:, 0] ** 2 + q[:, 1] ** 2 - q[:, 2] ** 2 - q[:, 3] ** 2)
    heading = np.unwrap(yaw_true) + rng.normal(0.0, 0.01, n)  # a visual yaw: continuous, noisy
    return t_ns, sim.gyro, sim.accel, heading


def sigma_of(f):
    """Σ of a filter: the C stores it, the 4-state reference gives it as E(q)ᵀ P E(q)."""
    return f.Sigma if hasattr(f, "Sigma") else error_covariance(f.q, f.P)

GATED = dict(heading_sigma=0.02, accel_norm_gate=0.15, accel_innovation_gate=16.27,  # chi2(3) 99.9 %
             heading_innovation_gate=13.82)                                           # chi2(2) 99.9 %


def gated_sequence(n=3000, seed=11):
    """(gyro, acc, dt, yaw, acc0, yaw0): a hover at 200 Hz, heading every 10th sample (NaN elsewhere),
    with bursts of dynamic acceleration (|a| +30 %: the norm gate; a 3 m/s^2 sideways push at 1 g: the
    innovation gate) and heading outliers (+1.2 rad: the heading gate)."""
    t_ns, gyro, acc, heading = hover(n + 1, seed=seed)
    acc = acc.copy()
    rng = np.random.default_rng(seed)
    for start in rng.choice(np.arange(200, n - 50), 12, replace=False):
        acc[start:start + 20] *= 1.3
    for start in rng.choice(np.arange(200, n - 50), 8, replace=False):
        side = np.cross(acc[start], [0.0, 0.0, 1.0]) + np.array([1.0, 0.0, 0.0])
        acc[start:start + 15] += 3.0 * side / np.linalg.norm(side)
    yaw = np.full(n + 1, np.nan)
    yaw[::10] = heading[::10]
    outliers = rng.choice(np.arange(20, n // 10), 15, replace=False) * 10
    yaw[outliers] += 1.2
    dt = np.diff(t_ns) * 1e-9
    return gyro[1:], acc[1:], dt, yaw[1:], acc[0], float(heading[0])
