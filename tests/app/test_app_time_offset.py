"""The camera–IMU time offset (pyref/app/time_offset.py), Kalibr's t_imu = t_cam + S: the run's, and
calibrate-time's estimate against simulated truths and constructed increments.

A sequence simulated with frames stamped S early, run with --cam-time-offset S (or the cam0 sensor.yaml's
timeshift_cam_imu), is compared with the same simulation stamped on time, run without: the frames are the
same images and their IMU-clock times the same integers, so every output file must be byte-identical; run
uncorrected, the visual yaw's error against the ground truth is larger."""
from __future__ import annotations

import filecmp
import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

from hoverfuse.pyref.app import cli, time_offset
from hoverfuse.pyref.app.fusion import RunConfig, run
from hoverfuse.pyref.datasets import asl
from hoverfuse.pyref.evaluation.evaluate import evaluate_run
from hoverfuse.pyref.sim import simulator
from hoverfuse.pyref.sim import truth as sim_truth

OFFSET_S = 0.012
OUTPUTS = ("fused.tum", "imu_only.tum", "estimates.csv", "estimates_imu_only.csv", "visual_yaw.csv")
# a short sequence that turns (the aggressive scenario turns and stops from t = 0), global shutter
SIM = dict(duration=6.0, seed=3, scenario="aggressive", width=376, height=240, rolling_shutter_ms=0.0)


