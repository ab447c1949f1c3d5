"""One filter of a run and the per-sample record of what happened to it.

A :class:`Track` owns the filter's time (``t_state``), the split and bridged predictions, the statuses
and the rejection counts. The calls themselves go through a stepper:

- :class:`CallStepper` calls the filter's own methods; it works for any filter with the reference's
  interface (pyref's ``Ekf``, the C binding's ``CEkf``).
- :class:`CStepper` makes the same C calls in the same order on the same values, through prototypes that
  take raw addresses into arrays allocated once, so a sample costs a handful of ctypes calls and no Python
  arrays. The library is loaded as a ``PyDLL``: these calls take microseconds, and releasing the GIL for
  each (as ``CDLL`` does) would hand it to the frame-decoding threads, and the main thread would then wait
  for it back, up to a switch interval (5 ms) per call. Its output is identical to CallStepper's on the C
  filter, sample for sample (tests/test_run_speed.py).

Why not ``hf_run_batch`` between frames: it returns q, P and a sample's first non-OK status, but not the
accelerometer innovation and NIS nor the Euler angles of each sample, which estimates.csv records, and its
fixed Δt per sample cannot express the pipeline's bridging of IMU gaps and re-tried intervals after a
rejected prediction.
"""
from __future__ import annotations

import ctypes
import math

import numpy as np

from hoverfuse.pyref.app import bias_model
from hoverfuse.pyref.reference.ekf import Ekf, Status

NOT_ATTEMPTED = -1
INNOVATION_KEPT = (Status.OK, Status.REJECTED_GATE)  # a gated update still computed its innovation


def _innovation(f, kind: str):
    """(y, nis) of the filter's last update of that kind, for either filter."""
    if isinstance(f, Ekf):
        y = getattr(f, f"last_{kind}_innovation")
        return (None, math.nan) if y is None else (y, getattr(f, f"last_{kind}_nis"))
    y, _, nis = getattr(f, f"{kind}_innovation")
    return y, nis


class CallStepper:
    """The filter's calls by its own methods, and the per-sample record (float64 arrays)."""

    def __init__(self, f, gyro: np.ndarray, acc: np.ndarray):
        n = len(gyro)
        self.f, self.gyro, self.acc = f, gyro, acc
        self.q = np.full((n, 4), np.nan)
        self.euler = np.full((n, 3), np.nan)
        self.P_diag = np.full((n, 4), np.nan)
        self.innov_a = np.full((n, 4), np.nan)  # y (3), nis
        self.innov_h = np.full((n, 3), np.nan)  # y (2), nis
        self.extra = np.full((n, len(bias_model.EXTRA_COLUMNS)), np.nan)  # biases, σ, rest (issue 11)

    def init(self, k: int, yaw: float) -> int:
        return int(self.f.init(self.acc[k], yaw))

    def predict(self, k: int, dt: float) -> int:
        return int(self.f.predict(self.gyro[k], dt))

    def update_accel(self, k: int) -> int:
        status = int(self.f.update_accel(self.acc[k]))
        if status in INNOVATION_KEPT:
            y, nis = _innovation(self.f, "accel")
            if y is not None:
                self.innov_a[k] = [*y, nis]
        return status

    def update_heading(self, k: int, yaw: float, sigma: float | None) -> int:
        status = int(self.f.update_heading(yaw, sigma))
        if status in INNOVATION_KEPT:
            y, nis = _innovation(self.f, "heading")
            if y is not None:
                self.innov_h[k] = [*y, nis]
        return status

    def record(self, k: int) -> None:
        self.q[k] = self.f.q
        self.euler[k] = self.f.euler
        self.P_diag[k] = np.diag(self.f.P)
        self.extra[k] = bias_model.extra_columns(self.f)

    def yaw(self) -> float:
        return float(self.f.euler[2])

    def quaternion(self) -> np.ndarray:
        return self.f.q

    def columns(self) -> dict[str, np.ndarray]:
        return dict(q=self.q, euler=self.euler, P_diag=self.P_diag, innov_a=self.innov_a, innov_h=self.innov_h,
                    extra=self.extra)


