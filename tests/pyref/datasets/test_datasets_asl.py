"""ASL/EuRoC reader and writer: exact round trips, frame conventions and helpful errors."""
from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from hoverfuse.pyref.datasets import asl
from hoverfuse.pyref.vision.camera import CameraModel

T0 = 1_403_636_579_758_555_392  # a real EuRoC timestamp (beyond float64's exact integers)


def _imu(n=50, seed=0) -> asl.ImuData:
    rng = np.random.default_rng(seed)
    t = T0 + np.cumsum(rng.integers(4_999_000, 5_001_000, n)).astype(np.int64)
    gyro = rng.normal(0, 0.1, (n, 3)) * 10.0 ** rng.integers(-9, 3, (n, 3))  # many magnitudes
    accel = rng.normal(0, 1, (n, 3)) + [0, 0, 9.81]
    if n > 11:
        gyro[7, 1] = np.nan
        accel[9, 2] = np.nan
        accel[11, 0] = np.inf
    sensor = asl.ImuSensor(200.0, 1.6968e-4, 1.9393e-5, 2.0e-3, 3.0e-3)
    return asl.ImuData(t, gyro, accel, sensor)


def _camera(T=None) -> CameraModel:
    T = np.eye(4) if T is None else T
    return CameraModel(width=64, height=48, fu=40.5, fv=40.25, cu=31.5, cv=23.75, T_BS=T)


def _down_T(t=(0.02, 0.0, -0.03)) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])
    T[:3, 3] = t
    return T


def _write_frames(root: Path, t_ns, camera: CameraModel, shape=None) -> list[str]:
    names = [f"{int(t)}.png" for t in t_ns]
    d = asl.write_camera_index(root, t_ns, names, camera)
    h, w = shape or (camera.height, camera.width)
    for k, n in enumerate(names):
        cv2.imwrite(str(d / "data" / n), np.full((h, w), 10 * k % 256, np.uint8))
    return names


def _quats(n, seed=1) -> np.ndarray:
    q = np.random.default_rng(seed).normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def _R(q) -> np.ndarray:
    """Rotation matrix of a unit wxyz quaternion, written out independently of the package."""
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def _sequence(tmp_path: Path, n=30) -> Path:
    imu = _imu(n)
    asl.write_imu(tmp_path, imu)
    _write_frames(tmp_path, imu.t_ns[::10], _camera(_down_T()))
    gt = asl.GroundTruth(imu.t_ns.copy(), np.random.default_rng(2).normal(size=(n, 3)), _quats(n))
    asl.write_groundtruth(tmp_path, gt)
    return tmp_path


# ------------------------------------------------------------------------------------ round trips

def test_imu_round_trip_is_exact(tmp_path):
    imu = _imu()
    asl.write_imu(tmp_path, imu)
    back = asl.read_imu(tmp_path)
    assert back.t_ns.dtype == np.int64 and np.array_equal(back.t_ns, imu.t_ns)
    assert np.array_equal(back.gyro, imu.gyro, equal_nan=True)
    assert np.array_equal(back.accel, imu.accel, equal_nan=True)
    assert back.sensor.rate_hz == 200.0 and back.sensor.gyroscope_noise_density == 1.6968e-4
    assert back.sensor.accelerometer_random_walk == 3.0e-3 and np.array_equal(back.sensor.T_BS, np.eye(4))
    assert back.n_nan == 3  # samples 7, 9, 11 are kept but counted


def test_camera_index_round_trip_and_frames(tmp_path):
    cam = _camera(_down_T())
    t = T0 + np.arange(5, dtype=np.int64) * 50_000_000 + 7
    names = _write_frames(tmp_path, t, cam)
    back = asl.read_camera(tmp_path)
    assert np.array_equal(back.t_ns, t) and back.n_missing == 0
    assert [f.name for f in back.files] == names and all(f.is_absolute() for f in back.files)
    c = back.camera
    assert (c.width, c.height, c.fu, c.fv, c.cu, c.cv) == (64, 48, 40.5, 40.25, 31.5, 23.75)
    assert np.array_equal(c.T_BS, cam.T_BS)
    img = asl.load_frame(back, 3)
    assert img.dtype == np.uint8 and img.shape == (48, 64) and img[0, 0] == 30


