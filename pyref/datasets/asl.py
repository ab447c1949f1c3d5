"""ASL/EuRoC sequence folders (``ROOT/mav0/``): read and write the IMU, the camera index and the ground truth.

Every reader raises ``SequenceError`` naming the file, line and column of the first problem, so a bad
dataset stops a run with a message a user can act on. ``read_sequence`` puts every sensor in the IMU
frame, the estimator's body frame.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import cv2
import numpy as np
import yaml

from hoverfuse.pyref.reference import quaternion as quat
from hoverfuse.pyref.vision.camera import CameraModel

__all__ = [
    "SequenceError", "FrameError", "FrameSizeError", "ImuSensor", "ImuData", "CameraData", "GroundTruth", "Sequence",
    "read_sequence", "read_imu", "read_camera", "read_groundtruth", "load_frame",
    "write_imu", "write_camera_index", "write_groundtruth", "mav0_dir", "camera_timing", "check_readout",
    "frame_interval",
]

IMU_COLUMNS = ["timestamp", "w_RS_S_x", "w_RS_S_y", "w_RS_S_z", "a_RS_S_x", "a_RS_S_y", "a_RS_S_z"]
IMU_HEADER = ("#timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y [rad s^-1],w_RS_S_z [rad s^-1],"
              "a_RS_S_x [m s^-2],a_RS_S_y [m s^-2],a_RS_S_z [m s^-2]")
CAM_COLUMNS = ["timestamp", "filename"]
CAM_HEADER = "#timestamp [ns],filename"
GT_COLUMNS = ["timestamp", "p_RS_R_x", "p_RS_R_y", "p_RS_R_z", "q_RS_w", "q_RS_x", "q_RS_y", "q_RS_z"]
GT_EXTRA = ["v_RS_R_x", "v_RS_R_y", "v_RS_R_z", "b_w_RS_S_x", "b_w_RS_S_y", "b_w_RS_S_z",
            "b_a_RS_S_x", "b_a_RS_S_y", "b_a_RS_S_z"]
GT_HEADER = ("#timestamp, p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [], q_RS_y [], q_RS_z []")
GT_HEADER_EXTRA = (", v_RS_R_x [m s^-1], v_RS_R_y [m s^-1], v_RS_R_z [m s^-1], b_w_RS_S_x [rad s^-1], "
                   "b_w_RS_S_y [rad s^-1], b_w_RS_S_z [rad s^-1], b_a_RS_S_x [m s^-2], b_a_RS_S_y [m s^-2], "
                   "b_a_RS_S_z [m s^-2]")


class SequenceError(ValueError):
    """A sequence folder is missing something or holds malformed data.

    The layout read: imu0/{data.csv, sensor.yaml}, cam0/{data.csv, sensor.yaml, data/<t_ns>.png}, and
    state_groundtruth_estimate0/data.csv or vicon0/data.csv. Timestamps are integer nanoseconds and must
    increase strictly. A NaN gyro/accel cell is not an error: the filter rejects such samples at run time.
    """


class FrameError(SequenceError):
    """One camera frame cannot be used (missing, unreadable, wrong size)."""


class FrameSizeError(FrameError):
    """A frame that is not the size cam0/sensor.yaml states: the calibration does not fit it, so a run stops
    (a missing or unreadable frame is a counted skip instead)."""


@dataclass(frozen=True)
class ImuSensor:
    """imu0/sensor.yaml; T_BS places the IMU in the dataset's body frame B. The random walks are optional
    (None when sensor.yaml does not state them: the bias filter then takes its documented defaults)."""
    rate_hz: float
    gyroscope_noise_density: float              # rad/s/√Hz
    gyroscope_random_walk: float | None         # rad/s²/√Hz
    accelerometer_noise_density: float          # m/s²/√Hz
    accelerometer_random_walk: float | None     # m/s³/√Hz
    T_BS: np.ndarray = field(default_factory=lambda: np.eye(4))


@dataclass
class ImuData:
    t_ns: np.ndarray   # int64 (N,)
    gyro: np.ndarray   # (N, 3) rad/s, IMU frame
    accel: np.ndarray  # (N, 3) m/s², IMU frame (specific force)
    sensor: ImuSensor
    n_nan: int = 0     # samples with a non-finite gyro/accel value (kept; the filter rejects them)
    first_nan_line: int | None = None  # data.csv line of the first of them
    source: Path | None = None         # the data.csv read


@dataclass
class CameraData:
    t_ns: np.ndarray    # int64 (M,)
    files: list[Path]   # absolute paths of the frames
    camera: CameraModel
    n_missing: int = 0  # index entries whose image file does not exist (load_frame raises for them)
    # sensor.yaml's timeshift_cam_imu (s, Kalibr's: t_imu = t_cam + S), None when it states none
    timeshift_cam_imu: float | None = None
    # sensor.yaml's line_delay (s per row, Kalibr's rolling-shutter key: row y is read at the stamp + y ·
    # line_delay), None when it states none: a global shutter, as 0 is
    line_delay: float | None = None

    @property
    def readout_s(self) -> float:
        """The rolling shutter's readout, first row to last (s): line_delay × rows; 0 for a global shutter."""
        return 0.0 if not self.line_delay else float(self.line_delay) * int(self.camera.height)


