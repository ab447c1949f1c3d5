"""`hoverfuse run --model` and the bias models' columns of estimates.csv; `hoverfuse evaluate`'s consistency,
NEES and bias errors against the simulator's truth/."""
import json

import numpy as np
import pytest

from hoverfuse.pyref.app import estimators
from hoverfuse.pyref.app.outputs import ESTIMATE_HEADER, EXTRA_COLUMNS
from hoverfuse.pyref.app.fusion import RunConfig, run
from hoverfuse.pyref.datasets import asl
from hoverfuse.pyref.evaluation.consistency import WARMUP_S, covariance
from hoverfuse.pyref.evaluation.evaluate import evaluate_run
from hoverfuse.pyref.reference.bias_ekf import BiasEkfSettings
from hoverfuse.pyref.sim import truth
from hoverfuse.pyref.sim.simulator import simulate


@pytest.fixture(scope="module")
def seq(tmp_path_factory):
    return simulate(tmp_path_factory.mktemp("bseq") / "hover", duration=14.0, seed=12, width=376, height=240)


@pytest.fixture(scope="module")
def runs(seq, tmp_path_factory):
    out = {}
    for model in estimators.MODELS:
        d = tmp_path_factory.mktemp(f"run_{model}")
        run(seq, d, RunConfig(model=model, visual_mode="improved", progress=False))
        out[model] = d
    return out


def _columns(path):
    header = path.read_text().split("\n", 1)[0]
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    return header, {name: data[:, i] for i, name in enumerate(header.lstrip("#").split(","))}


def test_default_model_is_a_bias_filter():
    assert RunConfig().model == "bias"  # the C library's (tests/app/test_app_defaults.py)


@pytest.mark.parametrize("model", estimators.MODELS)
def test_estimates_gain_the_bias_columns_after_the_old_ones(runs, model):
    header, c = _columns(runs[model] / "estimates.csv")
    assert header == ESTIMATE_HEADER
    assert header.split(",")[-13:] == list(EXTRA_COLUMNS)
    assert header.startswith("#timestamp [ns],q0,q1,q2,q3,roll,pitch,yaw,P00,P11,P22,P33,innov_ax")
    sigma = np.column_stack([c["sigma_x"], c["sigma_y"], c["sigma_z"]])
    assert np.all(np.isfinite(sigma)) and np.all(sigma > 0)
    rho = np.column_stack([c["rho_xy"], c["rho_xz"], c["rho_yz"]])
    assert np.all(np.abs(rho) < 1)  # finite, and C = D ρ D positive definite
    assert np.all(np.linalg.eigvalsh(covariance(sigma, rho)) > 0)
    assert np.all(c["rest"] == 0)  # hovering: never still
    assert np.isfinite(c["bg_x"]).all() == (model != "paper")
    assert np.isfinite(c["ba_x"]).all() == (model == "bias-accel")
    assert np.isnan(c["ba_x"]).all() == (model != "bias-accel")
    summary = json.loads((runs[model] / "summary.json").read_text())
    assert summary["config"]["model"] == model


