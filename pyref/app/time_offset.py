"""The camera–IMU time offset that a run applies.

Convention (Kalibr's ``timeshift_cam_imu``): ``t_imu = t_cam + S``. A frame stamped ``t_cam`` by the camera
was taken at ``t_cam + S`` on the IMU's clock, so a run places it there (:func:`frame_times`): the frame ->
IMU-sample association, the visual_yaw.csv times and so the evaluation of the visual yaw against the ground
truth (whose clock is the IMU's) all use the shifted time. S comes from ``hoverfuse run --cam-time-offset S``,
else from the cam0 sensor.yaml's ``timeshift_cam_imu``, else 0 (:func:`resolve`).
"""
from __future__ import annotations

import math

import numpy as np

from hoverfuse.pyref.datasets import asl


def to_ns(offset_s: float) -> int:
    """The offset in whole nanoseconds (the timestamps' unit)."""
    return int(round(float(offset_s) * 1e9))


def frame_times(t_cam_ns: np.ndarray, offset_s: float) -> np.ndarray:
    """Frame stamps on the IMU's clock: t_imu = t_cam + S (int64 ns)."""
    return np.asarray(t_cam_ns, dtype=np.int64) + np.int64(to_ns(offset_s))


def resolve(cam: asl.CameraData | None, override: float | None) -> tuple[float, str]:
    """(S in s, where it came from): ``override`` (--cam-time-offset), else the cam0 sensor.yaml's
    timeshift_cam_imu, else 0."""
    if override is not None:
        if not math.isfinite(override):
            raise ValueError("--cam-time-offset must be a finite number of seconds")
        return float(override), "--cam-time-offset"
    if cam is not None and cam.timeshift_cam_imu is not None:
        return float(cam.timeshift_cam_imu), "cam0/sensor.yaml timeshift_cam_imu"
    return 0.0, "none (0)"