@dataclass
class GroundTruth:
    t_ns: np.ndarray      # int64 (N,)
    position: np.ndarray  # (N, 3) m, world
    q: np.ndarray         # (N, 4) wxyz, body-to-world
    velocity: np.ndarray | None = None    # (N, 3) m/s, world (optional EuRoC columns)
    gyro_bias: np.ndarray | None = None   # (N, 3) rad/s
    accel_bias: np.ndarray | None = None  # (N, 3) m/s²


@dataclass
class Sequence:
    root: Path  # the folder that contains mav0/
    imu: ImuData
    cam: CameraData | None
    groundtruth: GroundTruth | None


# ----------------------------------------------------------------------------------------------- paths

def mav0_dir(path) -> Path:
    """``path/mav0``, or ``path`` itself when it already is a ``mav0`` folder."""
    p = Path(path)
    return p if p.name == "mav0" else p / "mav0"


def _existing_mav0(path) -> Path:
    p = Path(path)
    if not p.is_dir():
        raise SequenceError(f"{p}: no such sequence folder")
    m = mav0_dir(p)
    if not m.is_dir():
        raise SequenceError(f"{p}: no 'mav0' folder inside (give the folder that contains mav0/, or mav0/ itself)")
    return m


def _sensor_dir(path, name: str) -> Path:
    """A sensor folder given as itself (any child of mav0/), or as ``name`` under a sequence root / mav0."""
    p = Path(path)
    d = p if p.parent.name == "mav0" and p.name != "mav0" else _existing_mav0(p) / name
    if not d.is_dir():
        raise SequenceError(f"{d}: folder not found")
    return d


def _need_file(path: Path) -> Path:
    if not path.is_file():
        raise SequenceError(f"{path}: file not found")
    return path


# ----------------------------------------------------------------------------------------------- csv

def _read_csv(path: Path, columns: list[str], exact: bool = True) -> tuple[list[str], list[tuple[int, list[str]]]]:
    """Header names (unit suffixes dropped) and (line number, cells) rows of an ASL csv.

    The first ``len(columns)`` header names must be ``columns``; with ``exact`` there may be no more.
    Every row must have as many cells as the header.
    """
    _need_file(path)
    with open(path, encoding="utf-8", newline="") as f:
        lines = f.read().splitlines()
    if not lines or not lines[0].lstrip().startswith("#"):
        raise SequenceError(f"{path}: line 1: expected a '#timestamp ...' header line")
    names = [c.strip().lstrip("#").strip().split(" [")[0].split("[")[0].strip() for c in lines[0].split(",")]
    for j, want in enumerate(columns):
        if j >= len(names):
            raise SequenceError(f"{path}: line 1: missing column {j + 1} '{want}' (header has {len(names)} columns)")
        if names[j] != want:
            raise SequenceError(f"{path}: line 1, column {j + 1}: expected '{want}', found '{names[j]}'")
    if exact and len(names) != len(columns):
        raise SequenceError(f"{path}: line 1: expected {len(columns)} columns, header has {len(names)}")
    rows = []
    for n, line in enumerate(lines[1:], start=2):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        cells = [c.strip() for c in line.split(",")]
        if len(cells) != len(names):
            raise SequenceError(f"{path}: line {n}: expected {len(names)} columns, found {len(cells)}")
        rows.append((n, cells))
    if not rows:
        raise SequenceError(f"{path}: no data rows")
    return names, rows


