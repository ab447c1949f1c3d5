"""The camera–IMU time offset of a run (pyref/app/time_offset.py), Kalibr's t_imu = t_cam + S.

A sequence simulated with frames stamped S early, run with --cam-time-offset S (or the cam0 sensor.yaml's
timeshift_cam_imu), is compared with the same simulation stamped on time, run without: the frames are the
same images and their IMU-clock times the same integers, so every output file must be byte-identical; run
uncorrected, the visual yaw's error against the ground truth is larger."""
from __future__ import annotations

import filecmp
import json
import shutil

import pytest
import yaml

from hoverfuse.pyref.app import cli, time_offset
from hoverfuse.pyref.app.fusion import RunConfig, run
from hoverfuse.pyref.datasets import asl
from hoverfuse.pyref.evaluation.evaluate import evaluate_run
from hoverfuse.pyref.sim import simulator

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


def test_the_sensor_yaml_offset_applies_and_the_option_overrides_it(sequences, tmp_path):
    plain, shifted = sequences
    seq = tmp_path / "stated"
    shutil.copytree(shifted, seq)
    y = seq / "mav0" / "cam0" / "sensor.yaml"
    y.write_text(yaml.safe_dump({**yaml.safe_load(y.read_text()), "timeshift_cam_imu": OFFSET_S}))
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
    seq = tmp_path / "stated"
    shutil.copytree(shifted, seq)
    y = seq / "mav0" / "cam0" / "sensor.yaml"
    y.write_text(yaml.safe_dump({**yaml.safe_load(y.read_text()), "timeshift_cam_imu": OFFSET_S}))
    for name, s in (("a", plain), ("b", seq)):
        assert cli.main(["export-c-input", str(s), str(tmp_path / name), "--raw"]) == 0
    assert (tmp_path / "a" / "data.csv").read_text() == (tmp_path / "b" / "data.csv").read_text()
