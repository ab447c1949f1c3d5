"""A rolling shutter's readout in the run (pyref/app/time_offset.py): a frame is used at its middle row's
time, stamp + timeshift_cam_imu + readout/2, the readout from --readout, else the cam0 sensor.yaml's
line_delay x rows (Kalibr's per-row key), else 0; improved mode also undoes the rows' skew with it.

On a short simulated aggressive sequence (24 ms readout, which simulate writes into sensor.yaml): the run
that reads the readout from sensor.yaml is compared, file for file, with the run given the same readout
another way (--readout on a copy without the field), and in paper mode with the run given the same middle-row
times as an offset (--readout 0 with --cam-time-offset readout/2): byte-identical; its visual_yaw.csv times with the stamps, 12 ms later exactly; its visual
yaw's error against the ground truth with that of the run told nothing of the readout (--readout 0).
calibrate-time's offset, with the readout from sensor.yaml, against the one given the readout by hand."""
from __future__ import annotations

import filecmp
import json
import re
import shutil

import numpy as np
import pytest
import yaml

from hoverfuse.pyref.app import cli, estimators, time_offset
from hoverfuse.pyref.app.fusion import RunConfig
from hoverfuse.pyref.datasets import asl
from hoverfuse.pyref.evaluation.evaluate import evaluate_run
from hoverfuse.pyref.sim import simulator

READOUT_S = 0.024  # the aggressive scenario's rolling shutter (SCENARIO_DEFAULTS)
OUTPUTS = ("fused.tum", "imu_only.tum", "estimates.csv", "estimates_imu_only.csv", "visual_yaw.csv")
# turns of up to 2.9 rad/s from the start; the improved visual yaw starts once the tilt is known (~2.6 s)
SIM = dict(duration=6.0, seed=3, scenario="aggressive", width=376, height=240)


@pytest.fixture(scope="module")
def seq(tmp_path_factory):
    return simulator.simulate(tmp_path_factory.mktemp("readout") / "seq", **SIM)


def _run(seq, out, *options):
    assert cli.main(["run", str(seq), "--out", str(out), "--no-progress", *options]) == 0
    return out


def _same(a, b) -> bool:
    return all(filecmp.cmp(a / name, b / name, shallow=False) for name in OUTPUTS)


def _without_line_delay(seq, copy):
    shutil.copytree(seq, copy)
    y = copy / "mav0" / "cam0" / "sensor.yaml"
    data = yaml.safe_load(y.read_text())
    del data["line_delay"]
    y.write_text(yaml.safe_dump(data))
    return copy


def test_resolve_readout_prefers_the_option_then_the_file_then_zero(seq):
    cam = asl.read_camera(seq / "mav0" / "cam0")
    assert time_offset.resolve_readout(cam, 0.01) == (0.01, "--readout")
    value, source = time_offset.resolve_readout(cam, None)
    assert value == cam.line_delay * 240 and abs(value - READOUT_S) <= 1e-17 and "line_delay" in source
    assert time_offset.resolve_readout(None, None) == (0.0, "none (0: global shutter)")
    # a stamp beyond float64's exact integers stays exact: 12 ms, half the readout, in whole ns
    assert time_offset.frame_times([1_403_636_579_758_555_393], 0.0, READOUT_S).tolist() == [1_403_636_579_770_555_393]


@pytest.mark.parametrize("value,why", [(-0.001, "negative"), (float("nan"), "not finite"), (float("inf"), "not finite"),
                                       (0.05, "frame interval")])  # 50 ms: the 20 Hz frames' interval
def test_a_bad_readout_is_refused_with_the_reason(seq, tmp_path, capsys, value, why):
    assert cli.main(["run", str(seq), "--out", str(tmp_path / "o"), "--no-progress", "--readout", str(value)]) == 2
    assert why in capsys.readouterr().err
    if why != "frame interval":  # the interval needs the frames: the configuration alone checks the rest
        with pytest.raises(ValueError, match=why):
            RunConfig(cam_readout=value).validate()