def _timestamps(path: Path, rows) -> np.ndarray:
    """Column 1 as int64 ns, strictly increasing."""
    t = np.empty(len(rows), dtype=np.int64)
    prev = None
    for i, (n, cells) in enumerate(rows):
        s = cells[0]
        try:
            v = int(s)
        except ValueError:
            what = "NaN" if s.lower() in ("nan", "-nan", "+nan") else f"'{s}'"
            raise SequenceError(f"{path}: line {n}, column 1: timestamp {what} is not an integer number of ns") from None
        if prev is not None and v <= prev[1]:
            kind = "duplicate timestamp" if v == prev[1] else "timestamp goes backwards"
            raise SequenceError(f"{path}: line {n}, column 1: {kind} {v} (line {prev[0]} has {prev[1]})")
        t[i] = v
        prev = (n, v)
    return t


def _floats(path: Path, rows, first: int, count: int, names: list[str], finite: bool) -> np.ndarray:
    """Columns first..first+count-1 as floats; with ``finite`` a NaN/inf cell is an error."""
    out = np.empty((len(rows), count))
    for i, (n, cells) in enumerate(rows):
        for j in range(count):
            s = cells[first + j]
            try:
                v = float(s)
            except ValueError:
                raise SequenceError(f"{path}: line {n}, column {first + j + 1} ({names[first + j]}): "
                                    f"'{s}' is not a number") from None
            if finite and not math.isfinite(v):
                raise SequenceError(f"{path}: line {n}, column {first + j + 1} ({names[first + j]}): "
                                    f"'{s}' is not a finite number")
            out[i, j] = v
    return out


def _fmt(v: float) -> str:
    return repr(float(v))  # shortest string that parses back to the same double


