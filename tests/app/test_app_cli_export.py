"""`hoverfuse export-c-input SEQ DIR`: its output rule and its errors, on a small simulated sequence (each case
compares the folder's files, or their absence, with what the rule says, and the stderr with the expected
words), and its pieces against what they stand for: camera.txt's numbers against the HfCamera that
visual_binding.c_camera builds for the pipeline, a PGM against OpenCV's reading of it. That hf_example
runs on the folder as on the test's own is tests/c/examples/test_example_camera.py."""
import shutil

import cv2
import numpy as np
import pytest

from hoverfuse.firmware_c.visual_binding import c_camera
from hoverfuse.pyref.app import c_input, cli
from hoverfuse.pyref.sim.simulator import simulate
from hoverfuse.pyref.vision.camera import CameraModel


@pytest.fixture(scope="module")
def seq(tmp_path_factory):
    return simulate(tmp_path_factory.mktemp("small") / "seq", duration=0.5, seed=3, width=188, height=120)


def export(*args) -> int:
    return cli.main(["export-c-input", *map(str, args)])


def test_a_non_empty_folder_needs_overwrite(seq, tmp_path, capsys):
    out = tmp_path / "c"
    assert export(seq, out) == 0
    names = sorted(p.name for p in out.iterdir())
    assert names[:3] == ["00000.pgm", "00001.pgm", "00002.pgm"] and names[-3:] == ["camera.txt", "data.csv", "imu.csv"]
    capsys.readouterr()
    assert export(seq, out, "--raw") == 2
    assert capsys.readouterr().err == (f"hoverfuse export-c-input: error: {out} already exists and is not empty: "
                                       "give --overwrite to replace what hoverfuse export-c-input wrote there, "
                                       "or choose another folder\n")
    assert sorted(p.name for p in out.iterdir()) == names  # untouched
    assert export(seq, out, "--raw", "--overwrite") == 0
    assert sorted(p.name for p in out.iterdir()) == ["camera.txt", "data.csv", "frames.raw", "imu.csv"]  # no stale PGM
    assert (out / "frames.raw").stat().st_size == 10 * 188 * 120  # 0.5 s at 20 Hz
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c"]  # no work folder left beside it


def test_overwrite_replaces_what_it_wrote_and_keeps_the_rest(seq, tmp_path):
    """pyref/output_folder.py's rule, as for every command: a user's file in DIR stays, the export's files
    are replaced (here PGM frames by one frames.raw), and DIR naming a file is an error."""
    out = tmp_path / "mine"
    assert export(seq, out) == 0
    (out / "notes.txt").write_text("keep me")
    assert export(seq, out, "--overwrite", "--raw") == 0
    assert sorted(p.name for p in out.iterdir()) == ["camera.txt", "data.csv", "frames.raw", "imu.csv", "notes.txt"]
    assert (out / "notes.txt").read_text() == "keep me"
    assert export(seq, out / "notes.txt") == 2


def test_no_camera_and_a_bad_frame_are_errors_that_leave_nothing(seq, tmp_path, capsys):
    bare = tmp_path / "imu-only"
    shutil.copytree(seq, bare)
    shutil.rmtree(bare / "mav0" / "cam0")
    assert export(bare, tmp_path / "a") == 2
    assert "no camera frames (mav0/cam0) to export" in capsys.readouterr().err
    broken = tmp_path / "broken"
    shutil.copytree(seq, broken)
    frame = sorted((broken / "mav0" / "cam0" / "data").iterdir())[4]
    frame.write_bytes(b"not a png")
    assert export(broken, tmp_path / "b") == 2
    assert f"{frame.name}: frame 4 cannot be read as an image" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["broken", "imu-only"]  # no DIR, no work folder


def test_camera_line_is_the_pipelines_hf_camera():
    R = cv2.Rodrigues(np.array([0.1, -0.2, 3.0]))[0]
    T = np.eye(4)
    T[:3, :3] = R
    cam = CameraModel(width=640, height=400, fu=300.5, fv=301.25, cu=320.1, cv=199.9, T_BS=T,
                      distortion_model="equidistant", distortion=(0.01, -0.002, 0.0003, -4e-5))
    values = c_input.camera_line(cam).split(" ")
    c = c_camera(cam)
    assert [int(v) for v in values[:2]] + [int(values[6])] == [c.width, c.height, c.model] == [640, 400, 1]
    np.testing.assert_array_equal(np.float32([float(v) for v in values[2:6]]), np.float32([c.fu, c.fv, c.cu, c.cv]))
    np.testing.assert_array_equal(np.float32([float(v) for v in values[7:12]]), np.float32(list(c.dist)))
    np.testing.assert_array_equal(np.float32([float(v) for v in values[12:21]]), np.float32(list(c.R_BS)))
    assert len(values) == 22 and values[21] == "0.0"  # a global shutter: no readout to undo
    assert c_input.camera_line(CameraModel(8, 4, 1, 1, 4, 2)).split(" ")[6] == "0"
    assert c_input.camera_line(cam, 0.48).split(" ")[21] == "0.48"


def test_pgm_is_read_back_as_the_frame(tmp_path):
    frame = np.random.default_rng(5).integers(0, 256, size=(7, 11), dtype=np.uint8)
    (tmp_path / "f.pgm").write_bytes(c_input.pgm(frame))
    np.testing.assert_array_equal(cv2.imread(str(tmp_path / "f.pgm"), cv2.IMREAD_UNCHANGED), frame)
