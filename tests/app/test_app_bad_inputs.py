"""`hoverfuse run` on inputs that would silently degrade it: each says so on the console or stops.

Each test damages a copy of one short simulated hover (tests/support/sequences.py style) and compares the
exit code, the console lines and the files written with what docs/pipeline.md states for that case.
"""
import filecmp
import shutil

import cv2
import numpy as np
import pytest

from hoverfuse.pyref.app.cli import main as cli
from hoverfuse.pyref.datasets import asl
from hoverfuse.pyref.sim.simulator import simulate


@pytest.fixture(scope="module")
def seq(tmp_path_factory):
    return simulate(tmp_path_factory.mktemp("badseq") / "hover", duration=2.0, seed=5)


def copy(seq, tmp_path, name="copy"):
    return shutil.copytree(seq, tmp_path / name)


def run(src, out, *extra):
    return cli(["run", str(src), "--out", str(out), "--no-progress", *extra])


def test_a_sequence_without_cam0_says_it_runs_imu_only(seq, tmp_path, capsys):
    """No cam0: exit 0 and one console line that the run is IMU-only (fused = IMU-only files)."""
    src = copy(seq, tmp_path)
    shutil.rmtree(src / "mav0" / "cam0")
    assert run(src, tmp_path / "out") == 0
    err = capsys.readouterr().err.splitlines()
    assert [line for line in err if "IMU-only" in line] == [
        f"hoverfuse run: IMU-only run: {src.resolve()} has no mav0/cam0, so no heading update; fused = IMU-only"]
    assert filecmp.cmp(tmp_path / "out" / "fused.tum", tmp_path / "out" / "imu_only.tum", shallow=False)


def test_no_visual_yaw_stops_with_the_counts_unless_imu_only(seq, tmp_path, capsys):
    """Every frame unreadable: exit 2 naming the counts, nothing written; --imu-only: exit 0, said so."""
    src = copy(seq, tmp_path)
    cam = asl.read_camera(src / "mav0" / "cam0")
    for f in cam.files:
        f.write_bytes(b"not a png")
    n = len(cam.files)
    assert run(src, tmp_path / "out") == 2
    err = capsys.readouterr().err
    assert f"no frame gave a visual yaw ({n} frames: no_image {n})" in err and "--imu-only" in err
    assert not (tmp_path / "out" / "fused.tum").exists()
    assert run(src, tmp_path / "out2", "--imu-only") == 0
    err = capsys.readouterr().err
    assert "IMU-only run (--imu-only)" in err
    assert filecmp.cmp(tmp_path / "out2" / "fused.tum", tmp_path / "out2" / "imu_only.tum", shallow=False)
    assert not (tmp_path / "out2" / "visual_yaw.csv").exists()


def test_a_wrong_size_frame_stops_naming_the_file_and_both_sizes(seq, tmp_path, capsys):
    """One frame 64x48 in a 752x480 sequence: exit 2, the message names that file and both sizes."""
    src = copy(seq, tmp_path)
    cam = asl.read_camera(src / "mav0" / "cam0")
    rng = np.random.default_rng(3)
    cv2.imwrite(str(cam.files[6]), rng.integers(0, 255, (48, 64), dtype=np.uint8))
    assert run(src, tmp_path / "out") == 2
    err = capsys.readouterr().err
    assert f"{cam.files[6]}: frame 6" in err
    assert f"is 64x48, sensor.yaml says {cam.camera.width}x{cam.camera.height}" in err
    assert not (tmp_path / "out" / "fused.tum").exists()


def test_nan_and_inf_imu_rows_warn_with_the_count_and_the_first_line(seq, tmp_path, capsys):
    """NaN in line 41, Inf in line 90: one warning naming 2 rows and line 41; the run still succeeds."""
    src = copy(seq, tmp_path)
    csv = src / "mav0" / "imu0" / "data.csv"
    lines = csv.read_text().splitlines()
    for number, value in ((41, "nan"), (90, "inf")):
        cells = lines[number - 1].split(",")
        cells[4] = value
        lines[number - 1] = ",".join(cells)
    csv.write_text("\n".join(lines) + "\n")
    assert run(src, tmp_path / "out") == 0
    warnings = [line for line in capsys.readouterr().err.splitlines() if "NaN or Inf" in line]
    assert len(warnings) == 1
    assert "warning: 2 IMU row(s) hold NaN or Inf, the first at line 41 of" in warnings[0]
    assert str(csv.resolve()) in warnings[0] or str(csv) in warnings[0]