def _write_csv(path: Path, header: str, t_ns, columns: list[np.ndarray]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    t = np.asarray(t_ns, dtype=np.int64)
    data = np.column_stack([np.asarray(c, dtype=float) for c in columns]) if columns else np.empty((len(t), 0))
    if len(data) != len(t):
        raise ValueError(f"{path}: {len(t)} timestamps but {len(data)} data rows")
    body = "".join(str(int(ti)) + "," + ",".join(map(_fmt, row)) + "\n" for ti, row in zip(t.tolist(), data.tolist()))
    path.write_text(header + "\n" + body, encoding="utf-8", newline="")


# ----------------------------------------------------------------------------------------------- yaml

def _read_yaml(path: Path) -> dict:
    """sensor.yaml as a dict; OpenCV-style '%YAML:1.0' directive lines (rejected by pyyaml) are dropped."""
    _need_file(path)
    text = "\n".join(l for l in path.read_text(encoding="utf-8").splitlines() if not l.lstrip().startswith("%"))
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise SequenceError(f"{path}: not valid YAML: {exc}") from None
    if not isinstance(data, dict):
        raise SequenceError(f"{path}: expected a YAML mapping")
    return data


def _field(path: Path, data: dict, key: str) -> float:
    if key not in data:
        raise SequenceError(f"{path}: missing field '{key}'")
    try:
        return float(data[key])  # float() also takes '1e-04', which pyyaml leaves as a string
    except (TypeError, ValueError):
        raise SequenceError(f"{path}: field '{key}' = {data[key]!r} is not a number") from None


def _noise(path: Path, data: dict, key: str, required: bool = True) -> float | None:
    """A noise figure: a finite number ≥ 0 (0: not known, as an absent optional one, None)."""
    if key not in data and not required:
        return None
    v = _field(path, data, key)
    if not (math.isfinite(v) and v >= 0):
        raise SequenceError(f"{path}: field '{key}' = {data[key]!r} must be a finite number >= 0")
    return v


def _T_BS(path: Path, data: dict, required: bool) -> np.ndarray:
    if "T_BS" not in data:
        if required:
            raise SequenceError(f"{path}: missing field 'T_BS'")
        return np.eye(4)
    T = data["T_BS"]
    try:
        T = np.asarray(T["data"] if isinstance(T, dict) else T, dtype=float)
    except (KeyError, TypeError, ValueError):
        raise SequenceError(f"{path}: 'T_BS' needs 'data' with 16 numbers") from None
    if T.size != 16:
        raise SequenceError(f"{path}: 'T_BS' needs 16 numbers, found {T.size}")
    T = T.reshape(4, 4)
    R = T[:3, :3]
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
        raise SequenceError(f"{path}: the rotation in 'T_BS' is not a proper rotation")
    return T


def _write_yaml(path: Path, data: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump(data, sort_keys=False, default_flow_style=None), encoding="utf-8")


def _T_yaml(T) -> dict:
    return {"cols": 4, "rows": 4, "data": [float(v) for v in np.asarray(T, dtype=float).ravel()]}


# ----------------------------------------------------------------------------------------------- readers

def read_imu(path) -> ImuData:
    """``mav0/imu0`` (from the sequence root, mav0/ or imu0/ itself); data stay in the IMU frame."""
    d = _sensor_dir(path, "imu0")
    y = d / "sensor.yaml"
    data = _read_yaml(y)
    sensor = ImuSensor(
        rate_hz=_field(y, data, "rate_hz"),
        gyroscope_noise_density=_noise(y, data, "gyroscope_noise_density"),
        gyroscope_random_walk=_noise(y, data, "gyroscope_random_walk", required=False),  # the filter's default
        accelerometer_noise_density=_noise(y, data, "accelerometer_noise_density"),
        accelerometer_random_walk=_noise(y, data, "accelerometer_random_walk", required=False),
        T_BS=_T_BS(y, data, required=False),
    )
    csv = d / "data.csv"
    names, rows = _read_csv(csv, IMU_COLUMNS)
    t = _timestamps(csv, rows)
    v = _floats(csv, rows, 1, 6, names, finite=False)
    bad = np.flatnonzero(~np.isfinite(v).all(axis=1))
    return ImuData(t_ns=t, gyro=v[:, :3].copy(), accel=v[:, 3:].copy(), sensor=sensor, n_nan=len(bad),
                   first_nan_line=rows[bad[0]][0] if len(bad) else None, source=csv)


def read_camera(path, name: str = "cam0") -> CameraData:
    """``mav0/cam0`` index and model; ``T_BS`` as the sensor.yaml gives it (relative to the dataset's B)."""
    d = _sensor_dir(path, name)
    y = d / "sensor.yaml"
    data = _read_yaml(y)
    try:
        camera = CameraModel.from_sensor_yaml(data)
    except SequenceError:
        raise
    except (ValueError, TypeError, KeyError) as exc:
        raise SequenceError(f"{y}: {exc}") from None
    csv = d / "data.csv"
    names, rows = _read_csv(csv, CAM_COLUMNS)
    t = _timestamps(csv, rows)
    base = (d / "data").resolve()
    files = []
    for n, cells in rows:
        if not cells[1]:
            raise SequenceError(f"{csv}: line {n}, column 2: empty filename")
        files.append(base / cells[1])
    n_missing = sum(not f.is_file() for f in files)
    timing = camera_timing(y, data, camera.height, frame_interval(t, camera.rate_hz))
    return CameraData(t_ns=t, files=files, camera=camera, n_missing=n_missing, **timing)


def camera_timing(path, data: dict, rows: int, frame_interval_s: float) -> dict:
    """A cam0 sensor.yaml's timing fields, checked: ``timeshift_cam_imu`` (Kalibr's camchain key, t_imu =
    t_cam + S, in s; any finite number) and ``line_delay`` (Kalibr's rolling-shutter key, s per row; finite,
    ≥ 0, and its readout line_delay × rows shorter than the frame interval). Each is None when absent."""
    path = Path(path)
    out = {"timeshift_cam_imu": None, "line_delay": None}
    if "timeshift_cam_imu" in data:
        v = _field(path, data, "timeshift_cam_imu")
        if not math.isfinite(v):
            raise SequenceError(f"{path}: field 'timeshift_cam_imu' = {data['timeshift_cam_imu']!r} is not finite")
        out["timeshift_cam_imu"] = v
    if "line_delay" in data:
        v = _field(path, data, "line_delay")
        try:
            check_readout(v * rows, frame_interval_s)
        except ValueError as exc:
            raise SequenceError(f"{path}: field 'line_delay' = {data['line_delay']!r} s per row: {exc}") from None
        out["line_delay"] = v
    return out


def check_readout(readout_s: float, frame_interval_s: float) -> float:
    """A rolling shutter's readout (s), returned when finite, ≥ 0 and shorter than the frame interval (a
    sensor reads one frame's rows before the next frame starts); ValueError saying which it is not."""
    if not math.isfinite(readout_s):
        raise ValueError(f"the readout {readout_s} s is not finite")
    if readout_s < 0:
        raise ValueError(f"the readout {readout_s} s is negative")
    if readout_s >= frame_interval_s:
        raise ValueError(f"the readout {readout_s * 1e3:.6g} ms is not shorter than the frame interval "
                         f"{frame_interval_s * 1e3:.6g} ms")
    return float(readout_s)


def frame_interval(t_ns: np.ndarray, rate_hz: float) -> float:
    """The frames' interval (s): the median of their stamps' steps, or 1 / rate_hz with fewer than 2 frames."""
    if t_ns is not None and len(t_ns) >= 2:
        return float(np.median(np.diff(np.asarray(t_ns, dtype=np.int64)))) * 1e-9
    return 1.0 / float(rate_hz)


def read_groundtruth(path) -> GroundTruth:
    """Ground-truth poses of the dataset's body frame B.

    From ``state_groundtruth_estimate0/data.csv`` (first 8 columns required; the EuRoC velocity and bias
    columns are read when present) or else ``vicon0/data.csv``. A ``sensor.yaml`` next to the csv whose
    ``T_BS`` is not identity means the poses are of that sensor S; they are converted to B:
    T_WB = T_WS · T_BS⁻¹.
    """
    m = _existing_mav0(path)
    for sub in ("state_groundtruth_estimate0", "vicon0"):
        if (m / sub / "data.csv").exists():
            d = m / sub
            break
    else:
        raise SequenceError(f"{m}: no ground truth (state_groundtruth_estimate0/data.csv or vicon0/data.csv)")
    csv = d / "data.csv"
    names, rows = _read_csv(csv, GT_COLUMNS, exact=False)
    t = _timestamps(csv, rows)
    v = _floats(csv, rows, 1, 7, names, finite=True)
    p, q = v[:, :3], v[:, 3:7]
    if np.any(np.abs(np.linalg.norm(q, axis=1) - 1.0) > 1e-3):
        i = int(np.argmax(np.abs(np.linalg.norm(q, axis=1) - 1.0)))
        raise SequenceError(f"{csv}: line {rows[i][0]}: quaternion norm {np.linalg.norm(q[i]):.6g} is not 1")
    extra = {}
    if names[8:17] == GT_EXTRA:
        e = _floats(csv, rows, 8, 9, names, finite=True)
        extra = dict(velocity=e[:, :3].copy(), gyro_bias=e[:, 3:6].copy(), accel_bias=e[:, 6:9].copy())
    gt = GroundTruth(t_ns=t, position=p.copy(), q=q.copy(), **extra)
    if (d / "sensor.yaml").exists():
        T_BS = _T_BS(d / "sensor.yaml", _read_yaml(d / "sensor.yaml"), required=False)
        if not np.allclose(T_BS, np.eye(4), atol=0.0):
            gt = _reexpress_gt(gt, np.linalg.inv(T_BS))
    return gt


def _reexpress_gt(gt: GroundTruth, T_SX: np.ndarray) -> GroundTruth:
    """Poses of frame X from poses of S, given T_SX (X in S): T_WX = T_WS · T_SX.

    Velocities and biases are dropped: they would need the angular rate to transform correctly.
    """
    q_SX = quat.from_rotation_matrix(T_SX[:3, :3])
    R_WS = quat.to_rotation_matrix(gt.q)
    return GroundTruth(t_ns=gt.t_ns, position=gt.position + R_WS @ T_SX[:3, 3], q=quat.multiply(gt.q, q_SX))


def read_sequence(path, groundtruth: bool = True) -> Sequence:
    """The whole sequence at ``path`` (the folder that contains mav0/, or mav0/ itself).

    ``groundtruth=False`` leaves the ground truth unread (None), for a caller that uses none.

    The estimator's body frame is the IMU frame. When ``imu0/sensor.yaml`` has a non-identity ``T_BS``,
    the camera's ``T_BS`` is re-expressed relative to the IMU (T_imu⁻¹ · T_cam) and the ground-truth
    poses are those of the IMU (T_WB · T_imu; velocity/bias columns then dropped). Gyro and accel data
    are always left in the IMU frame. ``cam`` / ``groundtruth`` are None when the folders are absent.
    """
    m = _existing_mav0(path)
    imu = read_imu(m / "imu0")
    cam = read_camera(m / "cam0") if (m / "cam0").exists() else None
    has_gt = (m / "state_groundtruth_estimate0" / "data.csv").exists() or (m / "vicon0" / "data.csv").exists()
    gt = read_groundtruth(m) if has_gt and groundtruth else None
    T_imu = imu.sensor.T_BS
    if not np.allclose(T_imu, np.eye(4), atol=0.0):
        T_inv = np.linalg.inv(T_imu)
        if cam is not None:
            cam.camera = replace(cam.camera, T_BS=T_inv @ cam.camera.T_BS)
        if gt is not None:
            gt = _reexpress_gt(gt, T_imu)
    return Sequence(root=m.parent.resolve(), imu=imu, cam=cam, groundtruth=gt)


def load_frame(cam: CameraData, i: int) -> np.ndarray:
    """Frame ``i`` as a uint8 grey image; FrameError if missing, unreadable or not the sensor.yaml size."""
    f = cam.files[i]
    if not f.is_file():
        raise FrameError(f"{f}: frame {i} (t = {int(cam.t_ns[i])} ns) not found")
    img = cv2.imread(str(f), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise FrameError(f"{f}: frame {i} cannot be read as an image")
    if img.ndim == 3:
        img = cv2.cvtColor(img, cv2.COLOR_BGRA2GRAY if img.shape[2] == 4 else cv2.COLOR_BGR2GRAY)
    if img.dtype != np.uint8:
        raise FrameError(f"{f}: frame {i} is {img.dtype}, expected 8-bit grey")
    h, w = img.shape
    if (w, h) != (cam.camera.width, cam.camera.height):
        raise FrameSizeError(f"{f}: frame {i} is {w}x{h}, sensor.yaml says {cam.camera.width}x{cam.camera.height}")
    return img


# ----------------------------------------------------------------------------------------------- writers

def write_imu(seq_root, imu: ImuData) -> Path:
    """``mav0/imu0/{data.csv, sensor.yaml}``; returns the imu0 folder."""
    d = mav0_dir(seq_root) / "imu0"
    _write_csv(d / "data.csv", IMU_HEADER, imu.t_ns, [imu.gyro, imu.accel])
    s = imu.sensor
    values = {"gyroscope_noise_density": s.gyroscope_noise_density, "gyroscope_random_walk": s.gyroscope_random_walk,
              "accelerometer_noise_density": s.accelerometer_noise_density,
              "accelerometer_random_walk": s.accelerometer_random_walk}
    _write_yaml(d / "sensor.yaml", {
        "sensor_type": "imu", "comment": "written by hoverfuse", "T_BS": _T_yaml(s.T_BS), "rate_hz": float(s.rate_hz),
        **{k: float(v) for k, v in values.items() if v is not None},  # an unknown random walk stays absent
    })
    return d


def write_camera_index(seq_root, t_ns, filenames, camera: CameraModel, timing: dict | None = None) -> Path:
    """``mav0/cam0/{data.csv, sensor.yaml}`` and an empty ``data/`` folder for the images; returns cam0.

    ``timing``: sensor.yaml's timing fields (``timeshift_cam_imu``, ``line_delay``: :func:`camera_timing`),
    written after the camera's when not None."""
    d = mav0_dir(seq_root) / "cam0"
    names = [str(n) for n in filenames]
    t = [int(v) for v in np.asarray(t_ns, dtype=np.int64)]
    if len(names) != len(t):
        raise ValueError(f"{len(t)} timestamps but {len(names)} filenames")
    if any("," in n or "\n" in n for n in names):
        raise ValueError("camera filenames must not contain ',' or newlines")
    (d / "data").mkdir(parents=True, exist_ok=True)
    (d / "data.csv").write_text(CAM_HEADER + "\n" + "".join(f"{a},{b}\n" for a, b in zip(t, names)),
                                encoding="utf-8", newline="")
    fields = {k: float(v) for k, v in (timing or {}).items() if v is not None}
    _write_yaml(d / "sensor.yaml", {**camera.to_sensor_yaml(), **fields})
    return d


def write_groundtruth(seq_root, gt: GroundTruth) -> Path:
    """``mav0/state_groundtruth_estimate0/{data.csv, sensor.yaml}`` (8 columns, or the EuRoC 17 when
    velocity and biases are all given); returns the folder."""
    d = mav0_dir(seq_root) / "state_groundtruth_estimate0"
    cols = [gt.position, gt.q]
    header = GT_HEADER
    if gt.velocity is not None and gt.gyro_bias is not None and gt.accel_bias is not None:
        cols += [gt.velocity, gt.gyro_bias, gt.accel_bias]
        header += GT_HEADER_EXTRA
    _write_csv(d / "data.csv", header, gt.t_ns, cols)
    _write_yaml(d / "sensor.yaml", {"sensor_type": "visual-inertial", "comment": "written by hoverfuse",
                                    "T_BS": _T_yaml(np.eye(4))})
    return d
