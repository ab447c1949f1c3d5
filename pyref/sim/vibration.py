"""Propeller vibration on the simulated IMU: rotor lines whose frequency follows the thrust, their
harmonics, and broadband noise, as a 200 Hz IMU without an anti-alias filter records them.

Model (per sensor, per axis j, with the axis' own random phases φ_hj):

    v_j(t) = Σ_h A_h sin(h · 2π ∫₀ᵗ f(τ) dτ + φ_hj) + σ_b ξ_j(t)
    f(t)   = clip(f_hover · √(T(t)/g) + w(t), f_min, f_max),   T(t) = |a_W(t) + g e_z|

- f(t): the rotor line. A rotor's thrust grows with the square of its speed, so the line follows √thrust
  (T per unit mass, from the trajectory's true acceleration); w(t) is a slow wander of the speed
  controller (``wander_hz`` · sin(2π 0.23 t + φ)). The clip keeps the line inside [f_min, f_max].
- A_h: harmonic h carries the share ``harmonics[h−1] / Σ harmonics`` of the line power, and the lines
  together (1 − ``broadband_fraction``) of the variance ``rms²``: A_h = √(2 (1 − β) rms² w_h / Σw).
- σ_b ξ: white broadband noise with σ_b = √β · rms (β = ``broadband_fraction``).
- Synthesis: the phase ∫f is integrated (trapezoid) on an internal grid of ``oversample`` × the IMU rate,
  and the IMU takes every ``oversample``-th internal sample (point sampling: NO anti-alias filter, the case
  of a MEMS IMU whose digital low-pass is set wide). So a line at f is recorded at its alias
  |((f + rate/2) mod rate) − rate/2|: with f = 88 Hz at 200 Hz, 88, 176 → 24 and 264 → 64 Hz; a second
  harmonic that crosses 200 Hz (f near 100 Hz) is recorded near DC, as a slowly varying offset.

``rms`` is the per-axis RMS of the recorded vibration (the lines' A_h²/2 plus σ_b²), accel in m/s² and
gyro in rad/s. Everything random comes from the generator passed in.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

G = 9.81
WANDER_RATE_HZ = 0.23  # the speed controller's slow wander


@dataclass(frozen=True)
class Vibration:
    """Settings of the propeller vibration (defaults: a small quadrotor's, ~2 m/s² per accel axis)."""
    accel_rms: float = 2.0                 # m/s² per axis, as recorded
    gyro_rms: float = 0.03                 # rad/s per axis, as recorded
    hover_hz: float = 88.0                 # rotor line at hover thrust (T = g)
    band_hz: tuple[float, float] = (70.0, 120.0)  # the line stays inside
    harmonics: tuple[float, ...] = (1.0, 0.5, 0.25)  # relative power of the fundamental, 2nd, 3rd, ...
    broadband_fraction: float = 0.2        # share of the variance that is white broadband noise
    wander_hz: float = 10.0                # amplitude of the slow speed wander (load, battery, control)
    oversample: int = 20                   # internal rate = oversample × IMU rate (4 kHz at 200 Hz)

    def scaled(self, accel_rms: float, gyro_rms: float | None = None) -> "Vibration":
        """The same spectrum at another amplitude (gyro in proportion unless given)."""
        gyro = self.gyro_rms * accel_rms / self.accel_rms if gyro_rms is None else gyro_rms
        return Vibration(float(accel_rms), float(gyro), self.hover_hz, self.band_hz, self.harmonics,
                         self.broadband_fraction, self.wander_hz, self.oversample)

    def amplitudes(self, rms: float) -> np.ndarray:
        """A_h of each harmonic for a recorded per-axis RMS ``rms``."""
        w = np.asarray(self.harmonics, dtype=float)
        return np.sqrt(2.0 * (1.0 - self.broadband_fraction) * rms**2 * w / w.sum())

    def as_dict(self) -> dict:
        return {"accel_rms": self.accel_rms, "gyro_rms": self.gyro_rms, "hover_hz": self.hover_hz,
                "band_hz": list(self.band_hz), "harmonics": list(self.harmonics),
                "broadband_fraction": self.broadband_fraction, "wander_hz": self.wander_hz,
                "internal_rate_factor": self.oversample, "anti_alias_filter": "none"}


def alias_hz(f, rate_hz: float) -> np.ndarray:
    """Frequency at which a point-sampling IMU at ``rate_hz`` records a line at ``f`` (0 … rate/2)."""
    return np.abs(np.mod(np.asarray(f, dtype=float) + rate_hz / 2, rate_hz) - rate_hz / 2)


def rotor_hz(vib: Vibration, accel_world: np.ndarray, t_s: np.ndarray, wander_phase: float) -> np.ndarray:
    """The rotor line f(t) for the true world accelerations ``accel_world`` (N, 3) at times ``t_s``."""
    thrust = np.linalg.norm(np.asarray(accel_world, dtype=float) + np.array([0.0, 0.0, G]), axis=-1)
    f = vib.hover_hz * np.sqrt(thrust / G) + vib.wander_hz * np.sin(2 * np.pi * WANDER_RATE_HZ * t_s + wander_phase)
    return np.clip(f, *vib.band_hz)


def synthesize(vib: Vibration, acceleration, t_s: np.ndarray, rng: np.random.Generator):
    """(accel (N, 3), gyro (N, 3)) vibration at the IMU times ``t_s`` (s, uniformly spaced).

    ``acceleration``: the trajectory's world acceleration function of time (for the thrust).
    """
    t_s = np.asarray(t_s, dtype=float)
    n, m = len(t_s), int(vib.oversample)
    step = float(t_s[1] - t_s[0]) if n > 1 else 0.005
    t_int = t_s[0] + np.arange((n - 1) * m + 1) * (step / m)  # internal grid; IMU sample k = internal k·m
    wander_phase = rng.uniform(0.0, 2 * np.pi)
    f = rotor_hz(vib, acceleration(t_int), t_int, wander_phase)
    cycles = np.concatenate([[0.0], np.cumsum(0.5 * (f[1:] + f[:-1]) * (step / m))])  # ∫f dt, trapezoid
    base = 2 * np.pi * cycles[::m]
    out = []
    for rms in (vib.accel_rms, vib.gyro_rms):
        amps = vib.amplitudes(rms)
        phases = rng.uniform(0.0, 2 * np.pi, (len(amps), 3))
        v = np.zeros((n, 3))
        for h, (a, ph) in enumerate(zip(amps, phases), start=1):
            v += a * np.sin(h * base[:, None] + ph[None, :])
        v += np.sqrt(vib.broadband_fraction) * rms * rng.standard_normal((n, 3))
        out.append(v)
    return out[0], out[1]
