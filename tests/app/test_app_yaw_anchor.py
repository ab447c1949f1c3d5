"""The visual chain's anchor (pyref/app/yaw_anchor.py): the offset removed from the headings once the gyro
bias is known, the variance added to the fused yaw's σ, and a vibrating hover whose yaw it makes consistent."""
import math
from types import SimpleNamespace

import numpy as np
import pytest

from hoverfuse.pyref.app import outputs, yaw_anchor
from hoverfuse.pyref.app.fusion import RunConfig, run
from hoverfuse.pyref.app.yaw_anchor import KNOWN, STILL_TURN, YawAnchor
from hoverfuse.pyref.evaluation.evaluate import evaluate_run
from hoverfuse.pyref.reference import quaternion as quat
from hoverfuse.pyref.sim.simulator import simulate

N_EXTRA = len(outputs.EXTRA_COLUMNS)


def _bias_filter(q, bg, P_bg, sigma_z):
    """A stand-in bias filter: what YawAnchor reads (q, impl.bg, impl.P) and extra_columns' σ_z."""
    P = np.zeros((6, 6))
    P[3:6, 3:6] = P_bg
    extra = [0.0] * N_EXTRA
    extra[yaw_anchor.SIGMA_Z] = sigma_z
    return SimpleNamespace(q=np.asarray(q, float), euler=np.array(quat.to_euler(q)),
                           impl=SimpleNamespace(bg=np.asarray(bg, float), P=P), extra_columns=lambda: extra)


def test_the_offset_is_removed_once_the_bias_is_known_and_then_stays():
    q = quat.from_euler(0.1, -0.2, 0.03)  # the yaw turned by less than STILL_TURN since init (yaw 0)
    u = quat.to_rotation_matrix(q)[2, :]  # the body frame's world vertical, computed here
    a = YawAnchor(gyro_noise_density=2e-4)
    a.at_init(_bias_filter(q, [0, 0, 0], np.eye(3) * 4e-4, sigma_z=0.05), t_ns=0)
    a.start(_bias_filter(q, [0.001, 0, 0], np.eye(3) * 4e-4, sigma_z=0.06), t_ns=2_000_000_000)  # 2 s later
    growth = 0.06 ** 2 - 0.05 ** 2
    assert a.heading(_bias_filter(q, [0.003, 0, 0], np.eye(3) * 4e-4, 0.01), 10, 1.0) == 1.0  # not known yet
    known_P = np.eye(3) * 1e-9  # left = 4 x 1e-9 + 4e-8 x 2 < KNOWN x growth
    b_now = np.array([0.004, 0.001, -0.002])
    offset = 2.0 * float(u @ (b_now - [0.001, 0, 0]))
    assert a.heading(_bias_filter(q, b_now, known_P, 0.01), 20, 1.0) == pytest.approx(1.0 - offset, abs=1e-15)
    # fixed from then on, whatever the bias does next
    assert a.heading(_bias_filter(q, [9, 9, 9], known_P, 0.01), 30, 1.0) == pytest.approx(1.0 - offset, abs=1e-15)
    left = 4.0 * 1e-9 + 2e-4 ** 2 * 2.0
    assert left <= KNOWN * growth
    assert [v for _, v in a.notes] == pytest.approx([growth, left, left], rel=1e-12)


def test_a_start_after_a_turn_keeps_its_headings_and_adds_the_variance_growth():
    a = YawAnchor(gyro_noise_density=2e-4)
    a.at_init(_bias_filter(quat.from_euler(0, 0, 0.0), [0, 0, 0], np.eye(3) * 4e-4, sigma_z=0.05), t_ns=0)
    turned = quat.from_euler(0, 0, STILL_TURN + 0.05)  # the body turned before the chain started
    a.start(_bias_filter(turned, [0.001, 0, 0], np.eye(3) * 4e-4, sigma_z=0.06), t_ns=2_000_000_000)
    known = _bias_filter(turned, [0.004, 0.001, -0.002], np.eye(3) * 1e-9, 0.01)
    assert a.heading(known, 20, 1.0) == 1.0
    assert a.notes == [(20, pytest.approx(0.06 ** 2 - 0.05 ** 2))]


def test_a_filter_without_bias_keeps_its_headings_and_adds_its_yaw_variance_growth():
    plain = SimpleNamespace(euler=np.zeros(3), extra_columns=lambda: [0.0] * 8 + [0.02] + [0.0] * (N_EXTRA - 9))
    a = YawAnchor(gyro_noise_density=0.0)
    a.at_init(SimpleNamespace(euler=np.zeros(3), extra_columns=lambda: [0.0] * 8 + [0.01] + [0.0] * (N_EXTRA - 9)), 0)
    a.start(plain, 1_000_000_000)
    assert a.heading(plain, 5, -0.3) == -0.3
    assert a.notes == [(5, pytest.approx(0.02 ** 2 - 0.01 ** 2))]


def test_widen_adds_each_rows_variance_from_the_first_heading_and_keeps_the_cross_covariances():
    rng = np.random.default_rng(4)
    extra = rng.uniform(0.001, 0.01, (10, N_EXTRA))
    extra[:, [yaw_anchor.RHO_XZ, yaw_anchor.RHO_YZ]] = rng.uniform(-0.9, 0.9, (10, 2))
    before = extra.copy()
    a = YawAnchor(0.0)
    a.notes = [(3, 4e-6), (6, 1e-6)]
    assert a.widen(extra) == pytest.approx(2e-3)
    z = yaw_anchor.SIGMA_Z
    np.testing.assert_array_equal(extra[:3], before[:3])
    var = np.array([4e-6] * 3 + [1e-6] * 4)
    np.testing.assert_allclose(extra[3:, z] ** 2, before[3:, z] ** 2 + var, rtol=1e-12)
    for col in (yaw_anchor.RHO_XZ, yaw_anchor.RHO_YZ):  # ρ σ_z: the covariance with x (y) is unchanged
        np.testing.assert_allclose(extra[3:, col] * extra[3:, z], before[3:, col] * before[3:, z], rtol=1e-12)


@pytest.fixture(scope="module")
def vibrating(tmp_path_factory):
    root = tmp_path_factory.mktemp("anchor")
    seq = simulate(root / "vibration", duration=16.0, seed=5, width=376, height=240, scenario="vibration")
    summary = run(seq, root / "run", RunConfig(progress=False))
    return seq, root / "run", summary


def test_a_vibrating_hovers_fused_yaw_is_inside_its_three_sigma(vibrating):
    seq, out, summary = vibrating
    report = evaluate_run(out, seq, out / "eval", plots=False)
    att = report["consistency"]["fused"]["attitude"]
    # measured 1.00 on every axis; without the anchor the yaw was inside for 12 % of the samples (an offset of
    # 5 mrad against a σ of 1.5): the first keyframe waits 1.6 s for the tilt while the unknown bias turns it
    assert min(att["inside_3sigma"]) >= 0.95
    # the σ added at first is the filter's yaw variance grown over those 1.6 s (measured 0.031 rad: the
    # 0.02 rad/s bias prior times 1.6 s), well above the offset itself
    assert 0.02 < summary["yaw_anchor_sigma"] < 0.04
    # the offset removed: yaw RMSE over the run measured 2.8 mrad, 5.4 without it
    assert report["fused"]["errors"]["yaw"]["rmse"] < 4e-3