@pytest.fixture(scope="module")
def sequences(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("time_offset")
    plain = simulator.simulate(tmp / "plain", **SIM)
    shifted = simulator.simulate(tmp / "shifted", **SIM, cam_time_offset=OFFSET_S)
    return plain, shifted


def _run(seq, out, offset=None):
    run(seq, out, RunConfig(progress=False, cam_time_offset=offset))
    return out


def _same(a, b) -> bool:
    return all(filecmp.cmp(a / name, b / name, shallow=False) for name in OUTPUTS)


def test_resolve_prefers_the_option_then_the_file_then_zero(tmp_path):
    cam = asl.CameraData(t_ns=None, files=[], camera=None, timeshift_cam_imu=-8.121e-05)
    assert time_offset.resolve(cam, 0.02) == (0.02, "--cam-time-offset")
    assert time_offset.resolve(cam, None) == (-8.121e-05, "cam0/sensor.yaml timeshift_cam_imu")
    assert time_offset.resolve(asl.CameraData(None, [], None), None) == (0.0, "none (0)")
    assert time_offset.resolve(None, None)[0] == 0.0
    with pytest.raises(ValueError, match="finite"):
        RunConfig(cam_time_offset=float("inf")).validate()
    # 12 ms in whole ns; a stamp beyond float64's exact integers stays exact
    assert time_offset.frame_times([1_403_636_579_758_555_393], 0.012).tolist() == [1_403_636_579_770_555_393]


def test_the_corrected_run_equals_the_run_on_time_stamps(sequences, tmp_path, capsys):
    plain, shifted = sequences
    ref = _run(plain, tmp_path / "ref")
    assert cli.main(["run", str(shifted), "--out", str(tmp_path / "opt"), "--no-progress",
                     "--cam-time-offset", str(OFFSET_S)]) == 0
    assert _same(ref, tmp_path / "opt")
    summary = json.loads((tmp_path / "opt" / "summary.json").read_text())
    assert summary["cam_time_offset"] == {"s": OFFSET_S, "source": "--cam-time-offset"}
    late = _run(shifted, tmp_path / "late")
    assert not filecmp.cmp(ref / "visual_yaw.csv", late / "visual_yaw.csv", shallow=False)


def _stating_the_offset(shifted, seq):
    """A copy of the shifted sequence whose cam0 sensor.yaml states the offset (timeshift_cam_imu)."""
    shutil.copytree(shifted, seq)
    y = seq / "mav0" / "cam0" / "sensor.yaml"
    y.write_text(yaml.safe_dump({**yaml.safe_load(y.read_text()), "timeshift_cam_imu": OFFSET_S}))
    return seq


def test_the_sensor_yaml_offset_applies_and_the_option_overrides_it(sequences, tmp_path):
    plain, shifted = sequences
    seq = _stating_the_offset(shifted, tmp_path / "stated")
    ref = _run(plain, tmp_path / "ref")
    assert _same(ref, _run(seq, tmp_path / "stated_run"))
    assert _same(_run(shifted, tmp_path / "late"), _run(seq, tmp_path / "zero", offset=0.0))


def test_the_evaluation_scores_the_frames_at_their_imu_time(sequences, tmp_path):
    """The visual yaw's max error against the ground truth: with the offset the same as without a shift;
    uncorrected, a frame's yaw is compared with the truth S early, an error of the yaw rate times S: these
    6 s turn at up to 2.8 rad/s (calibrate-time's fastest turn), 34 mrad at 12 ms, of which half is
    asserted (measured: 57 mrad worse, the filter's re-anchoring of the chain adding to it)."""
    plain, shifted = sequences
    scores = {}
    for name, seq, offset in (("ref", plain, None), ("fixed", shifted, OFFSET_S), ("late", shifted, None)):
        out = _run(seq, tmp_path / name, offset)
        scores[name] = evaluate_run(out, seq, plots=False)["visual"]["errors"]["yaw"]["max_abs"]
    assert scores["fixed"] == scores["ref"]
    assert scores["late"] > scores["ref"] + 0.5 * 2.8 * OFFSET_S


def test_export_c_input_writes_the_frames_at_their_imu_time(sequences, tmp_path):
    plain, shifted = sequences
    seq = _stating_the_offset(shifted, tmp_path / "stated")
    for name, s in (("a", plain), ("b", seq)):
        assert cli.main(["export-c-input", str(s), str(tmp_path / name), "--raw"]) == 0
    assert (tmp_path / "a" / "data.csv").read_text() == (tmp_path / "b" / "data.csv").read_text()


# ------------------------------------------------------------------------------------------ calibrate-time

def _calibrated(capsys, seq, *options) -> float:
    assert cli.main(["calibrate-time", str(seq), *options]) == 0
    last = capsys.readouterr().out.splitlines()[-1]
    assert re.fullmatch(r"timeshift_cam_imu: -?\d+\.\d{6}", last), last
    return float(last.split(":")[1])


def test_calibrate_time_finds_the_simulated_offset(sequences, capsys):
    """The estimate against the simulated truth (truth/cam_time_offset.yaml): within the target's 1 ms
    (measured 0.2 ms on this sequence). The two sequences hold the same images, their stamps 12 ms apart,
    and the search grid moves by whole steps: the two estimates differ by 12 ms up to the refinement's
    tolerance (1e-7 s, at each end)."""
    plain, shifted = sequences
    truth = sim_truth.read_time_offset(shifted)
    assert truth == OFFSET_S
    s_shifted, s_plain = _calibrated(capsys, shifted), _calibrated(capsys, plain)
    assert abs(s_shifted - truth) < 1e-3
    assert abs(s_plain) < 1e-3
    assert abs((s_shifted - s_plain) - OFFSET_S) <= 2e-6  # 2 x 1e-7 tolerance, plus the printed 1 µs rounding
    # a rolling shutter's readout: the first row's offset, half the readout before the fitted middle row's
    assert abs(_calibrated(capsys, shifted, "--readout-ms", "10") - (s_shifted - 0.005)) <= 1e-6  # printed 1 µs


def test_calibrate_time_refuses_a_sequence_without_turns(tmp_path, capsys):
    hover = simulator.simulate(tmp_path / "hover", duration=3.0, seed=1, width=376, height=240)
    assert cli.main(["calibrate-time", str(hover)]) == 2
    err = capsys.readouterr().err
    assert "too little rotation" in err and "0.5 rad/s" in err


def _synthetic(offset_s: float, noise: float, seed: int, bias: float = 0.003):
    """An IMU turning at 1.2 sin(2π 0.4 t) rad/s about body z (its samples the exact interval means, plus a
    gyro bias) and the visual increments a camera stamped offset_s early would give, plus white noise."""
    rng = np.random.default_rng(seed)
    A, w = 1.2, 2 * np.pi * 0.4
    angle = lambda t: A / w * (1 - np.cos(w * t))  # noqa: E731
    t = np.arange(2000) * 0.005
    gyro = np.zeros((len(t), 3))
    gyro[1:, 2] = np.diff(angle(t)) / 0.005 + bias
    t0 = 1_600_000_000_000_000_000
    imu = asl.ImuData(t0 + np.arange(2000, dtype=np.int64) * 5_000_000, gyro, np.zeros((len(t), 3)),
                      asl.ImuSensor(200.0, 1e-4, None, 1e-3, None))
    cam = asl.CameraData(t_ns=None, files=[], camera=simulator.camera_model(64, 48))
    seq = asl.Sequence(root=Path("synthetic"), imu=imu, cam=cam, groundtruth=None)
    tb = np.arange(0.2, 9.8, 0.05)  # true (IMU-clock) times of the frames
    d = angle(tb) - angle(tb - 0.05) + rng.normal(0.0, noise, len(tb))
    stamp = lambda x: t0 + np.round((x - offset_s) * 1e9).astype(np.int64)  # noqa: E731
    rate_change = A * np.sin(w * tb) - A * np.sin(w * (tb - 0.05))
    return seq, time_offset.Increments(stamp(tb - 0.05), stamp(tb), d, len(tb)), rate_change


def test_the_fit_recovers_an_offset_from_exact_increments():
    """Without noise, against the shift the increments were made with: the gyro's integral is exact at
    its stamps and linear between them, whose error (θ'' dt²/8 ≤ 5e-6 rad) nearly cancels between the two
    ends of a 50 ms interval, each as far into its IMU interval; bound: the refinement's tolerance,
    1e-7 s (measured 1.7e-8 s). The fitted bias rate against the gyro's bias, within 2e-8 rad/s (10x
    the measured 1.8e-9)."""
    seq, inc, _ = _synthetic(0.0173, 0.0, seed=0)
    fit = time_offset.estimate(seq, inc)
    assert abs(fit.offset_s - 0.0173) < time_offset.REFINE_TOL_S
    assert fit.bias == pytest.approx(0.003, abs=2e-8)
    assert fit.peak_rate == pytest.approx(1.2, abs=0.01) and fit.dropped == 0


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_the_fit_and_its_standard_error_with_noisy_increments(seed):
    """With white noise σ on each increment, the estimate against the truth, within 4 standard errors;
    its standard error against σ / √Σ Δr² (Δr the rate's change over each frame interval: the linearised
    least-squares fit's), within 20 % (4 x the 5 % standard error of a σ estimated from 192 residuals,
    1/√(2·192); measured 0.91-1.04)."""
    sigma = 1e-4
    seq, inc, dr = _synthetic(0.0173, sigma, seed)
    fit = time_offset.estimate(seq, inc)
    expected = sigma / np.sqrt(np.sum(dr ** 2))
    assert fit.sigma_s == pytest.approx(expected, rel=0.2)
    assert abs(fit.offset_s - 0.0173) < 4 * expected


def test_an_offset_beyond_the_search_range_is_refused():
    seq, inc, _ = _synthetic(0.15, 0.0, seed=0)
    with pytest.raises(ValueError, match="edge"):
        time_offset.estimate(seq, inc, search_s=0.1)
    assert abs(time_offset.estimate(seq, inc, search_s=0.2).offset_s - 0.15) < time_offset.REFINE_TOL_S
