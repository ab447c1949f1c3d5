"""Bag images in every supported encoding read as the grey frame a user expects; any other stops, named.

decode_image is compared with the grey image each message was built from (exactly, for the lossless
encodings; with OpenCV's own grey of the decoded JPEG for JPEG), and a mono16 / yuv422 bag run with the
ASL run of the sequence it was made from (byte-identical outputs).
"""
import filecmp
from types import SimpleNamespace

import cv2
import numpy as np
import pytest

from hoverfuse.pyref.app.cli import main as cli
from hoverfuse.pyref.datasets import asl, rosbag
from hoverfuse.pyref.sim.simulator import simulate
from support.bags import BagWriter

OUTPUTS = ("fused.tum", "imu_only.tum", "estimates.csv", "estimates_imu_only.csv", "visual_yaw.csv")
RAW = "sensor_msgs/msg/Image"
COMPRESSED = "sensor_msgs/msg/CompressedImage"


def grey(seed=0, h=6, w=10):
    return np.random.default_rng(seed).integers(0, 256, (h, w), dtype=np.uint8)


def raw_pixels(g: np.ndarray, encoding: str, big_endian: bool = False) -> np.ndarray:
    """The message bytes (h, step) of grey image g in ``encoding``, every channel carrying g."""
    if encoding in ("mono8", "8UC1"):
        return g
    if encoding in ("mono16", "16UC1"):
        v = g.astype(np.uint16) * 257  # 8-bit full scale as 16-bit full scale: the high byte is g
        return v.astype(">u2" if big_endian else "<u2").view(np.uint8).reshape(g.shape[0], -1)
    if encoding in ("yuv422", "yuv422_yuy2"):
        out = np.full((g.shape[0], g.shape[1] * 2), 128, np.uint8)  # U = V = 128: no colour
        first = 1 if encoding == "yuv422" else 0  # UYVY / YUYV: Y at the odd / even bytes
        out[:, first::2] = g
        return out
    n = 4 if encoding.endswith("a8") else 3
    return np.repeat(g[:, :, None], n, axis=2).reshape(g.shape[0], -1)


def raw_msg(g, encoding, big_endian=False, pad=0):
    rows = raw_pixels(g, encoding, big_endian)
    rows = np.hstack([rows, np.zeros((rows.shape[0], pad), np.uint8)])  # a step longer than the row
    return SimpleNamespace(encoding=encoding, height=g.shape[0], width=g.shape[1], step=rows.shape[1],
                           is_bigendian=int(big_endian), data=rows.ravel())


@pytest.mark.parametrize("encoding", list(rosbag.RAW_ENCODINGS))
@pytest.mark.parametrize("big_endian", [False, True])
def test_every_raw_encoding_reads_as_its_grey_frame(encoding, big_endian):
    g = grey(1)
    got = rosbag.decode_image(raw_msg(g, encoding, big_endian, pad=4), RAW)
    assert got.dtype == np.uint8 and got.shape == g.shape
    np.testing.assert_array_equal(got, g)


def test_mono16_keeps_the_high_byte():
    v = np.array([[0, 255, 256, 4095, 32768, 65535]], np.uint16)
    msg = SimpleNamespace(encoding="mono16", height=1, width=6, step=12, is_bigendian=0, data=v.view(np.uint8).ravel())
    np.testing.assert_array_equal(rosbag.decode_image(msg, RAW), [[0, 0, 1, 15, 128, 255]])


def test_png_and_jpeg_compressed_images_read_as_grey():
    g = grey(2, 32, 48)
    for fmt, img in (("mono8; png compressed", g), ("mono16; png compressed", g.astype(np.uint16) * 257),
                     ("bgr8; png compressed bgr8", cv2.cvtColor(g, cv2.COLOR_GRAY2BGR))):
        data = cv2.imencode(".png", img)[1].ravel()
        np.testing.assert_array_equal(rosbag.decode_image(SimpleNamespace(format=fmt, data=data), COMPRESSED), g)
    colour = np.dstack([g, np.roll(g, 1, 0), np.roll(g, 2, 1)])
    data = cv2.imencode(".jpg", colour)[1].ravel()
    expected = cv2.cvtColor(cv2.imdecode(data, cv2.IMREAD_COLOR), cv2.COLOR_BGR2GRAY)
    np.testing.assert_array_equal(rosbag.decode_image(SimpleNamespace(format="jpeg", data=data), COMPRESSED), expected)


