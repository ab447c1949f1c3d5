"""One filter of a run: its time, the split and bridged predictions, the statuses and the rejections.

A :class:`Track` owns the filter's time (``t_state``), the split and bridged predictions, the statuses
and the rejection counts. The calls themselves, and the per-sample record, go through a stepper:
``steppers.CallStepper`` (the filter's own methods, any filter) or, for the C filters, the by-address fast
paths of ``c_steppers.py``, whose outputs are identical to CallStepper's, sample for sample
(tests/app/test_app_fast_paths.py).

Why not ``hf_ekf_run_batch`` between frames: it returns q, P and a sample's first non-OK status, but not the
accelerometer innovation and NIS nor the Euler angles of each sample, which estimates.csv records, and its
fixed Δt per sample cannot express the pipeline's bridging of IMU gaps and re-tried intervals after a
rejected prediction.
"""
from __future__ import annotations

import math

import numpy as np

from hoverfuse.pyref.app import estimators
from hoverfuse.pyref.app.steppers import CallStepper
from hoverfuse.pyref.reference.ekf import Status

NOT_ATTEMPTED = -1


def make_stepper(f, gyro: np.ndarray, acc: np.ndarray) -> CallStepper:
    """The fast stepper for exactly the C bindings whose structs and calls it knows (CEkf, and BiasFilter
    on CBias), the method calls for any other filter (pyref's, or a future C filter with its own binding)."""
    from hoverfuse.firmware_c.bias_binding import CBias
    from hoverfuse.firmware_c.binding import CEkf
    from hoverfuse.pyref.app import c_steppers

    if type(f) is CEkf:
        return c_steppers.CStepper(f, gyro, acc)
    if type(f) is estimators.BiasFilter and type(f.impl) is CBias:
        return c_steppers.CBiasStepper(f, gyro, acc)
    return CallStepper(f, gyro, acc)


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
