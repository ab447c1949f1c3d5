"""cam0/sensor.yaml's timeshift_cam_imu (Kalibr's t_imu = t_cam + S) as read_camera gives it: the stated
number exactly, None when absent, and an error naming the file for a value that is not a finite number."""
from __future__ import annotations

import numpy as np
import pytest
import yaml

from hoverfuse.pyref.datasets import asl
from hoverfuse.pyref.vision.camera import CameraModel


def _cam0(tmp_path, extra: dict):
    camera = CameraModel(width=64, height=48, fu=40.5, fv=40.25, cu=31.5, cv=23.75)
    d = asl.write_camera_index(tmp_path, np.array([10, 20], np.int64), ["a.png", "b.png"], camera)
    data = yaml.safe_load((d / "sensor.yaml").read_text())
    (d / "sensor.yaml").write_text(yaml.safe_dump({**data, **extra}))
    return d


def test_the_stated_offset_is_read_exactly(tmp_path):
    """Kalibr's own example value, written as Kalibr writes it, against the number itself."""
    d = _cam0(tmp_path, {"timeshift_cam_imu": -8.121e-05})
    assert asl.read_camera(d).timeshift_cam_imu == -8.121e-05
    d.joinpath("sensor.yaml").write_text(d.joinpath("sensor.yaml").read_text().replace("-8.121e-05", "'0.015'"))
    assert asl.read_camera(d).timeshift_cam_imu == 0.015  # a string pyyaml leaves unparsed is still a number


def test_no_field_is_none_and_the_writer_states_none(tmp_path):
    d = _cam0(tmp_path, {})
    assert asl.read_camera(d).timeshift_cam_imu is None
    assert "timeshift" not in (d / "sensor.yaml").read_text()


@pytest.mark.parametrize("value", ["soon", float("nan"), float("inf")])
def test_a_bad_offset_names_the_file_and_field(tmp_path, value):
    d = _cam0(tmp_path, {"timeshift_cam_imu": value})
    with pytest.raises(asl.SequenceError, match=r"sensor\.yaml.*timeshift_cam_imu"):
        asl.read_camera(d)
