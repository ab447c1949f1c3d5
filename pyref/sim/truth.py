"""The simulator's truth beside the ASL folder: OUT/truth/imu_biases.csv, the true sensor biases at every
IMU sample, so tests and ``hoverfuse evaluate`` can score a filter's bias estimates; and, when simulated
with one, OUT/truth/cam_time_offset.yaml, the true camera–IMU time offset (``timeshift_cam_imu: S`` in s,
t_imu = t_cam + S), for scoring ``hoverfuse calibrate-time``.

Format (CSV, one header line, one row per IMU timestamp of mav0/imu0/data.csv):
    #timestamp [ns],bg_x [rad s^-1],bg_y [rad s^-1],bg_z [rad s^-1],ba_x [m s^-2],ba_y [m s^-2],ba_z [m s^-2]
The biases are body-frame (IMU-frame) additive offsets: gyro = ω + b_g + noise, accel = f + b_a + noise.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

FOLDER = "truth"
BIASES = "imu_biases.csv"
TIME_OFFSET = "cam_time_offset.yaml"
HEADER = ("#timestamp [ns],bg_x [rad s^-1],bg_y [rad s^-1],bg_z [rad s^-1],"
          "ba_x [m s^-2],ba_y [m s^-2],ba_z [m s^-2]")


@dataclass(frozen=True)
class Biases:
    t_ns: np.ndarray   # (N,) int64
    gyro: np.ndarray   # (N, 3) rad/s
    accel: np.ndarray  # (N, 3) m/s²


def write_biases(seq_dir, t_ns, gyro_bias, accel_bias) -> Path:
    folder = Path(seq_dir) / FOLDER
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / BIASES
    with path.open("w", encoding="utf-8") as f:
        f.write(HEADER + "\n")
        for t, bg, ba in zip(np.asarray(t_ns, dtype=np.int64), gyro_bias, accel_bias):
            f.write(f"{int(t)}," + ",".join(repr(float(v)) for v in (*bg, *ba)) + "\n")
    return path


def read_biases(seq_dir) -> Biases | None:
    """The sequence's true biases, or None when it has no truth/ (real data)."""
    path = Path(seq_dir) / FOLDER / BIASES
    if not path.exists():
        return None
    lines = path.read_text(encoding="utf-8").splitlines()
    if not lines or lines[0] != HEADER:
        raise ValueError(f"{path}: line 1: expected the header {HEADER!r}")
    rows = [line.split(",") for line in lines[1:] if line.strip()]
    for n, r in enumerate(rows, start=2):
        if len(r) != 7:
            raise ValueError(f"{path}: line {n}: expected 7 columns, got {len(r)}")
    t = np.array([int(r[0]) for r in rows], dtype=np.int64)
    v = np.array([[float(x) for x in r[1:]] for r in rows], dtype=float).reshape(-1, 6)
    return Biases(t_ns=t, gyro=v[:, 0:3], accel=v[:, 3:6])


def offset_ns(offset_s: float) -> int:
    """A time offset in s as whole ns (the stamps' unit); a non-finite one is an error."""
    if not np.isfinite(offset_s):
        raise ValueError(f"the camera time offset must be a finite number of seconds (got {offset_s})")
    return int(round(float(offset_s) * 1e9))


def write_time_offset(seq_dir, offset_s: float) -> Path:
    folder = Path(seq_dir) / FOLDER
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / TIME_OFFSET
    path.write_text("# the simulated camera-IMU time offset (s), Kalibr's convention t_imu = t_cam + S\n"
                    f"timeshift_cam_imu: {float(offset_s)!r}\n", encoding="utf-8")
    return path


def read_time_offset(seq_dir) -> float | None:
    """The sequence's true camera-IMU time offset (s), or None when it has none (real data, or 0)."""
    path = Path(seq_dir) / FOLDER / TIME_OFFSET
    if not path.exists():
        return None
    for line in path.read_text(encoding="utf-8").splitlines():
        if line.startswith("timeshift_cam_imu:"):
            return float(line.split(":", 1)[1])
    raise ValueError(f"{path}: no 'timeshift_cam_imu:' line")
