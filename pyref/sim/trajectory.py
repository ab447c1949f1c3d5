"""Smooth analytic flights (position, roll, pitch, yaw as functions of time), and the exact body rates and
specific force an ideal IMU measures along them.

Position, roll and pitch are sums of sinusoids; yaw adds constant-rate turns with smooth corners
(``YawSegment``) and the height climbs and descents (``Climb``, quintic steps). Everything has analytic
derivatives, so the simulated IMU carries no integration error. Roll and pitch are not derived from the
horizontal acceleration (no multirotor thrust model): the accelerometer sees the tilted gravity.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hoverfuse.pyref.reference import quaternion as quat

__all__ = ["Sinusoids", "YawSegment", "Climb", "Trajectory", "make_trajectory", "quat_exp", "quat_log", "body_rates",
           "specific_force", "NOMINAL_DURATION", "G"]

G = 9.81
NOMINAL_DURATION = 106.0  # s, the paper's hoveringDown sequence


# ------------------------------------------------------------------------------------ rotations

def quat_exp(rotvec) -> np.ndarray:
    """Exp: rotation vector θ (…, 3) -> unit quaternion [cos(|θ|/2), sin(|θ|/2) θ/|θ|]."""
    v = np.asarray(rotvec, dtype=float)
    a = np.linalg.norm(v, axis=-1, keepdims=True)
    # sin(a/2)/a = ½ sinc(a/2π) (numpy's sinc is sin(πx)/(πx)), exact also at a = 0
    return np.concatenate([np.cos(a / 2), 0.5 * np.sinc(a / (2 * np.pi)) * v], axis=-1)


def quat_log(q) -> np.ndarray:
    """Log: unit quaternion -> rotation vector of the shortest rotation (q and −q give the same)."""
    q = np.asarray(q, dtype=float)
    q = np.where(q[..., :1] < 0, -q, q)
    w, v = q[..., :1], q[..., 1:]
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        k = np.where(n > 1e-12, 2 * np.arctan2(n, w) / n, 2 / w)  # angle/|v|; its limit at n -> 0 is 2/w
    return k * v


def body_rates(t_ns, q) -> np.ndarray:
    """Row k of (N−1, 3): Log(q_k⁻¹ ⊗ q_{k+1}) / (t_{k+1} − t_k), the constant body rate carrying q_k
    exactly to q_{k+1} (the simulator stamps it at t_{k+1}, the end of its interval)."""
    dt = np.diff(np.asarray(t_ns, dtype=np.int64)).astype(float) * 1e-9
    dq = quat.multiply(quat.conjugate(q[:-1]), q[1:])
    return quat_log(dq) / dt[:, None]


def specific_force(q, accel_world, g: float = G) -> np.ndarray:
    """f_B = R_WBᵀ (a_W + [0, 0, g]): what an accelerometer measures (+g on body z when level, still)."""
    R = quat.to_rotation_matrix(q)
    a = np.asarray(accel_world, dtype=float) + np.array([0.0, 0.0, g])
    return np.einsum("nji,nj->ni", R, a)


# ------------------------------------------------------------------------------------ profiles

@dataclass(frozen=True)
class Sinusoids:
    """offset + Σ A_i sin(2π f_i t + φ_i)."""
    amplitude: tuple[float, ...]
    freq_hz: tuple[float, ...]
    phase: tuple[float, ...]
    offset: float = 0.0

    def _arg(self, t):
        t = np.asarray(t, dtype=float)[..., None]
        return 2 * np.pi * np.asarray(self.freq_hz) * t + np.asarray(self.phase)

    def value(self, t):
        return self.offset + np.sin(self._arg(t)) @ np.asarray(self.amplitude, dtype=float)

    def rate(self, t):
        w = 2 * np.pi * np.asarray(self.freq_hz)
        return np.cos(self._arg(t)) @ (np.asarray(self.amplitude) * w)

    def accel(self, t):
        w = 2 * np.pi * np.asarray(self.freq_hz)
        return -np.sin(self._arg(t)) @ (np.asarray(self.amplitude) * w * w)


def _smoothstep_integral(u):
    """∫₀ᵘ S, S(u) = 10u³ − 15u⁴ + 6u⁵ on [0, 1] (0 before, 1 after)."""
    u = np.asarray(u, dtype=float)
    c = np.clip(u, 0.0, 1.0)
    return np.where(u <= 1.0, c**4 * (2.5 - 3.0 * c + c * c), u - 0.5)


@dataclass(frozen=True)
class YawSegment:
    """Turn at ``rate`` rad/s from t_start to t_end, with smooth corners of length ``corner`` s.

    The rate is r·[S((t − t_start)/τ) − S((t − t_end)/τ)] with S the quintic smoothstep and τ the corner,
    so the segment turns by exactly r·(t_end − t_start).
    """
    t_start: float
    t_end: float
    rate: float
    corner: float = 1.0

    def angle(self, t):
        tau = self.corner
        t = np.asarray(t, dtype=float)
        return self.rate * tau * (_smoothstep_integral((t - self.t_start) / tau)
                                  - _smoothstep_integral((t - self.t_end) / tau))


@dataclass(frozen=True)
class Climb:
    """Height change of ``delta`` m from t_start to t_end: Δ·S(u), u = (t − t_start)/(t_end − t_start), with
    S the quintic smoothstep (zero velocity and acceleration at both ends; peak speed 1.875 Δ/length)."""
    t_start: float
    t_end: float
    delta: float

    def _u(self, t):
        return np.clip((np.asarray(t, dtype=float) - self.t_start) / (self.t_end - self.t_start), 0.0, 1.0)

    def value(self, t):
        u = self._u(t)
        return self.delta * u**3 * (10.0 - 15.0 * u + 6.0 * u * u)

    def rate(self, t):
        u = self._u(t)
        return self.delta * 30.0 * u * u * (1.0 - u) ** 2 / (self.t_end - self.t_start)

    def accel(self, t):
        u = self._u(t)
        return self.delta * 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u) / (self.t_end - self.t_start) ** 2


@dataclass(frozen=True)
class Trajectory:
    x: Sinusoids
    y: Sinusoids
    z: Sinusoids
    roll: Sinusoids
    pitch: Sinusoids
    yaw_wander: Sinusoids
    yaw_segments: tuple[YawSegment, ...] = ()
    climbs: tuple[Climb, ...] = ()

    def _z(self, t, part: str):
        z = getattr(self.z, part)(t)
        return z + sum((getattr(c, part)(t) for c in self.climbs), np.zeros(np.shape(t))) if self.climbs else z

    def position(self, t) -> np.ndarray:
        return np.stack([self.x.value(t), self.y.value(t), self._z(t, "value")], axis=-1)

    def velocity(self, t) -> np.ndarray:
        return np.stack([self.x.rate(t), self.y.rate(t), self._z(t, "rate")], axis=-1)

    def acceleration(self, t) -> np.ndarray:
        return np.stack([self.x.accel(t), self.y.accel(t), self._z(t, "accel")], axis=-1)

    def yaw(self, t) -> np.ndarray:
        """Unwrapped yaw (rad)."""
        return self.yaw_wander.value(t) + sum((s.angle(t) for s in self.yaw_segments), np.zeros(np.shape(t)))

    def euler(self, t):
        return self.roll.value(t), self.pitch.value(t), self.yaw(t)

    def quaternion(self, t) -> np.ndarray:
        """Body-to-world q(t) = q_z(ψ) ⊗ q_y(θ) ⊗ q_x(φ); continuous in t (no sign flips)."""
        return quat.from_euler(*self.euler(t))


# ------------------------------------------------------------------------------------ scenarios

def _sines(rng, amplitude, freq_hz, offset=0.0) -> Sinusoids:
    return Sinusoids(tuple(amplitude), tuple(freq_hz), tuple(rng.uniform(0, 2 * np.pi, len(amplitude))), offset)


def _segments(duration: float, schedule, corner: float) -> tuple[YawSegment, ...]:
    """(nominal start s, length s, rate rad/s) events, written for the paper's 106 s flight.

    For a shorter flight the start times shrink in proportion but the lengths and rates do not, so a
    5 s run still contains (the beginning of) every maneuver at its real speed.
    """
    k = min(1.0, duration / NOMINAL_DURATION)
    return tuple(YawSegment(t0 * k, t0 * k + length, rate, min(corner, length / 2)) for t0, length, rate in schedule)


# Yaw schedules (nominal start s, length s, rate rad/s) on the 106 s flight:
HOVER_YAW = (
    (42.0, 12.0, +0.045),  # slow turn, +0.54 rad
    (66.0, 3.0, -0.29),    # the quicker maneuver, -0.87 rad, back past the start (|Δψ| total ≈ 1.4 rad)
)
FAST_YAW = tuple((30.0 + t0, length, rate) for t0, length, rate in (
    (0.0, 1.5, +0.5), (1.5, 3.0, -0.5), (4.5, 3.0, +0.5), (7.5, 3.0, -0.5), (10.5, 3.0, +0.5),
    (13.5, 3.0, -0.5), (16.5, 3.0, +0.5), (19.5, 3.0, -0.5), (22.5, 1.5, +0.5),
))  # ±0.75 rad sweeps at 0.5 rad/s from 30 s to 54 s, ending where they started
SPIN_RATE = 0.6  # rad/s: 0.03 rad between 20 Hz frames; ~8.6 turns over the 106 s flight
SPIN_YAW0 = 2.9  # rad: start just short of +π so the first wrap comes early even in short runs

# The conditions of a real flight (nominal 60 s): (nominal start s, length s, rate rad/s) turns and
# (nominal start s, length s, height change m) climbs; the start times shrink for shorter runs.
FLIGHT_S = 60.0
FLIGHT_YAW = ((8.0, 2.0, +0.6), (18.0, 2.5, +1.2), (24.0, 2.0, -1.2), (30.0, 3.0, +0.8), (38.0, 2.0, -0.9),
              (48.0, 3.0, +0.5))  # turns up to 1.2 rad/s
FLIGHT_CLIMBS = ((4.0, 10.0, +2.4), (44.0, 10.0, -2.4))  # take-off 0.6 → 3 m, descent 3 → 0.6 m
FLIGHT_TILT_DEG = 11.0
AGGRESSIVE_YAW = ((-2.0, 4.0, +1.0), (6.0, 2.0, +1.6), (10.0, 1.5, -1.8), (20.0, 2.0, +2.0), (30.0, 1.5, -1.5),
                  (40.0, 2.0, +1.8), (50.0, 1.5, -2.0))  # turning at t = 0 already; turns of 1.5–2 rad/s
AGGRESSIVE_CLIMBS = ((-1.0, 6.0, +3.5), (14.0, 5.0, -3.5), (26.0, 4.0, +2.0), (36.0, 3.0, -2.0),
                     (45.0, 5.0, +3.5), (53.0, 5.0, -3.5))  # 0.5 ↔ 4 m, climbing at t = 0 already
AGGRESSIVE_TILT_DEG = 15.0

SCENARIOS = ("hover", "fast-yaw", "low-texture", "spin", "vibration", "flight", "aggressive")


def _climbs(duration: float, schedule, nominal: float) -> tuple[Climb, ...]:
    """Like _segments: start times after 0 shrink for runs shorter than ``nominal``, lengths and heights do
    not (so the state at t = 0 is the same for any duration)."""
    k = min(1.0, duration / nominal)
    return tuple(Climb(_start(t0, k), _start(t0, k) + length, dz) for t0, length, dz in schedule)


def _start(t0: float, k: float) -> float:
    return t0 * k if t0 > 0 else t0


def inclination(roll, pitch) -> np.ndarray:
    """Angle between body z and world z for Z-Y-X Euler angles: arccos(cos φ cos θ)."""
    return np.arccos(np.clip(np.cos(roll) * np.cos(pitch), -1.0, 1.0))


def _tilted(roll: Sinusoids, pitch: Sinusoids, peak_deg: float, nominal: float) -> tuple[Sinusoids, Sinusoids]:
    """roll and pitch scaled together so that the inclination peaks at ``peak_deg`` over [0, nominal]
    (independent of the run's duration, so a short run is the start of the long one)."""
    t = np.arange(0.0, nominal, 0.005)
    k = 1.0
    for _ in range(4):  # the inclination is nearly linear in the scale: a few fixed-point steps
        r, p = (Sinusoids(tuple(k * a for a in s.amplitude), s.freq_hz, s.phase) for s in (roll, pitch))
        k *= np.radians(peak_deg) / float(inclination(r.value(t), p.value(t)).max())
    return tuple(Sinusoids(tuple(k * a for a in s.amplitude), s.freq_hz, s.phase) for s in (roll, pitch))


def _real_flight(scenario: str, duration: float, rng: np.random.Generator) -> Trajectory:
    """flight: a 60 s flight (take-off, turns to 1.2 rad/s, tilts to 11°, descent); aggressive: faster
    turns (≥ 1.5 rad/s), tilts to 15°, climbs 0.5 ↔ 4 m, and already turning and climbing at t = 0."""
    aggressive = scenario == "aggressive"
    x = _sines(rng, (0.6, 0.25, 0.03), (0.011, 0.047, 0.31))
    y = _sines(rng, (0.5, 0.3, 0.03), (0.015, 0.039, 0.27))
    z = _sines(rng, (0.015, 0.005), (0.13, 0.7), offset=0.52 if aggressive else 0.62)
    freq = (0.07, 0.23, 0.9, 1.7) if aggressive else (0.05, 0.17, 0.6, 1.3)
    roll = _sines(rng, (1.0, 0.6, 0.25, 0.08), freq)
    pitch = _sines(rng, (0.9, 0.7, 0.25, 0.08), tuple(f * 1.13 for f in freq))
    roll, pitch = _tilted(roll, pitch, AGGRESSIVE_TILT_DEG if aggressive else FLIGHT_TILT_DEG, FLIGHT_S)
    wander = _sines(rng, (0.02, 0.006), (0.025, 0.15), offset=0.3)
    k = min(1.0, duration / FLIGHT_S)
    schedule = AGGRESSIVE_YAW if aggressive else FLIGHT_YAW
    corner = 0.3 if aggressive else 0.5
    segments = tuple(YawSegment(_start(t0, k), _start(t0, k) + length, rate, min(corner, length / 2))
                     for t0, length, rate in schedule)
    climbs = _climbs(duration, AGGRESSIVE_CLIMBS if aggressive else FLIGHT_CLIMBS, FLIGHT_S)
    return Trajectory(x, y, z, roll, pitch, wander, segments, climbs)


def make_trajectory(scenario: str, duration: float, rng: np.random.Generator) -> Trajectory:
    """The motion of a scenario; ``rng`` draws the sinusoid phases (the schedule itself is fixed)."""
    if scenario not in SCENARIOS:
        raise ValueError(f"unknown scenario '{scenario}' (one of: {', '.join(SCENARIOS)})")
    if scenario in ("flight", "aggressive"):
        return _real_flight(scenario, duration, rng)
    # "vibration" flies the hover's motion (its IMU adds the vibration).
    # slow horizontal drift of tens of cm, ~1 m height, roll/pitch of a few degrees
    x = _sines(rng, (0.15, 0.06, 0.010), (0.009, 0.031, 0.17))
    y = _sines(rng, (0.12, 0.07, 0.010), (0.012, 0.027, 0.21))
    z = _sines(rng, (0.04, 0.015, 0.004), (0.020, 0.090, 0.40), offset=1.0)
    roll = _sines(rng, (0.030, 0.015, 0.004), (0.050, 0.19, 0.9))
    pitch = _sines(rng, (0.028, 0.016, 0.004), (0.043, 0.23, 1.1))
    if scenario == "spin":
        t0 = min(8.0, 0.1 * duration)
        wander = _sines(rng, (0.02, 0.006), (0.025, 0.15), offset=SPIN_YAW0)
        segments = (YawSegment(t0, duration - t0, SPIN_RATE, min(1.0, (duration - 2 * t0) / 2)),)
    else:
        wander = _sines(rng, (0.02, 0.006), (0.025, 0.15), offset=0.3)
        if scenario == "fast-yaw":
            segments = _segments(duration, FAST_YAW, corner=0.5)  # reversals at ≤ 3.75 rad/s²
        else:
            segments = _segments(duration, HOVER_YAW, corner=1.5)
    return Trajectory(x, y, z, roll, pitch, wander, segments)
