"""cam0/sensor.yaml's line_delay (Kalibr's rolling-shutter key, s per row) as read_camera gives it: the
stated number exactly and its readout line_delay x rows, None (a global shutter, readout 0) when absent,
and an error naming the file and field for a value that is negative, not finite, or whose readout is not
shorter than the frame interval; write_camera_index writes the timing fields it is given."""
from __future__ import annotations

import numpy as np
import pytest
import yaml

from hoverfuse.pyref.datasets import asl
from hoverfuse.pyref.vision.camera import CameraModel

ROWS = 48
INTERVAL_NS = 50_000_000  # the frames' stamps 50 ms apart (20 Hz)
# Kalibr's own example (its rolling-shutter calibration's camchain, 640x480): 34 µs per row
KALIBR_LINE_DELAY = 3.3966922363735363e-05


def _cam0(tmp_path, extra: dict):
    camera = CameraModel(width=64, height=ROWS, fu=40.5, fv=40.25, cu=31.5, cv=23.75)
    t = np.array([10, 10 + INTERVAL_NS, 10 + 2 * INTERVAL_NS], np.int64)
    d = asl.write_camera_index(tmp_path, t, ["a.png", "b.png", "c.png"], camera)
    data = yaml.safe_load((d / "sensor.yaml").read_text())
    (d / "sensor.yaml").write_text(yaml.safe_dump({**data, **extra}))
    return d


def test_the_stated_line_delay_is_read_exactly_and_gives_the_readout(tmp_path):
    """The value against the number written; the readout against line_delay x the rows of resolution."""
    cam = asl.read_camera(_cam0(tmp_path, {"line_delay": KALIBR_LINE_DELAY}))
    assert cam.line_delay == KALIBR_LINE_DELAY
    assert cam.readout_s == KALIBR_LINE_DELAY * ROWS


@pytest.mark.parametrize("extra", [{}, {"line_delay": 0.0}])
def test_no_field_or_zero_is_a_global_shutter(tmp_path, extra):
    cam = asl.read_camera(_cam0(tmp_path, extra))
    assert cam.readout_s == 0.0
    assert cam.line_delay == (None if not extra else 0.0)


@pytest.mark.parametrize("value,why", [("soon", "number"), (float("nan"), "not finite"), (float("inf"), "not finite"),
                                       (-1e-6, "negative"),
                                       # a readout of exactly one frame interval, and one beyond it
                                       (INTERVAL_NS * 1e-9 / ROWS, "frame interval"), (2e-3, "frame interval")])
def test_a_bad_line_delay_names_the_file_the_field_and_why(tmp_path, value, why):
    d = _cam0(tmp_path, {"line_delay": value})
    with pytest.raises(asl.SequenceError, match=rf"sensor\.yaml.*line_delay.*{why}"):
        asl.read_camera(d)


def test_the_writer_writes_the_timing_it_is_given_and_nothing_for_none(tmp_path):
    """write_camera_index's timing fields read back as written; None fields stay absent, so a sensor.yaml
    without timing is the camera's alone."""
    camera = CameraModel(width=64, height=ROWS, fu=40.5, fv=40.25, cu=31.5, cv=23.75)
    t = np.array([0, INTERVAL_NS], np.int64)
    d = asl.write_camera_index(tmp_path / "a", t, ["a.png", "b.png"], camera,
                               {"timeshift_cam_imu": -8.121e-05, "line_delay": 5e-5})
    cam = asl.read_camera(d)
    assert (cam.timeshift_cam_imu, cam.line_delay) == (-8.121e-05, 5e-5)
    plain = asl.write_camera_index(tmp_path / "b", t, ["a.png", "b.png"], camera,
                                   {"timeshift_cam_imu": None, "line_delay": None})
    assert yaml.safe_load((plain / "sensor.yaml").read_text()) == camera.to_sensor_yaml()