def test_other_encodings_stop_with_an_error_naming_them():
    msg = raw_msg(grey(), "mono8")
    msg.encoding = "bayer_rggb8"
    with pytest.raises(rosbag.BagError, match="image encoding 'bayer_rggb8' is not supported"):
        rosbag.decode_image(msg, RAW)
    data = cv2.imencode(".png", grey())[1].ravel()
    with pytest.raises(rosbag.BagError, match="CompressedImage format 'tiff' is not supported"):
        rosbag.decode_image(SimpleNamespace(format="tiff", data=data), COMPRESSED)
    short = raw_msg(grey(), "mono16")
    short.data = short.data[:-3]
    assert rosbag.decode_image(short, RAW) is None  # a supported encoding with bad data: a counted corrupt frame


# --------------------------------------------------------------------------- bag runs


@pytest.fixture(scope="module")
def seq(tmp_path_factory):
    return simulate(tmp_path_factory.mktemp("encseq") / "hover", duration=2.0, seed=4)


def write_encoded_bag(seq_dir, path, encoding, size=None):
    """The sequence as a ROS1 bag with its frames in ``encoding`` (``size``: (w, h) of every frame instead)."""
    seq = asl.read_sequence(seq_dir)
    with BagWriter(path, 1) as w:
        for t, g, a in zip(seq.imu.t_ns.tolist(), seq.imu.gyro, seq.imu.accel):
            w.write("/imu0", "sensor_msgs/msg/Imu", t, w.imu(t, g, a))
        for t, f in zip(seq.cam.t_ns.tolist(), seq.cam.files):
            img = cv2.imread(str(f), cv2.IMREAD_UNCHANGED)
            img = img if size is None else cv2.resize(img, size)
            rows = raw_pixels(img, encoding)
            msg = w.T[RAW](header=w.header(t, "cam"), height=img.shape[0], width=img.shape[1], encoding=encoding,
                           is_bigendian=0, step=rows.shape[1], data=np.ascontiguousarray(rows).ravel())
            w.write("/cam0/image_raw", RAW, t, msg)
    return path


def calibration(seq):
    return ["--calibration", str(seq / "mav0" / "cam0" / "sensor.yaml"),
            "--imu-calibration", str(seq / "mav0" / "imu0" / "sensor.yaml")]


@pytest.mark.parametrize("encoding", ["mono16", "yuv422"])
def test_mono16_and_yuv422_bag_runs_equal_the_asl_run(seq, tmp_path, encoding):
    """A bag of mono16 (g * 257) or yuv422 (Y = g) frames gives the ASL run's output files exactly."""
    assert cli(["run", str(seq), "--out", str(tmp_path / "asl"), "--no-progress"]) == 0
    bag = write_encoded_bag(seq, tmp_path / "enc.bag", encoding)
    assert cli(["run", str(bag), "--out", str(tmp_path / "bag"), "--no-progress", *calibration(seq)]) == 0
    assert [n for n in OUTPUTS if not filecmp.cmp(tmp_path / "asl" / n, tmp_path / "bag" / n, shallow=False)] == []


def test_a_wrong_size_bag_frame_stops_naming_the_frame_and_both_sizes(seq, tmp_path, capsys):
    """Frames 64x48 against a 752x480 calibration: exit 2 naming a frame's stamp and both sizes."""
    bag = write_encoded_bag(seq, tmp_path / "small.bag", "mono8", size=(64, 48))
    assert cli(["convert", str(bag), str(tmp_path / "asl"), *calibration(seq)]) == 2
    t0 = int(asl.read_camera(seq / "mav0" / "cam0").t_ns[0])
    cam = asl.read_camera(seq / "mav0" / "cam0").camera
    assert f"/cam0/image_raw frame {t0} ns is 64x48, the calibration says {cam.width}x{cam.height}" in capsys.readouterr().err