class CStepper(CallStepper):
    """CallStepper's per-sample calls on a ``CEkf``, by address into preallocated arrays of its precision."""

    def __init__(self, f, gyro: np.ndarray, acc: np.ndarray):
        super().__init__(f, gyro, acc)
        n = len(gyro)
        real, dtype = f.c.real, f.c.dtype
        # the same float rounding as CEkf's per-call conversion of each sample
        self._gyro = np.ascontiguousarray(gyro, dtype)
        self._acc = np.ascontiguousarray(acc, dtype)
        self._q = np.full((n, 4), np.nan, dtype)
        self._euler = np.full((n, 3), np.nan, dtype)
        self._P = np.full((n, 16), np.nan, dtype)
        self._Sigma = np.full((n, 9), np.nan, dtype)
        self._innov = np.full((n, 4), np.nan, dtype)
        self._size = np.dtype(dtype).itemsize
        self._scratch = np.zeros(8, dtype)  # q or Euler angles, heading innovation (y, nis)
        lib = ctypes.PyDLL(str(f.c.path))  # the same loaded library; our own prototypes, GIL kept
        vp = ctypes.c_void_p
        self._calls = {}
        for name, restype, args in (("hf_predict", ctypes.c_int, (vp, vp, real)),
                                    ("hf_update_accel", ctypes.c_int, (vp, vp)),
                                    ("hf_update_heading", ctypes.c_int, (vp, real)),
                                    ("hf_update_heading_sigma", ctypes.c_int, (vp, real, real)),
                                    ("hf_get_quaternion", None, (vp, vp)), ("hf_get_euler", None, (vp, vp)),
                                    ("hf_get_covariance", ctypes.c_int, (vp, vp)),
                                    ("hf_get_error_covariance", ctypes.c_int, (vp, vp)),
                                    ("hf_get_accel_innovation", None, (vp, vp, vp, vp)),
                                    ("hf_get_heading_innovation", None, (vp, vp, vp, vp))):
            fn = getattr(lib, name)
            fn.restype, fn.argtypes = restype, list(args)
            self._calls[name] = fn
        self._ekf = ctypes.addressof(f._ekf)
        # array addresses once: numpy's .ctypes attribute costs a microsecond per use
        self._base = {id(a): a.ctypes.data for a in (self._gyro, self._acc, self._q, self._euler, self._P,
                                                     self._Sigma, self._innov)}

    def _row(self, a: np.ndarray, k: int) -> int:
        return self._base[id(a)] + k * a.strides[0]

    def predict(self, k: int, dt: float) -> int:
        return self._calls["hf_predict"](self._ekf, self._row(self._gyro, k), dt)

    def update_accel(self, k: int) -> int:
        status = self._calls["hf_update_accel"](self._ekf, self._row(self._acc, k))
        if status in INNOVATION_KEPT:
            row = self._row(self._innov, k)
            self._calls["hf_get_accel_innovation"](self._ekf, row, None, row + 3 * self._size)
        return status

    def update_heading(self, k: int, yaw: float, sigma: float | None) -> int:
        if sigma is None:
            status = self._calls["hf_update_heading"](self._ekf, yaw)
        else:
            status = self._calls["hf_update_heading_sigma"](self._ekf, yaw, sigma)
        if status in INNOVATION_KEPT:
            base = self._scratch.ctypes.data
            self._calls["hf_get_heading_innovation"](self._ekf, base, None, base + 2 * self._size)
            self.innov_h[k] = self._scratch[:3]
        return status

    def yaw(self) -> float:
        self._calls["hf_get_euler"](self._ekf, self._scratch.ctypes.data)
        return float(self._scratch[2])

    def quaternion(self) -> np.ndarray:
        self._calls["hf_get_quaternion"](self._ekf, self._scratch.ctypes.data)
        return self._scratch[:4].astype(np.float64)

    def record(self, k: int) -> None:
        self._calls["hf_get_quaternion"](self._ekf, self._row(self._q, k))
        self._calls["hf_get_euler"](self._ekf, self._row(self._euler, k))
        self._calls["hf_get_covariance"](self._ekf, self._row(self._P, k))
        self._calls["hf_get_error_covariance"](self._ekf, self._row(self._Sigma, k))

    def columns(self) -> dict[str, np.ndarray]:
        P = self._P.astype(np.float64).reshape(-1, 4, 4)
        return dict(q=self._q.astype(np.float64), euler=self._euler.astype(np.float64),
                    P_diag=np.diagonal(P, axis1=1, axis2=2).copy(), innov_a=self._innov.astype(np.float64),
                    innov_h=self.innov_h, extra=self._paper_extra())

    def _paper_extra(self) -> np.ndarray:
        """bias_model.extra_columns of the 4-state filter for every sample: no biases, σ = 2 √Σ_ii, no rest."""
        extra = np.full((len(self._Sigma), len(bias_model.EXTRA_COLUMNS)), np.nan)
        extra[:, 6:9] = 2.0 * np.sqrt(self._Sigma.astype(np.float64)[:, [0, 4, 8]])
        extra[:, 9] = np.where(np.isnan(self._Sigma[:, 0]), np.nan, 0.0)
        return extra