def test_the_readout_moves_each_frame_to_its_middle_row(seq, tmp_path):
    ref = _run(seq, tmp_path / "ref")  # the readout from sensor.yaml
    summary = json.loads((ref / "summary.json").read_text())
    assert summary["cam_readout"]["s"] == pytest.approx(READOUT_S, abs=1e-17)
    copy = _without_line_delay(seq, tmp_path / "copy")
    assert _same(ref, _run(copy, tmp_path / "given", "--readout", repr(READOUT_S)))
    # in paper mode the readout only moves the frame's time; improved mode also undoes the rows' skew (below)
    paper = ("--visual-mode", "paper")
    assert _same(_run(seq, tmp_path / "paper", *paper), _run(seq, tmp_path / "as_offset", *paper, "--readout", "0",
                                                             "--cam-time-offset", repr(READOUT_S / 2)))
    t = np.loadtxt(ref / "visual_yaw.csv", delimiter=",", comments="#", usecols=0, dtype=np.int64)
    assert np.array_equal(t, asl.read_camera(seq / "mav0" / "cam0").t_ns + 12_000_000)


def test_the_visual_yaw_is_closer_to_the_truth_at_the_middle_row(seq, tmp_path):
    """The visual yaw's max error against the ground truth, with the readout and without (--readout 0).
    Compared with the truth at the stamp, a frame's yaw is off by the yaw rate times readout/2: 2.9 rad/s
    (the fastest gyro rate at a frame) x 12 ms = 34 mrad at the fastest frame. A quarter of it is asserted:
    the two runs' visual yaws differ too (improved mode levels and predicts with the filter at the frame's
    time; measured: 12 mrad better, 24 against 12 mrad)."""
    scores = {}
    for name, options in (("middle_row", ()), ("stamp", ("--readout", "0"))):
        out = _run(seq, tmp_path / name, *options)
        scores[name] = evaluate_run(out, seq, plots=False)["visual"]["errors"]["yaw"]["max_abs"]
    imu = asl.read_imu(seq / "mav0" / "imu0")
    rate = float(np.max(np.abs(imu.gyro[:, 2])))
    assert 2.5 < rate < 3.0  # the turn the docstring states
    assert scores["stamp"] > scores["middle_row"] + 0.25 * rate * READOUT_S / 2


def test_improved_mode_is_given_the_readout_in_frame_intervals(seq, tmp_path, monkeypatch):
    """The tracker undoes the rows' skew with readout / frame interval (24 ms at 20 Hz: 0.48); 0 with
    --readout 0 (docs/visual_yaw.md, "Rolling shutter")."""
    given = []
    make = estimators.make_visual
    monkeypatch.setattr(estimators, "make_visual", lambda *a: given.append(a[4]) or make(*a))
    _run(seq, tmp_path / "sensor_yaml")
    _run(seq, tmp_path / "global", "--readout", "0")
    assert given == [pytest.approx(READOUT_S / 0.05, abs=1e-12), 0.0]


def _calibrated(capsys, seq, *options) -> tuple[float, str]:
    assert cli.main(["calibrate-time", str(seq), *options]) == 0
    out = capsys.readouterr()
    last = out.out.splitlines()[-1]
    assert re.fullmatch(r"timeshift_cam_imu: -?\d+\.\d{6}", last), last
    return float(last.split(":")[1]), out.err


def test_calibrate_time_reports_the_offset_on_top_of_the_stated_readout(seq, tmp_path, capsys):
    """The offset with the readout from sensor.yaml against the one with --readout given: the same; with
    --readout 0, the middle row's, readout/2 = 12 ms later (to the printed 1 µs)."""
    stated, err = _calibrated(capsys, seq)
    assert "line_delay" in err and "on top of the readout" in err
    copy = _without_line_delay(seq, tmp_path / "copy")
    assert _calibrated(capsys, copy, "--readout", repr(READOUT_S))[0] == stated
    middle, err = _calibrated(capsys, seq, "--readout", "0")
    assert "global shutter" in err
    assert abs(middle - (stated + READOUT_S / 2)) <= 1e-6
