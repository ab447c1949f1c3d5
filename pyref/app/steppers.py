"""The reference stepper: a filter's calls by its own methods, and the per-sample record of what they did.

:class:`CallStepper` works for any filter with the reference's interface (pyref's ``Ekf``, the C binding's
``CEkf``, ``estimators.BiasFilter`` on either backend); the columns it records are outputs.py's. The fast
paths in ``c_steppers.py`` make the same C calls on the same values and must give its record, byte for
byte (tests/app/test_app_fast_paths.py).
"""
from __future__ import annotations

import math

import numpy as np

from hoverfuse.pyref.app import outputs
from hoverfuse.pyref.reference.ekf import Ekf, Status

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
        self.extra = np.full((n, len(outputs.EXTRA_COLUMNS)), np.nan)  # biases, σ, rest, ρ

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
        self.extra[k] = outputs.extra_columns(self.f)

    def yaw(self) -> float:
        return float(self.f.euler[2])

    def quaternion(self) -> np.ndarray:
        return self.f.q

    def columns(self) -> dict[str, np.ndarray]:
        return dict(q=self.q, euler=self.euler, P_diag=self.P_diag, innov_a=self.innov_a, innov_h=self.innov_h,
                    extra=self.extra)