def test_groundtruth_round_trip_8_and_17_columns(tmp_path):
    n = 40
    t = T0 + np.arange(n, dtype=np.int64) * 5_000_000
    rng = np.random.default_rng(3)
    gt = asl.GroundTruth(t, rng.normal(size=(n, 3)), _quats(n))
    asl.write_groundtruth(tmp_path / "a", gt)
    back = asl.read_groundtruth(tmp_path / "a")
    assert np.array_equal(back.t_ns, t) and np.array_equal(back.position, gt.position)
    assert np.array_equal(back.q, gt.q) and back.velocity is None
    full = asl.GroundTruth(t, gt.position, gt.q, rng.normal(size=(n, 3)), rng.normal(size=(n, 3)) * 1e-3,
                           rng.normal(size=(n, 3)) * 1e-2)
    asl.write_groundtruth(tmp_path / "b", full)
    header = (tmp_path / "b/mav0/state_groundtruth_estimate0/data.csv").read_text().splitlines()[0]
    assert header.count(",") == 16
    back = asl.read_groundtruth(tmp_path / "b" / "mav0")
    for name in ("position", "q", "velocity", "gyro_bias", "accel_bias"):
        assert np.array_equal(getattr(back, name), getattr(full, name)), name


def test_read_sequence_from_root_or_mav0(tmp_path):
    root = _sequence(tmp_path)
    for p in (root, root / "mav0"):
        seq = asl.read_sequence(p)
        assert seq.root == root.resolve()
        assert len(seq.imu.t_ns) == 30 and len(seq.cam.t_ns) == 3 and len(seq.groundtruth.t_ns) == 30
        assert np.array_equal(seq.cam.camera.T_BS, _down_T())  # identity IMU: camera left as written


def test_sequence_without_camera_or_groundtruth(tmp_path):
    asl.write_imu(tmp_path, _imu(5))
    seq = asl.read_sequence(tmp_path)
    assert seq.cam is None and seq.groundtruth is None


def test_euroc_yaml_directive_and_unit_suffixes(tmp_path):
    """Real EuRoC files: '%YAML:1.0' first line, '1e-04'-style numbers pyyaml leaves as strings."""
    d = tmp_path / "mav0" / "imu0"
    d.mkdir(parents=True)
    (d / "sensor.yaml").write_text(
        "%YAML:1.0\n---\nsensor_type: imu\ncomment: VI-Sensor IMU (ADIS16448)\n"
        "T_BS:\n  cols: 4\n  rows: 4\n  data: [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0,\n"
        "         0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0]\nrate_hz: 200\n"
        "gyroscope_noise_density: 1.6968e-04\ngyroscope_random_walk: 1.9393e-05\n"
        "accelerometer_noise_density: 2e-03\naccelerometer_random_walk: 3.0000e-3\n")
    (d / "data.csv").write_text(
        "#timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y [rad s^-1],w_RS_S_z [rad s^-1],"
        "a_RS_S_x [m s^-2],a_RS_S_y [m s^-2],a_RS_S_z [m s^-2]\r\n"
        "1403636579758555392,-0.099134701513277898,0.14730578886832138,0.02722713633111154,"
        "8.1476917083333333,-0.37592158333333331,-2.4026292499999999\r\n"
        "1403636579763555584,-0.099134701513277898,0.14032447186034408,0.029321531433504361,"
        "8.033280791666666,-0.40861041666666664,-2.4026292499999999\r\n")
    imu = asl.read_imu(tmp_path)
    assert imu.sensor.accelerometer_noise_density == 2e-3 and imu.sensor.rate_hz == 200.0
    assert imu.t_ns[1] == 1403636579763555584 and imu.accel[1, 0] == 8.033280791666666


# ------------------------------------------------------------------------------------ frames of reference

