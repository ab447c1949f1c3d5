"""`hoverfuse run --model` and the issue-11 columns of estimates.csv; `hoverfuse evaluate`'s consistency,
NEES and bias errors against the simulator's truth/."""
import json

import numpy as np
import pytest

from hoverfuse.pyref.app import bias_model
from hoverfuse.pyref.app.outputs import ESTIMATE_HEADER
from hoverfuse.pyref.app.pipeline import RunConfig, run
from hoverfuse.pyref.evaluation.evaluate import evaluate_run
from hoverfuse.pyref.sim import truth
from hoverfuse.pyref.sim.simulator import simulate


@pytest.fixture(scope="module")
def seq(tmp_path_factory):
    return simulate(tmp_path_factory.mktemp("bseq") / "hover", duration=14.0, seed=12, width=376, height=240)


@pytest.fixture(scope="module")
def runs(seq, tmp_path_factory):
    out = {}
    for model in bias_model.MODELS:
        d = tmp_path_factory.mktemp(f"run_{model}")
        run(seq, d, RunConfig(model=model, visual_mode="improved", progress=False))
        out[model] = d
    return out


def _columns(path):
    header = path.read_text().split("\n", 1)[0]
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    return header, {name: data[:, i] for i, name in enumerate(header.lstrip("#").split(","))}


def test_default_model_is_a_bias_filter():
    assert RunConfig().model == "bias-accel"


@pytest.mark.parametrize("model", bias_model.MODELS)
def test_estimates_gain_the_issue_11_columns_after_the_old_ones(runs, model):
    header, c = _columns(runs[model] / "estimates.csv")
    assert header == ESTIMATE_HEADER
    assert header.split(",")[-13:] == list(bias_model.EXTRA_COLUMNS)
    assert header.startswith("#timestamp [ns],q0,q1,q2,q3,roll,pitch,yaw,P00,P11,P22,P33,innov_ax")
    sigma = np.column_stack([c["sigma_x"], c["sigma_y"], c["sigma_z"]])
    assert np.all(np.isfinite(sigma)) and np.all(sigma > 0)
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


def test_evaluate_reports_consistency_nees_and_bias_errors(seq, runs):
    report = evaluate_run(runs["bias-accel"], seq, runs["bias-accel"] / "eval")
    c = report["consistency"]
    for key in ("fused", "imu_only"):
        att = c[key]["attitude"]
        assert att["samples"] > 0 and len(att["inside_3sigma"]) == 3 and att["mean_nees_diagonal"] > 0
        assert c[key]["bias"]["gyro_bias"]["rmse"][2] >= 0 and c[key]["bias"]["accel_bias"] is not None
    assert min(c["fused"]["attitude"]["inside_3sigma"]) >= 0.9
    assert c["fused"]["bias"]["gyro_bias"]["max_abs"][2] < 1e-3
    assert "bias.png" in report["plots"] and (runs["bias-accel"] / "eval" / "bias.png").is_file()
    assert "## Consistency and biases" in (runs["bias-accel"] / "eval" / "report.md").read_text()
    paper = evaluate_run(runs["paper"], seq, runs["paper"] / "eval", plots=False)["consistency"]
    assert paper["fused"]["bias"]["gyro_bias"] is None  # not estimated
