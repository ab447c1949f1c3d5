"""`hoverfuse run --heading-latency S [--latency-compensation on|off]` on a short simulated fast-yaw flight:
the compensated late headings against the on-time run (fused yaw max and roll/pitch RMSE from evaluate), the
naive ones against both; when each heading is fused (the first IMU sample at or after capture + S); the
counts; the python backend and every model; a history too short for the latency."""
import json

import numpy as np
import pytest

from hoverfuse.pyref.app import heading_latency
from hoverfuse.pyref.app.cli import main as cli
from hoverfuse.pyref.datasets import asl
from hoverfuse.pyref.evaluation.evaluate import evaluate_run
from hoverfuse.pyref.sim.simulator import simulate

LATENCY = 0.12


@pytest.fixture(scope="module")
def fast_yaw(tmp_path_factory):
    return simulate(tmp_path_factory.mktemp("seq") / "fy", duration=10.0, seed=1, scenario="fast-yaw")


def _run(seq, out, *flags):
    # paper visual mode: there the yaw-only compensation meets the targets; in improved mode a heading also
    # moves the tilt and b_g through their covariance with the yaw, which it takes at fusion, not capture
    # (docs/heading_delay.md), and roll/pitch miss the 1.1x at 120 ms on some seeds (docs/figures.md)
    assert cli(["run", str(seq), "--out", str(out), "--no-progress", "--visual-mode", "paper", *flags]) == 0
    return out


def _errors(seq, run_dir):
    e = evaluate_run(run_dir, seq, run_dir / "eval", plots=False)["fused"]["errors"]
    return e["yaw"]["max_abs"], e["roll"]["rmse"], e["pitch"]["rmse"]


@pytest.fixture(scope="module")
def runs(fast_yaw, tmp_path_factory):
    base = tmp_path_factory.mktemp("runs")
    return {name: _run(fast_yaw, base / name, *flags) for name, flags in
            (("on_time", []), ("on", ["--heading-latency", str(LATENCY)]),
             ("off", ["--heading-latency", str(LATENCY), "--latency-compensation", "off"]))}


def test_compensated_late_headings_match_the_on_time_run(fast_yaw, runs):
    """Compensated at 120 ms: fused yaw max within 1.1x + 0.002 rad and roll/pitch RMSE within 1.1x of the
    on-time run (the targets); naive: yaw max over twice the compensated one (measured 0.0055 on time,
    0.0055 compensated, 0.0269 naive on this flight: 4.9x)."""
    yaw0, roll0, pitch0 = _errors(fast_yaw, runs["on_time"])
    yaw_on, roll_on, pitch_on = _errors(fast_yaw, runs["on"])
    yaw_off, _, _ = _errors(fast_yaw, runs["off"])
    assert yaw_on <= 1.1 * yaw0 + 0.002
    assert roll_on <= 1.1 * roll0 and pitch_on <= 1.1 * pitch0
    assert yaw_off > 2 * yaw_on and yaw_off > yaw0 + 0.005


def test_each_heading_is_fused_at_the_first_sample_after_it_becomes_available(fast_yaw, runs):
    seq = asl.read_sequence(fast_yaw)
    log = np.loadtxt(runs["on"] / "visual_yaw.csv", delimiter=",", skiprows=1)
    est = np.loadtxt(runs["on"] / "estimates.csv", delimiter=",", skiprows=1, usecols=(0, 21))
    t_imu = seq.imu.t_ns
    t_log = np.loadtxt(runs["on"] / "visual_yaw.csv", delimiter=",", skiprows=1, usecols=0, dtype=np.int64)
    captured = t_log[log[:, 2] == 1]  # ns as integers: a float64 of 1.6e18 ns is 256 ns coarse
    due = captured + round(LATENCY * 1e9)
    expected = t_imu[np.searchsorted(t_imu, due[due <= t_imu[-1]])]
    fused = np.loadtxt(runs["on"] / "estimates.csv", delimiter=",", skiprows=1, usecols=0, dtype=np.int64)[est[:, 1] == 0]
    np.testing.assert_array_equal(fused, np.unique(expected))
    assert len(fused) == len(expected)  # 20 Hz frames, 200 Hz IMU: never two on one sample


