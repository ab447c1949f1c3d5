"""Pinhole camera model and mounting, as an ASL/EuRoC ``sensor.yaml`` describes it.

``T_BS`` maps points from the sensor (camera) frame into the body frame: p_B = T_BS p_S.
The camera frame is the usual one: x right, y down, z along the optical axis.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

UNDISTORT_ITERATIONS = 20  # fixed-point (radial-tangential) or Newton (equidistant) steps, as in the C


@dataclass(frozen=True)
class CameraModel:
    width: int
    height: int
    fu: float
    fv: float
    cu: float
    cv: float
    T_BS: np.ndarray = field(default_factory=lambda: np.eye(4))
    distortion_model: str = "radial-tangential"
    distortion: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)
    rate_hz: float = 20.0

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fu, 0.0, self.cu], [0.0, self.fv, self.cv], [0.0, 0.0, 1.0]])

    @property
    def R_BS(self) -> np.ndarray:
        """Rotation of the camera frame into the body frame."""
        return np.asarray(self.T_BS, dtype=float)[:3, :3]

    @property
    def has_distortion(self) -> bool:
        return any(abs(c) > 0.0 for c in self.distortion)

    def normalized(self, pts) -> np.ndarray:
        """Undistorted normalized coordinates [k, 2] of pixel points [k, 2] (OpenCV's models and iterations,
        with a fixed count so the C (firmware_c/visual/hf_camera.c) repeats them)."""
        p = np.asarray(pts, dtype=float).reshape(-1, 2)
        xd, yd = (p[:, 0] - self.cu) / self.fu, (p[:, 1] - self.cv) / self.fv
        if not self.has_distortion:
            return np.stack([xd, yd], axis=1)
        k = tuple(self.distortion) + (0.0,) * 4
        if self.distortion_model == "equidistant":
            return np.array([_undistort_equidistant(a, b, k[:4]) for a, b in zip(xd, yd)]).reshape(-1, 2)
        k1, k2, p1, p2, k3 = k[:5]
        x, y = xd.copy(), yd.copy()
        for _ in range(UNDISTORT_ITERATIONS):
            r2 = x * x + y * y
            radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
            dx = 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
            dy = p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
            x, y = (xd - dx) / radial, (yd - dy) / radial
        return np.stack([x, y], axis=1)

    def pixels(self, xn) -> np.ndarray:
        """Pixel points [k, 2] of undistorted normalized coordinates [k, 2]: the forward map of normalized
        (cv2.projectPoints' radial-tangential, cv2.fisheye.distortPoints' equidistant), in numpy so the C
        (hf_camera_distort) repeats it term by term; non-finite input gives NaN, not an error."""
        p = np.asarray(xn, dtype=float).reshape(-1, 2)
        x, y = p[:, 0], p[:, 1]
        if self.has_distortion:
            x, y = _distort(x, y, self.distortion_model, tuple(self.distortion) + (0.0,) * 4)
        return np.stack([self.fu * x + self.cu, self.fv * y + self.cv], axis=1)

    @classmethod
    def from_sensor_yaml(cls, data: dict) -> "CameraModel":
        """Build from a parsed cam0/sensor.yaml; raises ValueError naming the bad field."""
        def need(key):
            if key not in data:
                raise ValueError(f"camera sensor.yaml: missing field '{key}'")
            return data[key]

        res = need("resolution")
        intr = need("intrinsics")
        if len(res) != 2 or len(intr) != 4:
            raise ValueError("camera sensor.yaml: 'resolution' needs 2 values and 'intrinsics' 4 ([fu, fv, cu, cv])")
        T = data.get("T_BS", {"data": list(np.eye(4).ravel())})
        T = np.asarray(T["data"] if isinstance(T, dict) else T, dtype=float)
        if T.size != 16:
            raise ValueError("camera sensor.yaml: 'T_BS' needs 16 values")
        T = T.reshape(4, 4)
        R = T[:3, :3]
        if not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
            raise ValueError("camera sensor.yaml: the rotation in 'T_BS' is not a proper rotation")
        dist = tuple(float(c) for c in data.get("distortion_coefficients", (0.0, 0.0, 0.0, 0.0)))
        return cls(
            width=int(res[0]), height=int(res[1]),
            fu=float(intr[0]), fv=float(intr[1]), cu=float(intr[2]), cv=float(intr[3]),
            T_BS=T, distortion_model=str(data.get("distortion_model", "radial-tangential")),
            distortion=dist, rate_hz=float(data.get("rate_hz", 20.0)),
        )

    def to_sensor_yaml(self) -> dict:
        return {
            "sensor_type": "camera",
            "comment": "written by hoverfuse",
            "T_BS": {"cols": 4, "rows": 4, "data": [float(v) for v in np.asarray(self.T_BS).ravel()]},
            "rate_hz": float(self.rate_hz),
            "resolution": [int(self.width), int(self.height)],
            "camera_model": "pinhole",
            "intrinsics": [float(self.fu), float(self.fv), float(self.cu), float(self.cv)],
            "distortion_model": self.distortion_model,
            "distortion_coefficients": [float(c) for c in self.distortion],
        }


def _distort(x: np.ndarray, y: np.ndarray, model: str, k) -> tuple[np.ndarray, np.ndarray]:
    """Distorted normalized coordinates: OpenCV's radial-tangential or Kannala-Brandt forward model."""
    if model == "equidistant":
        r = np.hypot(x, y)
        th = np.arctan(r)
        t2 = th * th
        thd = th * (1.0 + t2 * (k[0] + t2 * (k[1] + t2 * (k[2] + t2 * k[3]))))
        near = r <= 1e-8  # NaN is not near: it stays NaN in both coordinates, as in the C
        s = np.where(near, 1.0, thd / np.where(near, 1.0, r))
        return x * s, y * s
    k1, k2, p1, p2, k3 = k[:5]
    r2 = x * x + y * y
    radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    return (x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
            y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y)


def _undistort_equidistant(xd: float, yd: float, k) -> tuple[float, float]:
    """Kannala-Brandt: r_d = theta (1 + k1 theta^2 + ... + k4 theta^8); Newton for theta, then tan(theta)."""
    rd = min(math.hypot(xd, yd), math.pi / 2)
    if rd < 1e-8:
        return xd, yd
    th = rd
    for _ in range(UNDISTORT_ITERATIONS):
        t2 = th * th
        f = th * (1.0 + t2 * (k[0] + t2 * (k[1] + t2 * (k[2] + t2 * k[3])))) - rd
        df = 1.0 + t2 * (3.0 * k[0] + t2 * (5.0 * k[1] + t2 * (7.0 * k[2] + t2 * 9.0 * k[3])))
        th -= f / df
    s = math.tan(th) / rd
    return xd * s, yd * s
