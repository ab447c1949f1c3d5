"""fusion.run (`hoverfuse run`) end to end on short simulated hovers: accuracy, bad data, outputs."""
import json

import numpy as np
import pytest

from hoverfuse.pyref.datasets import asl
from hoverfuse.pyref.datasets import tum
from hoverfuse.pyref.app.cli import main as cli
from hoverfuse.pyref.evaluation.evaluate import evaluate_run
from hoverfuse.pyref.app.fusion import RunConfig, run
from hoverfuse.pyref.sim.simulator import simulate
from support.sequences import corrupt


@pytest.fixture(scope="module")
def hover_seq(tmp_path_factory):
    return simulate(tmp_path_factory.mktemp("seq") / "hover", duration=12.0, seed=11)


@pytest.fixture(scope="module")
def hover_run(hover_seq, tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    assert cli(["run", str(hover_seq), "--out", str(out), "--no-progress"]) == 0
    return out


def test_outputs_are_complete_and_consistent(hover_seq, hover_run):
    seq = asl.read_sequence(hover_seq)
    t_s, _, q = tum.read_tum(hover_run / "fused.tum")
    assert len(t_s) == len(seq.imu.t_ns)
    np.testing.assert_array_equal(tum.read_tum_ns(hover_run / "fused.tum")[0], seq.imu.t_ns)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-6)
    est = np.loadtxt(hover_run / "estimates.csv", delimiter=",", skiprows=1)
    assert est.shape == (len(seq.imu.t_ns), 35)  # 22 of the paper filter, then bg, ba, sigma, rest (issue 11), rho
    np.testing.assert_allclose(est[:, 1:5], q, atol=1e-8)  # the two outputs agree
    vis = np.loadtxt(hover_run / "visual_yaw.csv", delimiter=",", skiprows=1)
    assert len(vis) == len(seq.cam.t_ns)
    summary = json.loads((hover_run / "summary.json").read_text())
    # all but the first two: improved mode's first keyframe waits a frame for the filter's tilt (the init
    # sample's σ is initial_tilt_sigma; fusion.LEVEL_TILT_SIGMA), then is the reference
    assert summary["frames"]["valid_visual_yaw"] == len(seq.cam.t_ns) - 2
    assert summary["frames"]["skipped"] == {"tilt_unknown": 1, "first_frame": 1}
    assert summary["heading_updates"]["used"] == summary["frames"]["valid_visual_yaw"]
    # heading updates happen exactly on the frames' samples
    heading_rows = est[:, 21] == 0
    assert heading_rows.sum() == summary["heading_updates"]["used"]
    t_est = np.loadtxt(hover_run / "estimates.csv", delimiter=",", skiprows=1, usecols=0, dtype=np.int64)
    assert set(t_est[heading_rows]) <= set(seq.cam.t_ns)


def test_fusion_beats_the_imu_only_filter(hover_seq, hover_run):
    report = evaluate_run(hover_run, hover_seq, hover_run / "eval", plots=False)
    visual, fused, imu = report["visual"], report["fused"], report["imu_only"]
    assert visual["errors"]["yaw"]["max_abs"] < 0.02
    assert fused["errors"]["yaw"]["max_abs"] < 0.02
    assert fused["errors"]["yaw"]["max_abs"] < 0.5 * imu["errors"]["yaw"]["max_abs"]
    for angle in ("roll", "pitch"):
        assert fused["errors"][angle]["rmse"] < 0.015


def test_python_backend_agrees_with_the_c_backend(hover_seq, hover_run, tmp_path):
    run(hover_seq, tmp_path, RunConfig(backend="python", progress=False))
    q_py = tum.read_tum(tmp_path / "fused.tum")[2]
    q_c = tum.read_tum(hover_run / "fused.tum")[2]
    assert np.abs(q_py - q_c).max() < 1e-4  # the C default is the float build


def test_bad_data_is_counted_and_never_corrupts_the_estimate(hover_seq, tmp_path):
    corrupt(hover_seq, tmp_path / "bad")
    summary = run(tmp_path / "bad", tmp_path / "out", RunConfig(progress=False))
    assert summary["frames"]["skipped"] == {"tilt_unknown": 1, "first_frame": 1, "no_image": 1, "dark": 1}
    assert summary["rejected_calls"]["fused"]["predict"] == {"ERR_NONFINITE": 3}
    assert summary["imu_gaps_bridged"] == 1
    q = tum.read_tum(tmp_path / "out" / "fused.tum")[2]
    assert np.all(np.isfinite(q))
    report = evaluate_run(tmp_path / "out", tmp_path / "bad", tmp_path / "eval", plots=False)
    assert report["fused"]["errors"]["yaw"]["max_abs"] < 0.03
    vis = np.loadtxt(tmp_path / "out" / "visual_yaw.csv", delimiter=",", skiprows=1)
    assert vis[5, 2] == 0 and vis[9, 2] == 0 and np.isnan(vis[5, 1])


def test_malformed_sequence_gives_a_clear_error(tmp_path, capsys):
    (tmp_path / "mav0" / "imu0").mkdir(parents=True)
    (tmp_path / "mav0" / "imu0" / "data.csv").write_text("#timestamp [ns],w_x\n1,2\n")
    assert cli(["run", str(tmp_path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "hoverfuse run: error:" in err and "imu0" in err