def make_stepper(f, gyro: np.ndarray, acc: np.ndarray) -> CallStepper:
    """The fast stepper for exactly the C binding's CEkf (whose struct and calls it knows), the method
    calls for any other filter (pyref's Ekf, or a future C filter with its own binding)."""
    from hoverfuse.firmware_c.binding import CEkf

    return CStepper(f, gyro, acc) if type(f) is CEkf else CallStepper(f, gyro, acc)


class Track:
    """One filter through a run: its time, the split and bridged predictions, statuses and rejections."""

    def __init__(self, f, gyro: np.ndarray, acc: np.ndarray, dt_max: float):
        self.f = f
        self.steps = make_stepper(f, gyro, acc)
        self.dt_max = dt_max
        self.t_state = None  # the time the filter's state is at; None until initialized
        self.status = np.full((len(gyro), 3), NOT_ATTEMPTED, dtype=np.int64)  # predict, accel, heading
        self.rejections = {"predict": {}, "accel": {}, "heading": {}}

    @property
    def initialized(self) -> bool:
        return self.t_state is not None

    def count(self, kind: str, status: int) -> None:
        if status != Status.OK:
            name = Status(status).name
            self.rejections[kind][name] = self.rejections[kind].get(name, 0) + 1

    def first_failure(self, k: int, col: int, value: int) -> None:
        """Record a call's status, keeping an earlier failure of the same sample if there was one."""
        if self.status[k, col] in (NOT_ATTEMPTED, Status.OK):
            self.status[k, col] = value

    def try_init(self, k: int, t_ns: int, yaw: float) -> None:
        status = self.steps.init(k, yaw)
        self.status[k, 1] = status
        if status == Status.OK:
            self.t_state = t_ns

    def predict_to(self, k: int, t_ns: int) -> int:
        """Propagate to t_ns with sample k's rate; returns the (last) predict status."""
        dt = (t_ns - self.t_state) * 1e-9
        if dt <= 0:
            return Status.OK
        status = Status.OK
        if dt > self.dt_max:  # a gap in the IMU stream: bridge it with the new rate held constant
            steps = math.ceil(dt / self.dt_max)
            for _ in range(steps):
                status = self.steps.predict(k, dt / steps)
                if status != Status.OK:
                    break
        else:
            status = self.steps.predict(k, dt)
        if status == Status.OK:
            self.t_state = t_ns
        return int(status)

    def imu_step(self, k: int, t_ns: int) -> None:
        """Sample k's prediction to its time and its accelerometer update."""
        status = self.predict_to(k, t_ns)
        self.first_failure(k, 0, status)
        self.count("predict", status)
        status = int(self.steps.update_accel(k))
        self.status[k, 1] = status
        self.count("accel", status)

    def heading(self, k: int, yaw: float, sigma: float | None) -> int:
        status = int(self.steps.update_heading(k, yaw, sigma))
        self.status[k, 2] = status
        self.count("heading", status)
        return status
