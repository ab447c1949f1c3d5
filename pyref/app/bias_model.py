"""`hoverfuse run --model bias-accel|bias` (the default: bias-accel): the bias-aware filter in the pipeline.

The pipeline calls a filter through init / predict / update_accel / update_heading and reads q, euler, P
(the 4×4 covariance of q, for the P00…P33 columns) and the last innovations; ``BiasFilter`` gives the
bias-aware filter (C through ctypes, or pyref) that interface, and its values of the estimates.csv
columns that outputs.py adds after the paper filter's (``BiasFilter.extra_columns``).
"""
from __future__ import annotations

import math
import sys

import numpy as np

from hoverfuse.pyref.app import outputs
from hoverfuse.pyref.reference import quaternion as quat
from hoverfuse.pyref.reference.bias_ekf import BiasEkf, BiasEkfSettings, tangent_half

MODELS = ("bias", "bias-accel", "paper")


def _note(text: str) -> None:
    print(f"hoverfuse run: {text}", file=sys.stderr)


def _stated(value, default: float, key: str, unit: str) -> float:
    """sensor.yaml's value where it states one (> 0), else the default, noted on stderr when the file has
    no such field (None) or states 0 (not known), so a run says which figure it assumed."""
    if value is not None and value > 0:
        return value
    if value is not None and value == 0:
        _note(f"sensor.yaml states {key} 0: the default {default:g} {unit} is used")
    elif value is None:
        _note(f"sensor.yaml has no {key}: the default {default:g} {unit} is used")
    return default


def settings_for(imu, config) -> BiasEkfSettings:
    """Noise from sensor.yaml where it states it (> 0), else the documented defaults of BiasEkfSettings;
    the pre-filter's τ from the run's config (the hover's, shorter than the library's)."""
    s, d = imu.sensor, BiasEkfSettings()
    accel_bias = config.model == "bias-accel"
    values = dict(accel_bias=accel_bias, heading_sigma=config.heading_sigma, accel_tau=config.bias_accel_tau)
    noise = {"gyro_noise_density": (s.gyroscope_noise_density, "gyroscope_noise_density", "rad/s/√Hz"),
             "gyro_random_walk": (s.gyroscope_random_walk, "gyroscope_random_walk", "rad/s²/√Hz")}
    if accel_bias:  # the gyro-bias model has no use for it, so a run without it says nothing of it
        noise["accel_random_walk"] = (s.accelerometer_random_walk, "accelerometer_random_walk", "m/s³/√Hz")
    for field, (value, key, unit) in noise.items():
        if field not in config.filter_overrides:
            values[field] = _stated(value, getattr(d, field), key, unit)
    values.update(config.filter_overrides)
    return BiasEkfSettings(**values).validate()


class BiasFilter:
    """The bias-aware filter with the pipeline's filter interface."""

    def __init__(self, settings: BiasEkfSettings, backend: str = "c", precision: str = "float"):
        if backend == "python":
            self.impl = BiasEkf(settings)
        else:
            from hoverfuse.firmware_c.bias_binding import CBias, CBiasLibrary  # built with gcc on first use
            self.impl = CBias(settings, library=CBiasLibrary(precision))
        self.c = backend != "python"

    def init(self, acc, yaw):
        return self.impl.init(acc, yaw)

    def predict(self, gyro, dt):
        return self.impl.predict(gyro, dt)

    def update_accel(self, acc):
        return self.impl.update_accel(acc)

    def update_heading(self, yaw, sigma=None):
        return self.impl.update_heading(yaw, sigma)

    @property
    def initialized(self) -> bool:
        return bool(self.impl.flags & 1) if self.c else self.impl.initialized

    @property
    def q(self):
        return np.asarray(self.impl.q, dtype=float)

    @property
    def euler(self):
        return np.array(quat.to_euler(self.q))

    @property
    def P(self):
        """The 4×4 covariance of q: δq = ½ [0, δθ] ⊗ q, so P_q = T Σ_θθ Tᵀ with T = ∂q/∂δθ."""
        T = tangent_half(self.q)
        return T @ self.impl.P[0:3, 0:3] @ T.T

    def _innovation(self, kind):
        if self.c:
            d = self.impl.f.accel if kind == "accel" else self.impl.f.heading
            m = 3 if kind == "accel" else 2
            return np.array(d[0:m], dtype=float), None, float(d[len(d) - 1])
        last = getattr(self.impl, f"last_{kind}_innovation")
        return (None, None, math.nan) if last is None else last

    @property
    def accel_innovation(self):
        return self._innovation("accel")

    @property
    def heading_innovation(self):
        return self._innovation("heading")

    def extra_columns(self) -> list[float]:
        """outputs.EXTRA_COLUMNS now: bg (3), ba (3, NaN when not estimated), σ of the world-frame
        rotation-vector error (3), rest (0/1), the correlations of that error (3)."""
        impl = self.impl
        ba = impl.ba
        sigma, rho = outputs.sigma_rho(impl.P[0:3, 0:3])  # δθ is the error state's first block, world frame
        return [*impl.bg, *([math.nan] * 3 if ba is None else ba), *sigma, float(bool(impl.rest)), *rho]
