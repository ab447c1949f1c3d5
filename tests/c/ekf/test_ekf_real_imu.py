"""The C filter and pyref on real IMU data (an excerpt of BROAD, tests/data/broad/): step-by-step agreement
and a sane inclination error against the optical reference."""
from pathlib import Path

import numpy as np
import pytest

from support.compare import assert_relative, relative_gaps
from support.ekf_runs import double_cov_tol, double_tol
from support.rounding import in_eps
from hoverfuse.firmware_c.binding import CEkf
from hoverfuse.pyref.reference.ekf import Ekf, EkfSettings

DATA = Path(__file__).resolve().parents[2] / "data" / "broad" / "07_undisturbed_fast_rotation_B_excerpt.npz"
# BROAD's IMU has an uncompensated gyro bias that this bias-free filter can only absorb as rate noise.
TUNED = EkfSettings(gyro_noise_density=3e-3, accel_sigma=1.0)


def inclination_rmse(q_est, q_ref, mask):
    """BROAD's metric: q_err = q_est ⊗ q_ref⁻¹, inclination 2·acos(√(w² + z²)), RMSE in degrees."""
    w0, x0, y0, z0 = (q_est / np.linalg.norm(q_est, axis=1, keepdims=True)).T
    w1, x1, y1, z1 = (q_ref / np.linalg.norm(q_ref, axis=1, keepdims=True) * np.array([1, -1, -1, -1])).T
    w = w0 * w1 - x0 * x1 - y0 * y1 - z0 * z1
    z = w0 * z1 + x0 * y1 - y0 * x1 + z0 * w1
    err = np.degrees(2 * np.arccos(np.clip(np.sqrt(w * w + z * z), 0, 1)))
    ok = mask & np.all(np.isfinite(q_ref), axis=1)
    return float(np.sqrt(np.mean(err[ok] ** 2)))


@pytest.fixture(scope="module")
def broad():
    d = np.load(DATA)
    return (d["imu_gyr"].astype(np.float64), d["imu_acc"].astype(np.float64), d["opt_quat"].astype(np.float64),
            d["movement"], float(d["sampling_rate"]))


@pytest.fixture(scope="module")
def reference_run(broad):
    gyr, acc, _, _, rate = broad
    ref = Ekf(TUNED)
    assert ref.init(acc[0], 0.0) == 0
    q, P = np.empty((len(gyr), 4)), np.empty((len(gyr), 4, 4))
    for k in range(len(gyr)):
        assert ref.predict(gyr[k], 1.0 / rate) == 0 and ref.update_accel(acc[k]) == 0
        q[k], P[k] = ref.q, ref.P
    return q, P


# P relative to each step's max|P_ref| (tests/support/compare.py). Double: tests/support/ekf_runs.py's
# rounding model, run "broad" (measured q 2.5e-15, P 6.6e-14). Float: measured q 8.3e-7, P 8.4e-5, 10x the
# simulated hover's (8e-6): fast real rotations and accel_sigma = 1 give the float rounding a longer memory to
# random-walk in (see test_ekf_cross_check); the bounds 5e-6 and 5e-4 are 6x (2e-5 and 1e-3 had become 24x, 12x).
@pytest.mark.parametrize("precision", ["double", "float"])
def test_c_matches_pyref_on_real_data(broad, reference_run, clib_float, clib_double, precision):
    gyr, acc, _, _, rate = broad
    c = CEkf(TUNED, library=clib_double if precision == "double" else clib_float)
    assert c.init(acc[0], 0.0) == 0
    q, status, P_upper = c.run_batch(gyr, acc, np.full(len(gyr), 1.0 / rate), with_P=True)
    assert set(status) == {0}
    q_ref, P_ref = reference_run
    dq = np.abs(q.astype(np.float64) - q_ref).max()
    iu = np.triu_indices(4)
    P = np.empty((len(gyr), 4, 4))
    P[:, iu[0], iu[1]] = P_upper
    P[:, iu[1], iu[0]] = P_upper
    n = len(gyr)
    tol, cov_tol = (double_tol(n, "broad"), double_cov_tol(n, "broad")) if precision == "double" else (5e-6, 5e-4)
    gP = relative_gaps(P, P_ref).max()
    cond = (lambda g: f" ({in_eps(g, n):.2g} √n·ε)") if precision == "double" else (lambda g: "")
    print(f"\n{precision} C vs pyref on BROAD (fast rotation): max|dq| = {dq:.1e}{cond(dq)}, "
          f"relative dP {gP:.1e}{cond(gP)}")
    assert_relative(P, P_ref, cov_tol, f"{precision} P")
    assert dq <= tol


def test_inclination_error_is_sane(broad, reference_run):
    _, _, opt, movement, _ = broad
    rmse = inclination_rmse(reference_run[0], opt, movement)
    print(f"\ninclination RMSE on the excerpt: {rmse:.2f} deg")
    assert rmse < 3.0


@pytest.mark.parametrize("settings", [TUNED, EkfSettings()], ids=["tuned", "defaults"])
def test_float_build_gives_the_double_builds_inclination_error(broad, clib_float, clib_double, settings):
    """README: the float build gives the double build's BROAD figures to 0.01° (here on the excerpt; the
    four whole trials are bench/c_filter.py's). Measured: 5e-8° tuned, 5e-6° with the defaults."""
    gyr, acc, opt, movement, rate = broad
    rmse = {}
    for lib in (clib_float, clib_double):
        c = CEkf(settings, library=lib)
        assert c.init(acc[0], 0.0) == 0
        q, status = c.run_batch(gyr, acc, np.full(len(gyr), 1.0 / rate))
        assert set(status) == {0}
        rmse[lib.precision] = inclination_rmse(q.astype(np.float64), opt, movement)
    assert 0.5 < rmse["double"] < 5.0  # a real estimate, not a constant
    assert abs(rmse["float"] - rmse["double"]) <= 0.01, rmse
