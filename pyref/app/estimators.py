"""Every estimator a run builds, in one place: the --model's filter on its --backend, its settings, and
the --visual-mode's visual-yaw estimator on its --visual-backend.

- Filters (:func:`make_filter`): the paper's 4-state filter is pyref's ``Ekf`` or the C binding's ``CEkf``
  (hf_ekf.h); the bias models ("bias-accel": q, gyro and accelerometer bias; "bias": q and gyro bias) are
  :class:`BiasFilter` on pyref's ``BiasEkf`` or the C binding's ``CBias`` (hf_bias.h). The C libraries are
  built with gcc on first use.
- Settings (:func:`model_settings`): noise from sensor.yaml and the run's config.
- The fusion loop calls a filter through init / predict / update_accel / update_heading and reads q, euler, P
  (the 4×4 covariance of q, for the P00…P33 columns) and the last innovations; ``BiasFilter`` gives the
  bias-aware filter that interface, and its values of the estimates.csv columns that outputs.py adds
  after the paper filter's (``BiasFilter.extra_columns``).
- Visual yaw (:func:`make_visual`): pyref's ``VisualYaw`` or the C module (hf_visual.c, mode "paper";
  hf_keyframe.c, mode "improved"), both with ``process(image, fallback_yaw=..., attitude=...) ->
  YawMeasurement``. For any other mode the C backend falls back to pyref, and :func:`backend_used` says
  so (the pipeline writes it into summary.json).
"""
from __future__ import annotations

import math
import sys

import numpy as np

from hoverfuse.pyref.app import outputs
from hoverfuse.pyref.reference import quaternion as quat
from hoverfuse.pyref.reference.bias_ekf import BiasEkf, BiasEkfSettings, tangent_half
from hoverfuse.pyref.reference.ekf import Ekf, EkfSettings
from hoverfuse.pyref.vision import keyframe
from hoverfuse.pyref.vision.visual_yaw import VisualYaw, VisualYawSettings

MODELS = ("bias", "bias-accel", "paper")
VISUAL_MODES = ("paper", "improved")
VISUAL_BACKENDS = ("c", "python")
C_MODES = ("paper", "improved")  # the visual modes the C module has


def make_filter(model: str, settings, backend: str = "c", precision: str = "float"):
    """The filter of a --model ("paper", "bias" or "bias-accel", with that model's settings) on a --backend
    ("c": the generated C through ctypes in the --precision's build; "python": pyref)."""
    if backend == "python":
        return Ekf(settings) if model == "paper" else BiasFilter(BiasEkf(settings))
    if model == "paper":
        from hoverfuse.firmware_c.binding import CEkf  # built with gcc on first use

        return CEkf(settings, precision=precision)
    from hoverfuse.firmware_c.bias_binding import CBias, CBiasLibrary  # built with gcc on first use

    return BiasFilter(CBias(settings, library=CBiasLibrary(precision)))


def model_settings(imu, config):
    """The settings of the --model's filter: the paper filter's EkfSettings, or the bias filter's."""
    return paper_settings(imu, config) if config.model == "paper" else bias_settings(imu, config)


def paper_settings(imu, config) -> EkfSettings:
    """The paper filter's settings: the gyro's σ per sample from sensor.yaml's noise density and rate (200 Hz
    when it states none) and the run's unmodelled gyro bias; accelerometer and heading σ from the config."""
    rate = imu.sensor.rate_hz if imu.sensor.rate_hz > 0 else 200.0
    density = imu.sensor.gyroscope_noise_density
    gyro_sigma = math.sqrt(density * density * rate + config.gyro_bias_sigma ** 2)
    values = dict(gyro_noise_density=max(density, 1e-6), gyro_sigma=gyro_sigma,
                  accel_sigma=config.accel_sigma, heading_sigma=config.heading_sigma)
    values.update(config.filter_overrides)
    return EkfSettings(**values).validate()


def bias_settings(imu, config) -> BiasEkfSettings:
    """The bias models' settings: noise from sensor.yaml where it states it (> 0), else the documented
    defaults of BiasEkfSettings; the pre-filter's τ from the run's config (the hover's, shorter than the
    library's)."""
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


class BiasFilter:
    """The bias-aware filter (pyref's BiasEkf or the C binding's CBias, made by :func:`make_filter`) with
    the pipeline's filter interface."""

    def __init__(self, impl):
        self.impl = impl
        self.c = not isinstance(impl, BiasEkf)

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
        sigma, rho = outputs.sigma_rho(impl.attitude_covariance())  # δθ's, world frame (with the b_a floor)
        return [*impl.bg, *([math.nan] * 3 if ba is None else ba), *sigma, float(bool(impl.rest)), *rho]


def tilt_sigma(f) -> float:
    """The larger σ of a bias model's roll and pitch error (world x, y of δθ, from P); 0 for the paper
    model, which has no levelling window and whose tilt improved mode always levels with."""
    if isinstance(f, BiasFilter):
        return float(math.sqrt(max(f.impl.P[0, 0], f.impl.P[1, 1])))
    return 0.0


def backend_used(backend: str, mode: str) -> str:
    """The visual backend that runs: "c" for a mode the C module has, else "python"."""
    if backend not in VISUAL_BACKENDS:
        raise ValueError(f"visual backend must be one of {VISUAL_BACKENDS}")
    return "c" if backend == "c" and mode in C_MODES else "python"


def make_visual(camera, mode: str, initial_yaw: float = 0.0, backend: str = "c", readout_frames: float = 0.0,
                m4f_realtime: bool = False):
    """The visual-yaw estimator of a --visual-mode ("paper": Algorithm 1 frame to frame; "improved":
    levelled keyframe registration with a per-frame sigma, pyref/vision/keyframe.py) on a --visual-backend
    ("c", the default as in the CLI, or "python"). ``readout_frames``: the rolling shutter's readout in frame
    intervals, which improved mode undoes (KeyframeSettings.readout_frames); ``m4f_realtime``: improved mode in
    the M4F's real-time configuration (keyframe.M4F_REALTIME). Paper mode ignores both."""
    settings = VisualYawSettings(mode=mode)
    if m4f_realtime:
        settings.keyframe = keyframe.m4f_realtime(settings.keyframe)
    settings.keyframe.readout_frames = float(readout_frames)
    if backend_used(backend, mode) == "c":
        from hoverfuse.firmware_c.visual_binding import CVisualYaw  # built with gcc on first use

        return CVisualYaw(camera, settings, initial_yaw=initial_yaw)
    return VisualYaw(camera, settings, initial_yaw=initial_yaw)
