"""Delayed headings, the reference of firmware_c/common/hf_heading_delay.c (written apart from it, in numpy).

A heading captured ``age`` predictions ago is moved to the filter's present by the yaw increments that the
predictions alone made since (each the filter's yaw after a prediction minus its yaw before it, wrapped), and
its variance grows by the gyro noise over their time:

    yaw_now = wrap(yaw + sum of the last ``age`` increments),  sigma_now² = sigma² + n_g² · (sum of their dt)

Updates between capture and now are never pushed, so they do not enter. The derivation:
docs/heading_delay.md. Statuses are the C's (reference.ekf.Status); an error changes nothing.
"""
from __future__ import annotations

import math
from collections import deque

import numpy as np

from hoverfuse.pyref.reference.ekf import Status

CAPACITY = 64  # the C's default HF_HEADING_DELAY_CAPACITY
YAW_MAX = 2.0 ** 20  # rad: the largest |yaw| the C takes


def wrap(x: float) -> float:
    """x in (-pi, pi] (math.remainder gives [-pi, pi]; -pi is turned to pi)."""
    y = math.remainder(float(x), 2.0 * math.pi)
    return math.pi if y <= -math.pi else y


class HeadingDelay:
    """The last ``capacity`` predictions: (yaw increment, dt, time in µs modulo 2³²), oldest first."""

    def __init__(self, gyro_noise: float, capacity: int = CAPACITY):
        if not (math.isfinite(gyro_noise) and gyro_noise >= 0) or capacity < 1:
            raise ValueError("gyro_noise must be finite and >= 0, capacity >= 1")
        self.gyro_noise, self.capacity = float(gyro_noise), int(capacity)
        self.history: deque = deque(maxlen=self.capacity)

    @property
    def count(self) -> int:
        return len(self.history)

    def reset(self) -> None:
        self.history.clear()

    def push(self, t_us: int, dt: float, yaw_before: float, yaw_after: float) -> Status:
        """After an accepted prediction: the filter's yaw before and after it, its dt, the time at its end."""
        if not all(math.isfinite(v) for v in (dt, yaw_before, yaw_after)):
            return Status.ERR_NONFINITE
        if dt <= 0:
            return Status.ERR_DT
        if max(abs(yaw_before), abs(yaw_after)) > YAW_MAX:
            return Status.ERR_ARG
        self.history.append((wrap(wrap(yaw_after) - wrap(yaw_before)), float(dt), int(t_us) % 2 ** 32))
        return Status.OK

    def age(self, t_capture_us: int) -> tuple[Status, int | None]:
        """(status, the number of held predictions that ended after the capture time)."""
        times = np.array([t for _, _, t in self.history], dtype=np.int64)
        ahead = ((times - int(t_capture_us)) % 2 ** 32).astype(np.int64)  # modulo 2³², then signed
        after = np.where(ahead >= 2 ** 31, ahead - 2 ** 32, ahead) > 0
        n = 0
        while n < len(after) and after[len(after) - 1 - n]:  # newest backwards, as far as they are after it
            n += 1
        if self.history and n == len(self.history):
            return Status.ERR_RANGE, None
        return Status.OK, n

    def compensate(self, age: int, yaw: float, sigma: float) -> tuple[Status, float | None, float | None]:
        """(status, yaw now, sigma now) of a heading captured ``age`` predictions ago."""
        if not (math.isfinite(yaw) and math.isfinite(sigma)):
            return Status.ERR_NONFINITE, None, None
        if sigma <= 0 or abs(yaw) > YAW_MAX or age < 0:
            return Status.ERR_ARG, None, None
        if age > len(self.history):
            return Status.ERR_RANGE, None, None
        recent = list(self.history)[len(self.history) - age:] if age else []
        increments = np.array([r[0] for r in recent], dtype=np.float64)
        elapsed = float(np.sum([r[1] for r in recent])) if recent else 0.0
        yaw_now = wrap(wrap(yaw) + wrap(float(np.sum(increments))))
        return Status.OK, yaw_now, math.sqrt(sigma * sigma + self.gyro_noise ** 2 * elapsed)
