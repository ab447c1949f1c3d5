"""The paper filter's test sequences and the C-against-pyref tolerances that several test files share."""
import numpy as np

from hoverfuse.pyref.reference.ekf import error_covariance
from hoverfuse.pyref.sim.simulator import imu_timestamps, synthesize_imu
from hoverfuse.pyref.sim.trajectory import make_trajectory
from support.rounding import double_walk

# Tolerances. Double: both sides round the same exact algebra in double, in a different order, and the
# filter is contractive in tilt, so the gaps stay at the rounding model of tests/support/rounding.py,
# condition · √n · ε (scale 1: a unit q; P and Σ relative to each step's max|P_ref|, tests/support/compare.py).
# The conditions (q, P and Σ) per run, round numbers 4-7x the measured ones (gap / √n·ε, printed by the tests):
DOUBLE_CONDITION = {
    "hover": (0.2, 8.0),     # test_ekf_cross_check, 21,388 steps: measured q 0.041, P 1.1, Σ 1.4
    "options": (0.5, 20.0),  # its kernel options, 2,000 steps: q 0.13 / 0.07, P 3.3 / 2.8, Σ 4.2 / 3.5
    "gated": (0.3, 50.0),    # test_ekf_gating_cross_check, 3,000 steps: q 0.064, P 8, Σ 10
    "broad": (1.0, 30.0),    # test_ekf_real_imu, BROAD's 4,000 samples: q 0.18, P 4.7
    "short": (1.0, 20.0),    # test_state_is_the_references_error_covariance, 400 steps: Σ 3.6 (q unused)
}


def double_tol(n_steps, run):
    """The bound on max|Δq| of the double C against pyref after n_steps of the named run."""
    return double_walk(n_steps, 1.0, DOUBLE_CONDITION[run][0])


def double_cov_tol(n_steps, run):
    """The bound on the per-step relative ΔP and ΔΣ of the double C against pyref after n_steps."""
    return double_walk(n_steps, 1.0, DOUBLE_CONDITION[run][1])


# Float: storing q in float adds ~6e-8 of rounding per step in every direction. Tilt rounding is pulled back
# by every accelerometer update, but yaw rounding only by the heading updates, so it random-walks with their
# time constant τ (in steps): |Δq| ~ 6e-8·√(τ/2). With the pipeline's settings (test_ekf_cross_check.SETTINGS)
# τ ≈ 300 and the gap stays ~1e-6: measured 7.4e-7 on the hover, 5.8e-7 on the gated run; 5e-6 is 7x and 9x
# (1e-5, for 20x less process noise and 2x more heading noise, τ ≈ 5000, had become 14x and 17x).
FLOAT_TOL = 5e-6
# Float covariances: Σ carries the same random walk of ~6e-8 relative rounding per step as q, and
# P = E(q) Σ E(q)ᵀ adds 2|Δq|; measured P 6.0e-6, Σ 8.3e-6 on the hover (bound 5e-5: 6x) and P 2.5e-5,
# Σ 5.1e-5 on the gated run (bound 1e-4: 2x).
FLOAT_COV_TOL = {"hover": 5e-5, "gated": 1e-4}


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