def test_summary_counts_every_late_heading(runs):
    for name in ("on", "off"):
        h = json.loads((runs[name] / "summary.json").read_text())
        counts, valid = h["heading_updates"], h["frames"]["valid_visual_yaw"]
        assert counts["beyond_history"] == 0 and counts["after_the_run"] == 2  # frames of the last 0.12 s
        assert counts["used"] + counts["rejected_by_filter"] + counts["after_the_run"] + \
            counts["before_filter_init"] == valid
        assert h["config"]["heading_latency"] == LATENCY
    on_time = json.loads((runs["on_time"] / "summary.json").read_text())["heading_updates"]
    assert "beyond_history" not in on_time  # without a latency, the summary is as it was


@pytest.fixture(scope="module")
def short_seq(tmp_path_factory):
    return simulate(tmp_path_factory.mktemp("seq") / "short", duration=3.0, seed=2, scenario="fast-yaw")


@pytest.mark.parametrize("model", ["paper", "bias", "bias-accel"])
def test_python_backend_compensates_like_the_c_one(short_seq, tmp_path, model):
    """Every model: pyref's history and filter against the C's (float), the same late headings: fused yaw
    within 1.5e-5 rad, 10x the largest gap measured (1.44e-6 rad, --model paper; on time 1.29e-6: the float
    filter's own gap to pyref)."""
    flags = ["--model", model, "--heading-latency", str(LATENCY)]
    c = _run(short_seq, tmp_path / "c", *flags)
    py = _run(short_seq, tmp_path / "py", "--backend", "python", *flags)
    yaw_c, yaw_py = (np.loadtxt(d / "estimates.csv", delimiter=",", skiprows=1, usecols=7) for d in (c, py))
    gap = np.abs(np.angle(np.exp(1j * (yaw_c - yaw_py))))
    assert np.nanmax(gap) < 1.5e-5
    assert json.loads((py / "summary.json").read_text())["heading_updates"]["used"] > 40


def test_a_history_shorter_than_the_latency_refuses_every_late_heading(short_seq, tmp_path, monkeypatch):
    monkeypatch.setattr(heading_latency, "capacity_for", lambda latency_s, dt: 8)  # 40 ms of 200 Hz
    out = _run(short_seq, tmp_path / "r", "--heading-latency", str(LATENCY))
    h = json.loads((out / "summary.json").read_text())["heading_updates"]
    assert h["used"] == 0 and h["beyond_history"] > 40


@pytest.mark.parametrize("flags", [["--heading-latency", "-0.1"], ["--heading-latency", "nan"],
                                   ["--latency-compensation", "maybe"]])
def test_bad_latency_flags_are_refused(short_seq, tmp_path, flags, capsys):
    with pytest.raises(SystemExit) if "maybe" in flags else _no_raise():
        assert cli(["run", str(short_seq), "--out", str(tmp_path / "r"), "--no-progress", *flags]) == 2
    assert "latency" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


class _no_raise:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


@pytest.mark.parametrize("model", ["paper", "bias-accel"])
def test_late_headings_on_bad_data_through_the_fast_and_the_per_call_path(tmp_path, monkeypatch, model):
    """A short hover with NaN IMU rows (refused predictions: not pushed) and a 0.3 s gap (bridged: each
    bridge step pushed): the C fast stepper and the filter's own method calls give the same files and
    counts with late compensated headings."""
    import filecmp

    from hoverfuse.pyref.app import track
    from hoverfuse.pyref.app.fusion import RunConfig, run
    from support.sequences import corrupt

    seq = simulate(tmp_path / "hover", duration=6.0, seed=21)
    corrupt(seq, tmp_path / "bad")
    config = RunConfig(model=model, heading_latency=LATENCY, progress=False)
    fast = run(tmp_path / "bad", tmp_path / "fast", config)
    monkeypatch.setattr(track, "make_stepper", track.CallStepper)
    slow = run(tmp_path / "bad", tmp_path / "calls", config)
    for name in ("fused.tum", "estimates.csv"):
        assert filecmp.cmp(tmp_path / "fast" / name, tmp_path / "calls" / name, shallow=False), name
    assert fast["heading_updates"] == slow["heading_updates"] and fast["heading_updates"]["used"] > 80
    assert fast["rejected_calls"]["fused"]["predict"] == {"ERR_NONFINITE": 3} and fast["imu_gaps_bridged"] == 1
