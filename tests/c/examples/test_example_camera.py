"""hf_example -c CAMERA_DIR [-v paper|improved]: the whole pipeline in C (filter and visual yaw), no Python at run
time, on a short simulated hover given as PGM frames or as one raw dump, and the same estimates as `hoverfuse run`.
The folders are written by pyref/app/c_input.py, the code behind `hoverfuse export-c-input`."""
import subprocess

import numpy as np
import pytest

from hoverfuse.firmware_c.visual_binding import CVisualYaw
from hoverfuse.pyref.app import cli, time_offset
from hoverfuse.pyref.app.c_input import example_command, write_camera_dir
from hoverfuse.pyref.app.fusion import RunConfig, run
from hoverfuse.pyref.datasets import asl
from hoverfuse.pyref.evaluation import metrics as mt
from hoverfuse.pyref.sim.simulator import simulate


def run_example(example, *args) -> str:
    r = subprocess.run([str(example), *map(str, args)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    return r.stdout


def estimates(stdout: str) -> np.ndarray:
    return np.array([[float(x) for x in line.split(",")] for line in stdout.splitlines()[1:]])


@pytest.fixture(scope="module")
def hover(tmp_path_factory, example):
    """The 4 s hover, its decoded frames, and hf_example's output on its folder of PGM frames."""
    folder = tmp_path_factory.mktemp("hover")
    seq = simulate(folder / "hover", duration=4.0, seed=21)
    s = asl.read_sequence(seq)
    frames = [asl.load_frame(s.cam, i) for i in range(len(s.cam.t_ns))]
    d = write_camera_dir(folder / "pgm", s.cam.camera, s.cam.t_ns, frames)
    return seq, s, frames, run_example(example, "-c", d, seq / "mav0" / "imu0" / "data.csv")


def test_camera_mode_runs_the_whole_pipeline_in_c(example, hover, tmp_path):
    seq, s, frames, out_pgm = hover
    d = write_camera_dir(tmp_path / "raw", s.cam.camera, s.cam.t_ns, frames, raw=True)
    assert run_example(example, "-c", d, seq / "mav0" / "imu0" / "data.csv") == out_pgm  # PGM and raw alike
    rows = estimates(out_pgm)
    visual = rows[:, 9].astype(int)
    vy = CVisualYaw(s.cam.camera)
    expected = [vy.process_raw(f) for f in frames]
    # the first frame falls on the first IMU sample and is processed there, after the filter's hf_ekf_init
    assert visual[visual >= 0].tolist() == expected and expected.count(0) == len(frames) - 1
    q_gt, _ = mt.interpolate_groundtruth(s.groundtruth.t_ns, s.groundtruth.q, s.imu.t_ns)
    yaw_gt = np.unwrap(mt.euler_from_quat(q_gt)[:, 2])
    err = np.unwrap(rows[:, 7]) - yaw_gt
    assert np.abs(err - err[0]).max() < 0.02
    assert rows[:, 8].max() == 0  # every filter call succeeded


@pytest.mark.parametrize("raw", [False, True])
def test_export_c_input_gives_the_same_run(example, hover, tmp_path, capsys, raw):
    """`hoverfuse export-c-input SEQ DIR [--raw]` (the CLI, frames decoded as `hoverfuse run` decodes them,
    DIR/imu.csv a copy of the sequence's): hf_example's stdout on DIR equals, byte for byte, its stdout on
    the folder of the test above, so the same yaws and visual statuses."""
    seq, _, frames, out_pgm = hover
    d = tmp_path / "c-input"
    assert cli.main(["export-c-input", str(seq), str(d), *(["--raw"] if raw else [])]) == 0
    printed = capsys.readouterr().out
    assert printed.splitlines()[0].startswith(f"{len(frames)} frames (752x480), 800 IMU samples -> {d}")
    frame_files = ["frames.raw"] if raw else [f"{i:05d}.pgm" for i in range(len(frames))]
    assert {p.name for p in d.iterdir()} == {"camera.txt", "data.csv", "imu.csv", *frame_files}
    assert run_example(example, "-c", d, d / "imu.csv") == out_pgm
    assert f"-c {d} -v paper {d / 'imu.csv'}" in printed  # the command it suggests, checked below


@pytest.mark.parametrize("mode, readout_s", [("improved", 0.0), ("paper", 0.0), ("improved", 0.024)])
def test_camera_mode_gives_the_pipelines_estimates(example, tmp_path, mode, readout_s):
    """hf_example interleaves frames and samples as pyref/app/fusion.py does, feeds the tracker the filter's
    attitude and yaw as the pipeline does, and fuses the improved mode's yaw with its own sigma: the same float
    C calls in the same order as `hoverfuse run --model paper --backend c --visual-backend c --visual-mode
    MODE`, so the estimates agree to the printing: hf_example prints q with %.9f and yaw with %.6f (half a
    last digit: 5e-10, 5e-7), estimates.csv %.10g. hf_example's flags are export-c-input's suggestion. With a
    rolling shutter (its line_delay in sensor.yaml) camera.txt carries the readout in frame intervals, which
    the example's tracker undoes as the pipeline's does, and data.csv the middle rows' times."""
    seq = simulate(tmp_path / "seq", duration=3.0, seed=22, scenario="fast-yaw", rolling_shutter_ms=readout_s * 1e3)
    s = asl.read_sequence(seq)
    frames = [asl.load_frame(s.cam, i) for i in range(len(s.cam.t_ns))]
    d = write_camera_dir(tmp_path / "raw", s.cam.camera, time_offset.frame_times(s.cam.t_ns, 0.0, readout_s), frames,
                         raw=True, readout_frames=time_offset.readout_frames(s.cam, readout_s))
    assert float((d / "camera.txt").read_text().split()[21]) == pytest.approx(readout_s / 0.05, abs=1e-12)
    command = example_command(d, s.imu, mode)
    assert command[:1] == ["hf_example"] and command[-5:] == ["-c", str(d), "-v", mode, str(d / "imu.csv")]
    rows = estimates(run_example(example, *command[1:-1], seq / "mav0" / "imu0" / "data.csv"))
    config = RunConfig(model="paper", backend="c", visual_backend="c", visual_mode=mode, progress=False)
    summary = run(seq, tmp_path / "out", config)
    est = np.loadtxt(tmp_path / "out" / "estimates.csv", delimiter=",", comments="#")
    vis = np.loadtxt(tmp_path / "out" / "visual_yaw.csv", delimiter=",", comments="#")
    assert summary["heading_updates"]["used"] == len(frames) - 1  # every frame but the first fused
    np.testing.assert_array_equal(rows[:, 0], est[:, 0])
    assert np.abs(rows[:, 1:5] - est[:, 1:5]).max() <= 5e-10 + 1e-12
    assert np.abs(rows[:, 7] - est[:, 7]).max() <= 5e-7 + 1e-9
    status = rows[:, 9].astype(int)
    frames_at = status >= 0
    # each frame measured at the first sample at or after its time (its own sample with a global shutter)
    np.testing.assert_array_equal(rows[frames_at, 0], rows[np.searchsorted(rows[:, 0], vis[:, 0]), 0])
    np.testing.assert_array_equal(status[frames_at] == 0, vis[:, 2] == 1)


@pytest.mark.parametrize("readout", ["1.5", "x"])
def test_a_bad_readout_in_camera_txt_is_refused(example, hover, tmp_path, readout):
    """A readout longer than a frame interval (improved mode's setup refuses it) or not a number: exit 1, the
    folder named, nothing estimated."""
    seq, s, frames, _ = hover
    d = write_camera_dir(tmp_path / "cam", s.cam.camera, s.cam.t_ns[:2], frames[:2])
    values = (d / "camera.txt").read_text().split()
    (d / "camera.txt").write_text(" ".join(values[:21] + [readout]) + "\n")
    r = subprocess.run([str(example), "-c", str(d), "-v", "improved", str(seq / "mav0" / "imu0" / "data.csv")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 1 and f"cannot read the camera folder {d}" in r.stderr and r.stdout == ""


def test_a_camera_txt_without_the_readout_is_a_global_shutter(example, hover, tmp_path):
    """The 21 values camera.txt had before the readout: the same run as with its 0."""
    seq, s, frames, out_pgm = hover
    d = write_camera_dir(tmp_path / "cam", s.cam.camera, s.cam.t_ns, frames)
    values = (d / "camera.txt").read_text().split()
    assert values[21] == "0.0"
    (d / "camera.txt").write_text(" ".join(values[:21]) + "\n")
    assert run_example(example, "-c", d, seq / "mav0" / "imu0" / "data.csv") == out_pgm
