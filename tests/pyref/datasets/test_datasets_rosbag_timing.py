"""A bag's conversion keeps the calibration's timing: the cam0 sensor.yaml given with --calibration states
timeshift_cam_imu and line_delay (Kalibr's keys), and the converted sequence's cam0 sensor.yaml states the
same numbers, read back exactly; a calibration whose line delay is bad stops the conversion, naming it; a
calibration without them converts to a sensor.yaml without them."""
import pytest
import yaml

from support.bags import write_bag
from hoverfuse.pyref.app.cli import main as cli
from hoverfuse.pyref.datasets import asl
from hoverfuse.pyref.sim.simulator import simulate

TIMESHIFT = -8.121e-05        # Kalibr's example timeshift_cam_imu
LINE_DELAY = 3.3966922363735363e-05  # Kalibr's example line_delay (s per row)


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("bagtiming")
    seq = simulate(tmp / "seq", duration=0.5, seed=8, width=188, height=120)
    return seq, write_bag(seq, tmp / "seq.bag", ros=1, groundtruth=False)


def _calibration(seq, path, **fields):
    data = yaml.safe_load((seq / "mav0" / "cam0" / "sensor.yaml").read_text())
    path.write_text(yaml.safe_dump({**data, **fields}))
    return path


def test_convert_carries_the_time_offset_and_the_line_delay_over(bag, tmp_path):
    seq, b = bag
    cal = _calibration(seq, tmp_path / "cam0.yaml", timeshift_cam_imu=TIMESHIFT, line_delay=LINE_DELAY)
    assert cli(["convert", str(b), str(tmp_path / "asl"), "--calibration", str(cal)]) == 0
    cam = asl.read_camera(tmp_path / "asl" / "mav0" / "cam0")
    assert (cam.timeshift_cam_imu, cam.line_delay) == (TIMESHIFT, LINE_DELAY)
    assert cam.readout_s == LINE_DELAY * 120


def test_convert_without_them_states_none(bag, tmp_path):
    seq, b = bag
    assert cli(["convert", str(b), str(tmp_path / "asl"), "--calibration",
                str(seq / "mav0" / "cam0" / "sensor.yaml")]) == 0
    cam = asl.read_camera(tmp_path / "asl" / "mav0" / "cam0")
    assert (cam.timeshift_cam_imu, cam.line_delay) == (None, None)


def test_a_bad_line_delay_in_the_calibration_stops_the_conversion(bag, tmp_path, capsys):
    """A readout of 120 rows x 1 ms = 120 ms against the 50 ms frame interval of the 20 Hz frames."""
    seq, b = bag
    cal = _calibration(seq, tmp_path / "cam0.yaml", line_delay=1e-3)
    assert cli(["convert", str(b), str(tmp_path / "asl"), "--calibration", str(cal)]) == 2
    err = capsys.readouterr().err
    assert "cam0.yaml" in err and "line_delay" in err and "frame interval" in err