def test_bias_estimates_track_the_truth(seq, runs):
    _, c = _columns(runs["bias"] / "estimates.csv")
    b = truth.read_biases(seq)
    late = slice(len(b.t_ns) // 2, None)  # after 7 s
    err = np.column_stack([c["bg_x"], c["bg_y"], c["bg_z"]])[late] - b.gyro[late]
    assert np.abs(err[:, 2]).max() < 1e-3  # the vertical one through the heading
    assert np.abs(err).max() < 3e-3


def _late_rmse(path, biases, prefix):
    """RMSE per axis of the bias columns against the truth after the warm-up, computed here directly."""
    _, c = _columns(path)
    t = np.loadtxt(path, delimiter=",", skiprows=1, usecols=0, dtype=np.int64)
    assert np.array_equal(t, biases.t_ns)  # the simulator's truth is per IMU sample
    late = (t - t[0]) * 1e-9 >= WARMUP_S
    true = biases.gyro if prefix == "bg" else biases.accel
    e = np.column_stack([c[f"{prefix}_{a}"] for a in "xyz"])[late] - true[late]
    return np.sqrt(np.mean(e * e, axis=0))


def test_evaluate_reports_consistency_nees_and_bias_errors(seq, runs):
    report = evaluate_run(runs["bias-accel"], seq, runs["bias-accel"] / "eval")
    c, b = report["consistency"], truth.read_biases(seq)
    for key, name in (("fused", "estimates.csv"), ("imu_only", "estimates_imu_only.csv")):
        att = c[key]["attitude"]
        assert att["samples"] == 800 and att["nees"] == "full"  # 14 s at 200 Hz, after the 10 s warm-up
        # measured: full 0.81 fused, 0.14 IMU only; diagonal 0.79, 0.17: underconfident on this clean 14 s
        # hover, whose tilt errors are below the (σ_ba/g)² the levelling window's variance holds for the
        # accelerometer bias (docs/bias_filter.md "Levelling and the measured spreads"); the fused yaw's
        # NEES is the chain anchor's (pyref/app/yaw_anchor.py: 0.26 before its offset was removed); bounds
        # that a σ off by 2 either way (NEES ×4 or ×¼) fails
        low, high = (0.2, 3.2) if key == "fused" else (0.035, 0.68)
        for nees in (att["mean_nees_full"], att["mean_nees_diagonal"]):
            assert low < nees < high
        assert min(att["inside_3sigma"][0:2]) >= 0.95  # issue 11's target: roll and pitch for both filters
        for prefix, field in (("bg", "gyro_bias"), ("ba", "accel_bias")):
            direct = _late_rmse(runs["bias-accel"] / name, b, prefix)
            np.testing.assert_allclose(c[key]["bias"][field]["rmse"], direct, rtol=1e-9)
    assert min(c["fused"]["attitude"]["inside_3sigma"]) >= 0.95
    # the vertical gyro bias: observable through the headings (3e-5 rad/s), not without them (3e-3)
    assert c["fused"]["bias"]["gyro_bias"]["rmse"][2] < 1e-4 < 1e-3 < c["imu_only"]["bias"]["gyro_bias"]["rmse"][2]
    assert c["fused"]["bias"]["gyro_bias"]["max_abs"][2] < 1e-3
    assert "bias.png" in report["plots"] and (runs["bias-accel"] / "eval" / "bias.png").is_file()
    assert "## Consistency and biases" in (runs["bias-accel"] / "eval" / "report.md").read_text()
    paper = evaluate_run(runs["paper"], seq, runs["paper"] / "eval", plots=False)["consistency"]
    assert paper["fused"]["bias"]["gyro_bias"] is None  # not estimated
    assert 1.5 < paper["fused"]["attitude"]["mean_nees_full"] < 6.0  # measured 3.18: δ = 2 δ_Σ, not δ_Σ


RATE = 200.0


def _still_and_turning(root):
    """An IMU-only sequence: still 4 s, a 1 rad/s turn about the vertical 2 s, still 5 s (gyro bias
    0.01 rad/s, white noise); a turn about the vertical leaves the level accelerometer's reading as it is."""
    rng = np.random.default_rng(4)
    n = int(11 * RATE)
    t = np.arange(n) / RATE
    gyro = np.array([0.01, -0.006, 0.004]) + rng.normal(0, 1e-3, (n, 3))
    gyro[(t >= 4.0) & (t < 6.0), 2] += 1.0
    acc = np.array([0.0, 0.0, 9.81]) + rng.normal(0, 0.02, (n, 3))
    sensor = asl.ImuSensor(RATE, 1.7e-4, 1e-4, 2e-3, 1e-3)
    asl.write_imu(root, asl.ImuData(t_ns=1_000_000_000 + np.arange(n) * 5_000_000, gyro=gyro, accel=acc,
                                    sensor=sensor))
    return t


@pytest.mark.parametrize("backend", ["c", "python"])
def test_rest_column_is_one_while_still_after_the_detector_window_and_zero_while_turning(tmp_path, backend):
    t = _still_and_turning(tmp_path / "seq")
    run(tmp_path / "seq", tmp_path / "out", RunConfig(backend=backend, progress=False))
    s = BiasEkfSettings()
    # after the turn the low-passed rate (τ_rest) must first decay from 1 rad/s below the threshold
    back = 6.0 + s.rest_tau * np.log(1.0 / s.rest_gyro_threshold) + s.rest_time  # 9.2 s
    for name in ("estimates.csv", "estimates_imu_only.csv"):
        rest = _columns(tmp_path / "out" / name)[1]["rest"]
        assert set(np.unique(rest)) == {0.0, 1.0} and rest[0] == 0 and rest[-1] == 1
        changes = t[np.flatnonzero(np.diff(rest)) + 1]
        assert len(changes) == 3
        assert s.rest_time <= changes[0] <= s.rest_time + 0.02  # steady for rest_time after the start
        assert changes[1] == 4.0  # the turn's first sample ends the rest
        assert back - 0.3 <= changes[2] <= back + 0.3  # measured 9.17 s
