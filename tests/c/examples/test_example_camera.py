"""hf_example -c CAMERA_DIR [-v paper|improved]: the whole pipeline in C (filter and visual yaw), no Python at run
time, on a short simulated hover given as PGM frames or as one raw dump, and the same estimates as `hoverfuse run`."""
import shutil
import subprocess

import cv2
import numpy as np
import pytest

from hoverfuse.firmware_c.visual_binding import HERE as FIRMWARE, CVisualYaw
from hoverfuse.pyref.app.estimators import paper_settings
from hoverfuse.pyref.app.fusion import RunConfig, run
from hoverfuse.pyref.datasets import asl
from hoverfuse.pyref.evaluation import metrics as mt
from hoverfuse.pyref.sim.simulator import simulate


@pytest.fixture(scope="module")
def example(tmp_path_factory):
    work = tmp_path_factory.mktemp("ex") / "firmware_c"
    shutil.copytree(FIRMWARE, work, ignore=shutil.ignore_patterns("build", "__pycache__"))
    r = subprocess.run(["make", "-C", str(work), "build/float/hf_example"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return work / "build" / "float" / "hf_example"


def camera_dir(path, cam, frames, t_ns, pgm):
    path.mkdir()
    c = cam.camera
    values = [c.width, c.height, c.fu, c.fv, c.cu, c.cv, 1 if c.distortion_model == "equidistant" else 0,
              *(list(c.distortion) + [0.0] * 5)[:5], *np.asarray(c.R_BS).ravel()]
    (path / "camera.txt").write_text(" ".join(str(int(v)) if i in (0, 1, 6) else repr(float(v))
                                              for i, v in enumerate(values)))
    lines = []
    for i, (t, f) in enumerate(zip(t_ns, frames)):
        if pgm:
            assert cv2.imwrite(str(path / f"{i:05d}.pgm"), f)
        lines.append(f"{int(t)},{i:05d}.pgm" if pgm else f"{int(t)}")
    (path / "data.csv").write_text("#timestamp [ns],file\n" + "\n".join(lines) + "\n")
    if not pgm:
        (path / "frames.raw").write_bytes(np.stack(frames).tobytes())
    return path


def test_camera_mode_runs_the_whole_pipeline_in_c(example, tmp_path):
    seq = simulate(tmp_path / "hover", duration=4.0, seed=21)
    s = asl.read_sequence(seq)
    frames = [asl.load_frame(s.cam, i) for i in range(len(s.cam.t_ns))]
    outs = {}
    for pgm in (True, False):
        d = camera_dir(tmp_path / ("pgm" if pgm else "raw"), s.cam, frames, s.cam.t_ns, pgm)
        r = subprocess.run([str(example), "-c", str(d), str(seq / "mav0" / "imu0" / "data.csv")],
                           capture_output=True, text=True, timeout=120)
        assert r.returncode == 0, r.stderr
        outs[pgm] = r.stdout
    assert outs[True] == outs[False]  # PGM and raw frames give the same run
    rows = np.array([[float(x) for x in line.split(",")] for line in outs[True].splitlines()[1:]])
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


@pytest.mark.parametrize("mode", ["improved", "paper"])
def test_camera_mode_gives_the_pipelines_estimates(example, tmp_path, mode):
    """hf_example interleaves frames and samples as pyref/app/fusion.py does, feeds the tracker the filter's
    attitude and yaw as the pipeline does, and fuses the improved mode's yaw with its own sigma: the same float
    C calls in the same order as `hoverfuse run --model paper --backend c --visual-backend c --visual-mode
    MODE`, so the estimates agree to the printing: hf_example prints q with %.9f and yaw with %.6f (half a
    last digit: 5e-10, 5e-7), estimates.csv %.10g."""
    seq = simulate(tmp_path / "seq", duration=3.0, seed=22, scenario="fast-yaw")
    s = asl.read_sequence(seq)
    frames = [asl.load_frame(s.cam, i) for i in range(len(s.cam.t_ns))]
    d = camera_dir(tmp_path / "raw", s.cam, frames, s.cam.t_ns, pgm=False)
    config = RunConfig(model="paper", backend="c", visual_backend="c", visual_mode=mode, progress=False)
    fs = paper_settings(s.imu, config)
    r = subprocess.run([str(example), "-g", repr(fs.gyro_sigma), "-a", repr(fs.accel_sigma), "-h",
                        repr(fs.heading_sigma), "-c", str(d), "-v", mode, str(seq / "mav0" / "imu0" / "data.csv")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    rows = np.array([[float(x) for x in line.split(",")] for line in r.stdout.splitlines()[1:]])
    summary = run(seq, tmp_path / "out", config)
    est = np.loadtxt(tmp_path / "out" / "estimates.csv", delimiter=",", comments="#")
    vis = np.loadtxt(tmp_path / "out" / "visual_yaw.csv", delimiter=",", comments="#")
    assert summary["heading_updates"]["used"] == len(frames) - 1  # every frame but the first fused
    np.testing.assert_array_equal(rows[:, 0], est[:, 0])
    assert np.abs(rows[:, 1:5] - est[:, 1:5]).max() <= 5e-10 + 1e-12
    assert np.abs(rows[:, 7] - est[:, 7]).max() <= 5e-7 + 1e-9
    status = rows[:, 9].astype(int)
    frames_at = status >= 0
    np.testing.assert_array_equal(rows[frames_at, 0], vis[:, 0])  # each frame measured at its own sample
    np.testing.assert_array_equal(status[frames_at] == 0, vis[:, 2] == 1)