def test_non_identity_imu_T_BS_reexpresses_camera_and_groundtruth(tmp_path):
    root = _sequence(tmp_path)
    c, s = math.cos(0.3), math.sin(0.3)
    T_imu = np.eye(4)
    T_imu[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    T_imu[:3, 3] = [0.1, -0.05, 0.02]
    imu = asl.read_imu(root)
    asl.write_imu(root, asl.ImuData(imu.t_ns, imu.gyro, imu.accel,
                                    asl.ImuSensor(200.0, 1e-4, 1e-5, 1e-3, 1e-3, T_BS=T_imu)))
    seq = asl.read_sequence(root)
    assert np.allclose(seq.cam.camera.T_BS, np.linalg.inv(T_imu) @ _down_T(), atol=1e-15)
    assert np.array_equal(seq.imu.gyro, imu.gyro, equal_nan=True)  # IMU data stay in the IMU frame
    gt_B = asl.read_groundtruth(root)
    for k in (0, 13, 29):
        R_WB = _R(gt_B.q[k])
        assert np.allclose(_R(seq.groundtruth.q[k]), R_WB @ T_imu[:3, :3], atol=1e-12)
        assert np.allclose(seq.groundtruth.position[k], gt_B.position[k] + R_WB @ T_imu[:3, 3], atol=1e-12)


def test_vicon_poses_are_converted_to_the_body_frame(tmp_path):
    n = 10
    t = T0 + np.arange(n, dtype=np.int64) * 10_000_000
    q_WS, p_WS = _quats(n, 5), np.random.default_rng(6).normal(size=(n, 3))
    d = tmp_path / "mav0" / "vicon0"
    d.mkdir(parents=True)
    rows = "".join(f"{ti},{','.join(repr(float(v)) for v in np.r_[p, q])}\n" for ti, p, q in zip(t, p_WS, q_WS))
    (d / "data.csv").write_text("#timestamp [ns],p_RS_R_x [m],p_RS_R_y [m],p_RS_R_z [m],"
                                "q_RS_w [],q_RS_x [],q_RS_y [],q_RS_z []\n" + rows)
    T_BS = _down_T((0.07, -0.02, 0.1))
    (d / "sensor.yaml").write_text("sensor_type: visual-inertial\nT_BS:\n  cols: 4\n  rows: 4\n  data: "
                                   + str([float(v) for v in T_BS.ravel()]) + "\n")
    gt = asl.read_groundtruth(tmp_path)
    for k in range(n):
        T_WS = np.eye(4)
        T_WS[:3, :3], T_WS[:3, 3] = _R(q_WS[k]), p_WS[k]
        T_WB = T_WS @ np.linalg.inv(T_BS)
        assert np.allclose(_R(gt.q[k]), T_WB[:3, :3], atol=1e-12)
        assert np.allclose(gt.position[k], T_WB[:3, 3], atol=1e-12)


# ------------------------------------------------------------------------------------ malformed input

def _imu_csv(tmp_path) -> Path:
    asl.write_imu(tmp_path, _imu(12))
    return tmp_path / "mav0" / "imu0" / "data.csv"


def _edit_line(path: Path, line_no: int, fn) -> None:
    lines = path.read_text().splitlines()
    lines[line_no - 1] = fn(lines[line_no - 1])
    path.write_text("\n".join(lines) + "\n")


def _error(tmp_path, *parts) -> str:
    with pytest.raises(asl.SequenceError) as exc:
        asl.read_sequence(tmp_path)
    msg = str(exc.value)
    for p in parts:
        assert p in msg, msg
    return msg


def test_renamed_column(tmp_path):
    csv = _imu_csv(tmp_path)
    _edit_line(csv, 1, lambda s: s.replace("w_RS_S_y", "gyro_y"))
    _error(tmp_path, "imu0/data.csv", "line 1, column 3", "w_RS_S_y", "gyro_y")


def test_missing_column(tmp_path):
    csv = _imu_csv(tmp_path)
    text = csv.read_text().splitlines()
    csv.write_text("\n".join(",".join(l.split(",")[:6]) for l in text) + "\n")
    _error(tmp_path, "imu0/data.csv", "line 1", "a_RS_S_z")


def test_duplicate_timestamp(tmp_path):
    csv = _imu_csv(tmp_path)
    prev = csv.read_text().splitlines()[3].split(",")[0]
    _edit_line(csv, 5, lambda s: prev + s[s.index(","):])
    _error(tmp_path, "imu0/data.csv", "line 5, column 1", "duplicate timestamp", "line 4")


def test_non_monotonic_timestamp(tmp_path):
    csv = _imu_csv(tmp_path)
    _edit_line(csv, 6, lambda s: str(int(s.split(",")[0]) - 20_000_000) + s[s.index(","):])
    _error(tmp_path, "line 6", "backwards")


def test_non_numeric_cell_and_nan_timestamp(tmp_path):
    csv = _imu_csv(tmp_path)
    _edit_line(csv, 3, lambda s: ",".join(s.split(",")[:4] + ["abc"] + s.split(",")[5:]))
    _error(tmp_path, "line 3, column 5", "a_RS_S_x", "'abc'")
    csv = _imu_csv(tmp_path)
    _edit_line(csv, 4, lambda s: "nan" + s[s.index(","):])
    _error(tmp_path, "line 4, column 1", "NaN")


def test_wrong_column_count_in_a_row(tmp_path):
    csv = _imu_csv(tmp_path)
    _edit_line(csv, 7, lambda s: s + ",1.0")
    _error(tmp_path, "line 7", "expected 7 columns, found 8")


def _drop_fields(y: Path, *keys) -> None:
    y.write_text("\n".join(l for l in y.read_text().splitlines() if not l.startswith(keys)) + "\n")


def test_missing_sensor_yaml_field_and_file(tmp_path):
    _imu_csv(tmp_path)
    y = tmp_path / "mav0" / "imu0" / "sensor.yaml"
    _drop_fields(y, "gyroscope_noise_density")  # the filters need it: still required
    _error(tmp_path, "imu0/sensor.yaml", "missing field 'gyroscope_noise_density'")
    y.unlink()
    _error(tmp_path, "imu0/sensor.yaml", "not found")


def test_absent_random_walks_take_the_filters_documented_defaults(tmp_path, capsys):
    from hoverfuse.pyref.app import estimators
    from hoverfuse.pyref.app.fusion import RunConfig, run
    from hoverfuse.pyref.reference.bias_ekf import BiasEkfSettings

    _imu_csv(tmp_path)
    stated = estimators.bias_settings(asl.read_imu(tmp_path), RunConfig(model="bias-accel"))  # both walks
    assert (stated.gyro_random_walk, stated.accel_random_walk) == (1.9393e-5, 3.0e-3)  # the file's
    assert capsys.readouterr().err == ""
    y = tmp_path / "mav0" / "imu0" / "sensor.yaml"
    _drop_fields(y, "gyroscope_random_walk", "accelerometer_random_walk")
    imu = asl.read_imu(tmp_path)
    assert imu.sensor.gyroscope_random_walk is None and imu.sensor.accelerometer_random_walk is None
    s = estimators.bias_settings(imu, RunConfig(model="bias-accel"))
    assert (s.gyro_random_walk, s.accel_random_walk) == (1e-4, 1e-3)  # README's documented defaults
    assert (s.gyro_random_walk, s.accel_random_walk) == (BiasEkfSettings.gyro_random_walk,
                                                        BiasEkfSettings.accel_random_walk)
    assert s.gyro_noise_density == 1.6968e-4  # the stated density still reaches the filter
    err = capsys.readouterr().err.splitlines()
    assert err == ["hoverfuse run: sensor.yaml has no gyroscope_random_walk: the default 0.0001 rad/s²/√Hz is used",
                   "hoverfuse run: sensor.yaml has no accelerometer_random_walk: the default 0.001 m/s³/√Hz is used"]
    # only what the model uses and the run does not set itself is noted
    estimators.bias_settings(imu, RunConfig(model="bias"))
    assert capsys.readouterr().err.splitlines() == err[:1]
    estimators.bias_settings(imu, RunConfig(model="bias-accel", filter_overrides={"gyro_random_walk": 2e-4}))
    assert capsys.readouterr().err.splitlines() == err[1:]
    summary = run(tmp_path, tmp_path / "out", RunConfig(model="bias-accel", progress=False))  # the run's filter
    used = summary["filter_settings"]
    assert (used["gyro_random_walk"], used["accel_random_walk"]) == (1e-4, 1e-3)
    assert "no gyroscope_random_walk" in capsys.readouterr().err
    asl.write_imu(tmp_path / "copy", imu)  # an unknown random walk stays absent on a round trip
    assert "random_walk" not in (tmp_path / "copy" / "mav0" / "imu0" / "sensor.yaml").read_text()
    y.write_text(y.read_text() + "gyroscope_random_walk: 0\n")  # 0: not known either (a constant-bias simulation)
    assert estimators.bias_settings(asl.read_imu(tmp_path), RunConfig()).gyro_random_walk == 1e-4
    assert "states gyroscope_random_walk 0: the default 0.0001" in capsys.readouterr().err


@pytest.mark.parametrize("key,value,why", [
    ("gyroscope_random_walk", "abc", "is not a number"), ("gyroscope_random_walk", "-1.9e-5", ">= 0"),
    ("accelerometer_random_walk", ".nan", ">= 0"), ("accelerometer_random_walk", "-.inf", ">= 0"),
    ("gyroscope_noise_density", "-1e-4", ">= 0"), ("accelerometer_noise_density", ".inf", ">= 0"),
    ("gyroscope_random_walk", "[1, 2]", "is not a number")])
def test_malformed_noise_figures_are_refused(tmp_path, key, value, why):
    _imu_csv(tmp_path)
    y = tmp_path / "mav0" / "imu0" / "sensor.yaml"
    _drop_fields(y, key)
    y.write_text(y.read_text() + f"{key}: {value}\n")
    _error(tmp_path, "imu0/sensor.yaml", f"'{key}'", why)


def test_missing_camera_yaml_field(tmp_path):
    root = _sequence(tmp_path)
    y = root / "mav0" / "cam0" / "sensor.yaml"
    y.write_text("\n".join(l for l in y.read_text().splitlines() if not l.startswith("intrinsics")))
    _error(root, "cam0/sensor.yaml", "intrinsics")


def test_missing_folders(tmp_path):
    with pytest.raises(asl.SequenceError, match="no such sequence folder"):
        asl.read_sequence(tmp_path / "nope")
    with pytest.raises(asl.SequenceError, match="no 'mav0' folder"):
        asl.read_sequence(tmp_path)
    (tmp_path / "mav0").mkdir()
    _error(tmp_path, "imu0", "not found")


def test_missing_and_wrong_size_frames(tmp_path):
    root = _sequence(tmp_path)
    data = root / "mav0" / "cam0" / "data"
    files = sorted(data.iterdir())
    files[1].unlink()
    cv2.imwrite(str(files[2]), np.zeros((48, 60), np.uint8))
    cam = asl.read_sequence(root).cam
    assert cam.n_missing == 1
    assert asl.load_frame(cam, 0).shape == (48, 64)
    with pytest.raises(asl.FrameError, match=r"frame 1 .*not found"):
        asl.load_frame(cam, 1)
    with pytest.raises(asl.FrameError, match="60x48, sensor.yaml says 64x48"):
        asl.load_frame(cam, 2)
    files[0].write_bytes(b"not a png")
    with pytest.raises(asl.SequenceError, match="cannot be read"):  # FrameError is a SequenceError
        asl.load_frame(cam, 0)


def test_groundtruth_errors(tmp_path):
    root = _sequence(tmp_path)
    csv = root / "mav0" / "state_groundtruth_estimate0" / "data.csv"
    _edit_line(csv, 4, lambda s: ",".join(s.split(",")[:5] + ["nan"] + s.split(",")[6:]))
    _error(root, "state_groundtruth_estimate0/data.csv", "line 4, column 6", "q_RS_x", "not a finite")
    _sequence(tmp_path)
    _edit_line(csv, 1, lambda s: s.replace("q_RS_w", "qw"))
    _error(root, "column 5", "q_RS_w")
