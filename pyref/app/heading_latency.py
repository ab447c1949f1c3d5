"""`hoverfuse run --heading-latency S`: each heading is fused S seconds after its frame's capture, as on a
flight controller whose visual yaw takes that long, while the IMU loop runs on.

With ``--latency-compensation on`` (the default) the late heading is moved to the present by the history of
the fused filter's predicted yaw increments (firmware_c/common/hf_heading_delay.c for ``--backend c``, in the
filter's precision; pyref/reference/heading_delay.py for ``--backend python``): yaw + the predictions' own
yaw increments since the capture, sigma inflated by the gyro noise over them (docs/heading_delay.md). With
``off`` it is fused as it came, as if it were current (the naive fusion, for comparison).

:class:`DelayedHeadings` wraps the fused track's stepper's ``predict`` (the yaw before and after every
accepted prediction goes into the history), queues each frame's heading at its capture and fuses it at the
first IMU sample at or after its availability, after that sample's accelerometer update.
"""
from __future__ import annotations

import math
from collections import deque

import numpy as np

from hoverfuse.pyref.reference.ekf import EkfSettings, Status
from hoverfuse.pyref.reference.heading_delay import HeadingDelay

COMPENSATION = ("on", "off")


def gyro_noise(settings, dt: float) -> float:
    """The yaw rate's noise density (rad/s/√Hz) of the filter's settings: the bias models' gyro noise density;
    for the paper's filter its per-sample σ (which also covers the unmodelled bias) as a density, σ·√dt."""
    if isinstance(settings, EkfSettings):
        return settings.gyro_sigma * math.sqrt(dt)
    return settings.gyro_noise_density


def capacity_for(latency_s: float, dt: float) -> int:
    """Predictions to hold: the latency's samples, one more per frame split (20 Hz frames at 200 Hz: 1 in 10),
    doubled for jitter and IMU gaps, at least the C's default 64."""
    return max(64, 2 * math.ceil(1.1 * latency_s / dt) + 16)


class DelayedHeadings:
    """The fused track's headings, fused ``latency_s`` after capture, compensated to their capture or not."""

    def __init__(self, track, latency_s: float, compensation: str, settings, backend: str, precision: str,
                 imu_t_ns: np.ndarray, counts: dict):
        dt = float(np.median(np.diff(imu_t_ns))) * 1e-9 if len(imu_t_ns) > 1 else 0.005
        self.latency_ns, self.compensate = round(latency_s * 1e9), compensation == "on"
        self.track, self.default_sigma, self.counts = track, settings.heading_sigma, counts
        counts.update(beyond_history=0, after_the_run=0)
        noise, capacity = gyro_noise(settings, dt), capacity_for(latency_s, dt)
        if backend == "c":
            from hoverfuse.firmware_c.heading_delay_binding import CHeadingDelay  # built with gcc on first use

            self.history = CHeadingDelay(noise, precision, capacity)
        else:
            self.history = HeadingDelay(noise, capacity)
        self.pending: deque = deque()  # (available at [ns], yaw, sigma or None, predictions pushed at capture)
        self.pushed, self.t_us = 0, 0
        steps = track.steps
        predict = steps.predict

        def recorded(k: int, step_dt: float) -> int:
            before = steps.yaw()
            status = predict(k, step_dt)
            if status == Status.OK:
                self.t_us += max(1, round(step_dt * 1e6))
                self.history.push(self.t_us, step_dt, before, steps.yaw())
                self.pushed += 1
            return status

        steps.predict = recorded  # Track.predict_to calls it for every (split, bridged) prediction

    def capture(self, t_ns: int, yaw: float, sigma: float | None) -> None:
        """A frame's heading, taken at t_ns (the filter is at t_ns), queued until it becomes available."""
        self.pending.append((t_ns + self.latency_ns, yaw, sigma, self.pushed))

    def fuse_due(self, k: int, t_ns: int) -> None:
        """Fuse, at IMU sample k (time t_ns), every queued heading available by then."""
        while self.pending and self.pending[0][0] <= t_ns:
            _, yaw, sigma, pushed = self.pending.popleft()
            if self.compensate:
                status, yaw, sigma = self.history.compensate(self.pushed - pushed, yaw,
                                                             self.default_sigma if sigma is None else sigma)
                if status != Status.OK:
                    self.counts["beyond_history"] += 1
                    continue
            status = self.track.heading(k, yaw, sigma)
            self.counts["used" if status == Status.OK else "rejected_by_filter"] += 1

    def finish(self) -> None:
        """Headings that would become available after the last IMU sample: counted, not fused."""
        self.counts["after_the_run"] += len(self.pending)
        self.pending.clear()
