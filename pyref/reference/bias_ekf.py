"""Independent numpy reference of the bias-aware filter (issue 11): q, gyro bias b_g, optional accel bias b_a.

Like ``ekf.py`` this imports nothing from ``hoverfuse.model``/``codegen``/``firmware_c``; every Jacobian is
derived by hand here (docs/bias_filter.md has the derivations) and checked against finite differences
in tests/pyref/reference/test_reference_bias_ekf.py.

State and error state:
- stored: the unit quaternion q (body to world), b_g (rad/s, body), b_a (m/s², body, when enabled),
  the gravity pre-filter v (m/s², body) and the rest detector's low-passes;
- error state x̃ = [δθ, δb_g(, δb_a)] (n = 6 or 9) with q_true = exp(δθ) ⊗ q (δθ a world-frame rotation
  vector), b_true = b + δb; P is its n×n covariance, stored as its upper triangle.

Steps (README "The bias-aware filter"):
- predict(ω_m, Δt): ω = ω_m − b_g; q⁻ = normalize(q ⊗ δq), δq = normalize([1 − |ω|²Δt²/12, ωΔt/2])
  (``increment``);
  F = [[I, −R(q)Δt, 0], [0, a I, 0], [0, 0, a_a I]], Q = diag(σω² Δt² I, σ_bg,rw² Δt I, σ_ba,rw² Δt I),
  the biases first-order Gauss–Markov processes: a = 1 − Δt/T with T = 2 σ_b0²/σ_rw², so a bias is the
  sensor's random walk up to a ceiling σ_b0 (its prior), never beyond: an unobservable component (the
  vertical gyro bias without heading) stays bounded (and the accelerometer update does not move it).
  The pre-filter is carried along by the same increment: v ← R(δq)ᵀ v (gravity is constant in the world).
- update_accel(a): the pre-filter v ← v + Δt/(τ + Δt) (a − b_a − v): a first-order low-pass of the
  specific force in an almost-inertial frame (the gyro-propagated body frame), as VQF does, so linear
  accelerations average out and gravity does not lag. Then the gravity update z = v (+ b_a),
  h = R(q)ᵀ g e_z (+ b_a), H = [g R(q)ᵀ [e_z]×, 0(, I)], R = σa² (1 + ((‖v‖ − g)/σ_dyn)²) I: weaker while
  the pre-filtered force itself is not g (a sustained acceleration the low-pass could not average out).
  The instantaneous dynamic acceleration d = ‖a − b_a − v‖ raises a flag and a counter above
  dynamic_threshold. The update is a Schmidt "consider" update for the gyro bias about the world vertical
  (w = [0, R(q)ᵀ e_z, 0], ``vertical_gyro_bias``), which gravity cannot see: no gain along w and the
  Joseph-form P⁺ of that gain, so a tilt error cannot make that bias wander without heading.
- update_heading(ψ): z = [cos ψ, sin ψ], h = [c, s]/‖(c, s)‖, H = H_h(q) · ½ E(q) (δθ only).
- rest detection: the gyro and the bias-corrected accelerometer low-passed (τ_rest) with their squared
  deviations below thresholds for rest_time seconds; while at rest each predict first makes the
  zero-rate update z = ω_m, h = b_g, H = [0, I(, 0)], R = σ_zr² I.
- every update: δx = K y, K = P Hᵀ S⁻¹, P⁺ = (I − KH) P; q⁺ = normalize(q + ½ [0, δθ] ⊗ q), b⁺ = b + δb.
- levelling window (level_time after init): v the running mean of the specific force in the gyro-propagated
  frame, q re-levelled on it at every sample (its yaw kept), the tilt variance from the spread measured.
- measured spreads (spread_tau): R_a = (σa² + lp(|Δa|²/6))(1 + …) and the rate variance n²/Δt + lp(|Δ²ω|²/18),
  what vibration adds to the sensor's noise densities (docs/bias_filter.md "Levelling and the spreads").
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from hoverfuse.pyref.reference.ekf import H_heading, Status, finite, h_heading, predict_check

__all__ = [
    "BiasEkfSettings", "BiasEkf", "rotation", "increment", "quat_mul", "transition", "process_noise",
    "predict", "h_gravity", "H_gravity", "H_heading_error", "H_zero_rate", "update", "vertical_gyro_bias", "inject",
    "prefilter_rotate", "prefilter_blend", "init_state", "healthy", "pack_upper", "unpack_upper",
]


# ----------------------------------------------------------------------------------- small algebra

def quat_mul(p, q) -> np.ndarray:
    p0, p1, p2, p3 = p
    q0, q1, q2, q3 = q
    return np.array([p0 * q0 - p1 * q1 - p2 * q2 - p3 * q3,
                     p0 * q1 + p1 * q0 + p2 * q3 - p3 * q2,
                     p0 * q2 - p1 * q3 + p2 * q0 + p3 * q1,
                     p0 * q3 + p1 * q2 - p2 * q1 + p3 * q0])


def rotation(q) -> np.ndarray:
    """R(q) of a unit q (v_world = R v_body)."""
    q0, q1, q2, q3 = q
    return np.array([
        [q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3, 2 * (q1 * q2 - q0 * q3), 2 * (q1 * q3 + q0 * q2)],
        [2 * (q1 * q2 + q0 * q3), q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3, 2 * (q2 * q3 - q0 * q1)],
        [2 * (q1 * q3 - q0 * q2), 2 * (q2 * q3 + q0 * q1), q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3]])


def skew(v) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def increment(w, dt) -> np.ndarray:
    """The body-frame increment normalize([1 − φ²/3, φ u]), φ u = ω Δt/2: trigonometry-free, and its angle
    2 atan(φ/(1 − φ²/3)) = 2φ − (2/45) φ⁵ + … is the exact |ω|Δt to fifth order (2e-7 rad per step at
    35 rad/s and 200 Hz), where normalize([1, φ u]) would be off by (2/3) φ³."""
    h = 0.5 * dt * np.asarray(w, float)
    d = np.array([1.0 - float(h @ h) / 3.0, h[0], h[1], h[2]])
    return d / math.sqrt(float(d @ d))


def pack_upper(P) -> np.ndarray:
    return P[np.triu_indices(P.shape[0])].copy()


def unpack_upper(p) -> np.ndarray:
    n = int(round((math.sqrt(8 * len(p) + 1) - 1) / 2))
    P = np.zeros((n, n))
    P[np.triu_indices(n)] = p
    return np.triu(P) + np.triu(P, 1).T


def _sym(P) -> np.ndarray:
    return np.triu(P) + np.triu(P, 1).T


# ---------------------------------------------------------------------------------------- settings

@dataclass
class BiasEkfSettings:
    """Noise model, detectors and limits of the bias-aware filter (the C runtime's settings, same names)."""
    accel_bias: bool = False             # estimate b_a too (9-dim error state)
    gyro_noise_density: float = 1.7e-4   # rad/s/√Hz (σω² = n²/Δt)
    gyro_random_walk: float = 1e-4       # rad/s²/√Hz (sensor.yaml gyroscope_random_walk)
    gyro_bias_sigma: float = 0.02        # rad/s: prior σ of b_g and the ceiling of its random walk
    accel_random_walk: float = 1e-3      # m/s³/√Hz (sensor.yaml accelerometer_random_walk)
    accel_bias_sigma: float = 0.05       # m/s²: prior σ of b_a and its ceiling
    accel_sigma: float = 0.2             # m/s²: σ of the pre-filtered gravity measurement
    accel_tau: float = 3.0               # s: the gravity pre-filter's time constant
    dynamic_sigma: float = 1.0           # m/s²: R grows by ((‖v‖ − g)/dynamic_sigma)², a sustained acceleration
    dynamic_threshold: float = 2.0       # m/s²: d = ‖a − b_a − v‖ above this raises the dynamic flag, counter
    heading_sigma: float = 0.05          # rad
    rest_tau: float = 0.5                # s: low-pass of the rest detector
    rest_gyro_threshold: float = 0.035   # rad/s: ‖ω − lp(ω)‖ below this (and ‖lp(ω)‖ below it too)
    rest_accel_threshold: float = 0.5    # m/s²: ‖a − lp(a)‖ below this
    rest_time: float = 1.5               # s: both below their thresholds this long means rest
    rest_sigma: float = 0.005             # rad/s: σ of the zero-rate measurement, per sample
    gravity: float = 9.81
    initial_tilt_sigma: float = 0.05
    initial_yaw_sigma: float = 0.05
    dt_max: float = 0.1
    gyro_max: float = 35.0
    accel_max: float = 160.0
    accel_innovation_gate: float = 0.0
    heading_innovation_gate: float = 0.0
    spread_tau: float = 1.0              # s: low-pass of |Δa|²/6 and |Δ²ω|²/18, the spreads R_a and Q add
    level_time: float = 1.0              # s: level from the mean of this window after init (0: one sample)
    # rad/s, with b_a: an axis is learnt only while the force is steady and it is within 15° of the vertical,
    # or the yaw rate (low-passed over accel_tau) is at least this (accel_bias_observable)
    accel_bias_yaw_rate: float = 0.5

    @property
    def n(self) -> int:
        return 9 if self.accel_bias else 6

    def validate(self) -> "BiasEkfSettings":
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if f.name == "accel_bias":
                if not isinstance(v, bool):
                    raise ValueError("accel_bias must be a bool")
                continue
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"{f.name} must be a finite number, got {v!r}")
            zero_ok = f.name.endswith("_gate") or f.name == "level_time"
            if zero_ok and v < 0 or not zero_ok and v <= 0:
                raise ValueError(f"{f.name} must be {'>= 0' if zero_ok else '> 0'}, got {v!r}")
        return self


# ----------------------------------------------------------------------------------------- predict

def transition(q, dt, n, a_g, a_a) -> np.ndarray:
    """F of the error state: δθ⁺ = δθ − R(q) δb_g Δt, δb⁺ = a δb."""
    F = np.eye(n)
    F[0:3, 3:6] = -rotation(q) * dt
    F[3:6, 3:6] *= a_g
    if n == 9:
        F[6:9, 6:9] *= a_a
    return F


def process_noise(dt, n, gyro_var, bg_rw2, ba_rw2) -> np.ndarray:
    """Q: gyro white noise through δθ (σω² Δt² I, isotropic since R Rᵀ = I) and the bias walks."""
    d = [gyro_var * dt * dt] * 3 + [bg_rw2 * dt] * 3 + ([ba_rw2 * dt] * 3 if n == 9 else [])
    return np.diag(d)


def markov_factor(dt, sigma0, rw) -> float:
    """a = 1 − Δt/T, T = 2σ0²/σ_rw²: the stationary variance of the walk is σ0² (to O(Δt/T))."""
    return 1.0 - dt * rw * rw / (2.0 * sigma0 * sigma0)


def predict(q, bg, P, w_m, dt, s: BiasEkfSettings, gyro_spread2: float = 0.0):
    """One time update; returns (q⁻, P⁻, δq) (δq also carries the gravity pre-filter). The rate's variance
    is the noise density's n²/Δt plus the gyro's measured spread."""
    n = P.shape[0]
    dq = increment(np.asarray(w_m, float) - bg, dt)
    qn = quat_mul(q, dq)
    qn = qn / math.sqrt(float(qn @ qn))
    gyro_var = s.gyro_noise_density ** 2 / dt + gyro_spread2
    a_g = markov_factor(dt, s.gyro_bias_sigma, s.gyro_random_walk)
    a_a = markov_factor(dt, s.accel_bias_sigma, s.accel_random_walk)
    F = transition(q, dt, n, a_g, a_a)
    Pn = F @ _sym(P) @ F.T + process_noise(dt, n, gyro_var, s.gyro_random_walk ** 2, s.accel_random_walk ** 2)
    return qn, _sym(Pn), dq


def prefilter_rotate(v, dq) -> np.ndarray:
    """v expressed in the new body frame: R(δq)ᵀ v."""
    return rotation(dq).T @ v


def prefilter_blend(v, a, dt, tau) -> np.ndarray:
    """First-order low-pass step v + Δt/(τ + Δt) (a − v) (the backward-Euler gain: no exp in the C)."""
    return v + (dt / (tau + dt)) * (a - v)


# ------------------------------------------------------------------------------------ measurements

def h_gravity(q, ba, g) -> np.ndarray:
    """Specific force at rest: R(q)ᵀ [0, 0, g] (+ b_a)."""
    q0, q1, q2, q3 = q
    h = g * np.array([2 * (q1 * q3 - q0 * q2), 2 * (q2 * q3 + q0 * q1), q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3])
    return h if ba is None else h + ba


def H_gravity(q, g, n) -> np.ndarray:
    """∂h/∂x̃: g R(q)ᵀ [e_z]× on δθ (R_true = exp(δθ) R gives h + Rᵀ [g e_z]× δθ), I on δb_a."""
    H = np.zeros((3, n))
    H[:, 0:3] = g * rotation(q).T @ skew([0.0, 0.0, 1.0])
    if n == 9:
        H[:, 6:9] = np.eye(3)
    return H


def tangent_half(q) -> np.ndarray:
    """∂q/∂δθ of exp(δθ) ⊗ q at δθ = 0: ½ [e1 ⊗ q, e2 ⊗ q, e3 ⊗ q] (4×3)."""
    return 0.5 * np.stack([quat_mul(e, q) for e in np.eye(4)[1:]], axis=1)


def H_heading_error(q, n) -> np.ndarray:
    """Heading Jacobian on the error state: the 4-state ∂h_h/∂q (ekf.H_heading) times ∂q/∂δθ."""
    H = np.zeros((2, n))
    H[:, 0:3] = H_heading(q, "full") @ tangent_half(q)
    return H


def H_zero_rate(n) -> np.ndarray:
    """At rest ω = 0, so the gyro reads its bias: h = b_g, ∂h/∂x̃ = [0, I, 0]."""
    H = np.zeros((3, n))
    H[:, 3:6] = np.eye(3)
    return H


# ------------------------------------------------------------------------------------------ update

def update(P, y, H, r, consider=None):
    """EKF update in error coordinates with R = r I: returns (δx, P⁺, S, nis).

    consider: a unit direction w of the error state the update must not estimate (a Schmidt "consider"
    update), or orthonormal directions as the columns of a matrix W: the gain loses its component along
    them, K' = (I − W Wᵀ) K, and P⁺ is the Joseph form of that gain, (I − K'H) P (I − K'H)ᵀ + r K'K'ᵀ, valid
    for any gain, so P⁺ stays the covariance of the error.
    """
    P = _sym(P)
    PHt = P @ H.T
    S = H @ PHt + r * np.eye(len(y))
    K = np.linalg.solve(S, PHt.T).T
    nis = float(y @ np.linalg.solve(S, y))
    if consider is None:
        return K @ y, _sym(P - K @ PHt.T), S, nis
    W = np.asarray(consider, float).reshape(len(P), -1)
    K = K - W @ (W.T @ K)
    A = np.eye(P.shape[0]) - K @ H
    return K @ y, _sym(A @ P @ A.T + r * K @ K.T), S, nis


COS_15_DEG = 0.96592582628906831


def accel_bias_observable(q, v, rest: "RestDetector", excitation, dt, s: BiasEkfSettings):
    """(the new yaw excitation, which b_a axes the accel update may learn): only while the specific force is
    steady, its fast low-pass (the rest detector's, τ_rest) within rest_accel_threshold of the pre-filter v
    (a hand-held move or a climb otherwise enters b_a; vibration averages out of both), and there gravity
    tells a body-fixed b_a from a world-fixed tilt only along the vertical: an axis within 15° of it
    (|R(q)_2i| > cos 15°, as PX4 EKF2 without aiding), every axis while the yaw turns the body, the
    excitation |u·lp(ω)| (u the body's vertical, lp(ω) the detector's) low-passed over accel_tau at least
    accel_bias_yaw_rate (docs/bias_filter.md "Learning b_a where it is observable")."""
    u = rotation(q)[2, :]
    e = excitation + dt / (s.accel_tau + dt) * (abs(float(u @ rest.gyro_lp)) - excitation)
    d = rest.accel_lp - v
    still = float(d @ d) < s.rest_accel_threshold ** 2
    turning = e >= s.accel_bias_yaw_rate
    return e, tuple(bool(still and (turning or abs(u[i]) > COS_15_DEG)) for i in range(3))


def unlearnt_axes(learning) -> list:
    """The error-state directions (n = 9) of the b_a axes ``learning`` leaves out: the consider directions."""
    return [np.eye(9)[6 + i] for i in range(3) if not learning[i]]


def vertical_gyro_bias(q, n) -> np.ndarray:
    """The error-state direction [0, R(q)ᵀ e_z, 0]: the gyro bias about the world vertical, which gravity
    cannot see (docs/bias_filter.md "Observability choices")."""
    w = np.zeros(n)
    w[3:6] = rotation(q)[2]
    return w


def inject(q, bg, ba, dx):
    """q⁺ = normalize(q + ½ [0, δθ] ⊗ q), b⁺ = b + δb."""
    qn = q + 0.5 * quat_mul(np.array([0.0, dx[0], dx[1], dx[2]]), q)
    qn = qn / math.sqrt(float(qn @ qn))
    return qn, bg + dx[3:6], (None if ba is None else ba + dx[6:9])


# -------------------------------------------------------------------------------------------- init

def level_quaternion(acc, yaw) -> np.ndarray:
    """q of the accelerometer's roll/pitch (Z-Y-X) and a yaw."""
    ax, ay, az = acc
    roll, pitch = math.atan2(ay, az), math.atan2(-ax, math.hypot(ay, az))
    cr, sr, cp, sp = math.cos(roll / 2), math.sin(roll / 2), math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return np.array([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy])


def init_state(acc, yaw, s: BiasEkfSettings):
    """q from the accelerometer's roll/pitch and a yaw; P0 = diag(σt², σt², σψ², σbg² I, (σba² I))."""
    q = level_quaternion(acc, yaw)
    d = [s.initial_tilt_sigma ** 2] * 2 + [s.initial_yaw_sigma ** 2] + [s.gyro_bias_sigma ** 2] * 3
    if s.accel_bias:
        d += [s.accel_bias_sigma ** 2] * 3
    return q, np.diag(d)


def relevel(q, v) -> np.ndarray:
    """q with the roll and pitch of the specific force v (init_state's) and its own Z-Y-X yaw: levelling must
    not move the heading (a minimal rotation would, by roll·pitch). Within 0.6° of a vertical body x axis
    (u_y² + u_z² < 1e-4 of |v|², the yaw undefined) q stays."""
    v = np.asarray(v, dtype=float)
    if not float(v[1] * v[1] + v[2] * v[2]) >= 1e-4 * float(v @ v):
        return np.array(q, dtype=float)
    R = rotation(q)
    if not math.hypot(R[0, 0], R[1, 0]) > 0:
        return np.array(q, dtype=float)
    yaw = math.atan2(R[1, 0], R[0, 0])
    return level_quaternion(v, yaw)


LEVEL_CORRELATION = 0.1  # s: the levelling window's disturbances count as one independent sample per 0.1 s


def level_tilt_var(spread2, elapsed, s: BiasEkfSettings) -> float:
    """Tilt variance of the window's mean: the measured spread over its independent samples, plus the
    accelerometer bias the mean cannot tell from a tilt, (σ_ba/g)² (docs/bias_filter.md "Levelling")."""
    g2 = s.gravity * s.gravity
    n_eff = max(elapsed / LEVEL_CORRELATION, 1.0)
    return spread2 / (g2 * n_eff) + s.accel_bias_sigma * s.accel_bias_sigma / g2


def reset_tilt(P, var) -> np.ndarray:
    """P with the tilt rows and columns (δθ_x, δθ_y) replaced: variance var, no correlation."""
    P = P.copy()
    P[0:2, :] = 0.0
    P[:, 0:2] = 0.0
    P[0, 0] = P[1, 1] = var
    return P


def attitude_floor(s: BiasEkfSettings) -> np.ndarray:
    """The gyro-bias model's consider covariance of the unestimated b_a: (σ_ba/g)² on the world x and y
    (an isotropic body b_a is isotropic in the world); 0 when b_a is estimated."""
    f = 0.0 if s.accel_bias else (s.accel_bias_sigma / s.gravity) ** 2
    return np.diag([f, f, 0.0])


NORM_TOL = 1e-12
PIVOT_MIN = 1e-10


def healthy(q, P, norm_tol=NORM_TOL, pivot_min=PIVOT_MIN) -> bool:
    """The C runtime's acceptance test: q unit, P's LDLᵀ pivots d_i ≥ pivot_min · P_ii (P00 > 0)."""
    if not abs(float(q @ q) - 1.0) <= norm_tol:
        return False
    A = _sym(P).copy()
    if not A[0, 0] > 0:
        return False
    for i in range(A.shape[0]):
        d = A[i, i]
        if i > 0 and not d > pivot_min * P[i, i]:
            return False
        A[i + 1:, i + 1:] -= np.outer(A[i + 1:, i], A[i, i + 1:]) / d
    return True


def _vec3(x, name) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.shape != (3,):
        raise ValueError(f"{name} must have shape (3,), got {a.shape}")
    return a


@dataclass
class RestDetector:
    """Low-passed gyro and accelerometer (τ_rest) and how long both deviations stayed below threshold."""
    gyro_lp: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    accel_lp: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    time: float = 0.0
    rest: bool = False

    def gyro(self, w, dt, s: BiasEkfSettings) -> None:
        self.gyro_lp = prefilter_blend(self.gyro_lp, w, dt, s.rest_tau)
        dev = w - self.gyro_lp
        th2 = s.rest_gyro_threshold ** 2
        if float(dev @ dev) >= th2 or float(self.gyro_lp @ self.gyro_lp) >= th2:
            self.time, self.rest = 0.0, False

    def accel(self, a, dt, s: BiasEkfSettings) -> None:
        self.accel_lp = prefilter_blend(self.accel_lp, a, dt, s.rest_tau)
        dev = a - self.accel_lp
        if float(dev @ dev) >= s.rest_accel_threshold ** 2:
            self.time, self.rest = 0.0, False
        else:
            if self.time < s.rest_time:  # saturates: a float sum of dt would stall after hours
                self.time += dt
            self.rest = self.rest or self.time >= s.rest_time


class BiasEkf:
    """Stateful bias-aware filter with the C runtime's validation semantics (as ``ekf.Ekf``).

    Any non-OK status leaves the state unchanged. Counters: n_dynamic (accel updates with the dynamic
    flag), n_rest_updates (zero-rate updates), n_accel_rejected_gate, n_heading_rejected_gate.
    """

    def __init__(self, settings: BiasEkfSettings | None = None):
        self._s = dataclasses.replace(settings or BiasEkfSettings()).validate()
        self.initialized = False
        self.q = np.array([1.0, 0.0, 0.0, 0.0])
        self.bg = np.zeros(3)
        self.ba = np.zeros(3) if self._s.accel_bias else None
        self.P = np.zeros((self._s.n, self._s.n))
        self._reset_aux(np.zeros(3))

    def _reset_aux(self, acc) -> None:
        self.v = np.array(acc, dtype=float)
        self.a_prev = np.array(acc, dtype=float)  # the last bias-corrected accel sample
        # (rad/s)² per axis; the last two gyro samples since init and how many there are (up to 2)
        self.gyro_spread2, self.w_prev, self.w_prev2, self.n_w = 0.0, np.zeros(3), np.zeros(3), 0
        self.spread2 = 0.0  # (m/s²)² per axis: the accelerometer's sample-to-sample spread, which R_a adds
        # with b_a: |yaw rate| low-passed over accel_tau (rad/s), and the axes the last accel update learnt
        self.yaw_excitation, self.accel_bias_learning = 0.0, (False, False, False)
        # the levelling window: samples averaged (0: done), seconds elapsed, sum of their d²/3
        self.level_n, self.level_elapsed, self.level_sum2 = (1 if self._s.level_time > 0 else 0), 0.0, 0.0
        self.rest_detector = RestDetector(accel_lp=np.array(acc, dtype=float))
        self.last_dt = 0.0
        self.dynamic = False
        self.n_dynamic = self.n_rest_updates = self.n_accel_rejected_gate = self.n_heading_rejected_gate = 0
        self.last_accel_nis = self.last_heading_nis = None
        self.last_accel_innovation = self.last_heading_innovation = None  # (y, S, nis)

    @property
    def settings(self) -> BiasEkfSettings:
        return dataclasses.replace(self._s)

    @property
    def levelling(self) -> bool:
        return self.level_n > 0

    @property
    def rest(self) -> bool:
        return self.rest_detector.rest

    def attitude_covariance(self) -> np.ndarray:
        """The covariance of the world-frame rotation-vector error δθ: P's block, plus for the gyro-bias model
        the tilt a constant unestimated b_a leaves, (σ_ba/g)² on x and y (it tilts every gravity update
        alike; docs/bias_filter.md "Levelling and the measured spread")."""
        return self.P[0:3, 0:3] + attitude_floor(self._s)

    def sigma(self) -> np.ndarray:
        """Standard deviations of the world-frame rotation-vector error δθ (attitude_covariance)."""
        return np.sqrt(np.diag(self.attitude_covariance()))

    def _check_accel(self, a) -> Status:
        if np.any(np.abs(a) > self._s.accel_max):
            return Status.ERR_RANGE
        return Status.ERR_ZERO_ACCEL if np.all(a == 0) else Status.OK

    def init(self, acc, yaw: float = 0.0, keep_biases: bool = False) -> Status:
        """(Re)start from an accelerometer sample and a yaw; keep_biases restarts with the learned biases
        (and their variances, their correlations with the attitude dropped)."""
        a = _vec3(acc, "acc")
        if not finite(a, yaw):
            return Status.ERR_NONFINITE
        st = self._check_accel(a)
        if st != Status.OK:
            return st
        q, P = init_state(a, float(yaw), self._s)
        if keep_biases and self.initialized:
            P[3:, 3:] = self.P[3:, 3:]
        else:
            self.bg = np.zeros(3)
            self.ba = np.zeros(3) if self._s.accel_bias else None
        self.q, self.P, self.initialized = q, P, True
        self._reset_aux(a - (0 if self.ba is None else self.ba))
        return Status.OK

    def predict(self, gyro, dt) -> Status:
        w = _vec3(gyro, "gyro")
        dt = float(dt)
        status = predict_check(w, dt, self._s, self.initialized)
        if status != Status.OK:
            return status
        s = self._s
        rest = dataclasses.replace(self.rest_detector)
        rest.gyro(w - self.bg, dt, s)
        q, bg, ba, P = self.q, self.bg, self.ba, self.P
        if rest.rest:  # still: the gyro reads its bias (the zero-rate update)
            dx, P, _, _ = update(P, w - bg, H_zero_rate(s.n), s.rest_sigma ** 2, self._unlearnt())
            q, bg, ba = inject(q, bg, ba, dx)
            if not (finite(q, bg, P) and healthy(q, P)):
                return Status.ERR_NUMERIC
        q, P, dq = predict(q, bg, P, w, dt, s, self.gyro_spread2)
        if not (finite(q, P) and healthy(q, P)):
            return Status.ERR_NUMERIC
        self.q, self.bg, self.ba, self.P = q, bg, ba, P
        if self.n_w >= 2:  # the second difference: white noise σ² per axis gives 18σ², a turn's rate ramp 0
            e = w - 2.0 * self.w_prev + self.w_prev2
            self.gyro_spread2 += dt / (s.spread_tau + dt) * (float(e @ e) / 18.0 - self.gyro_spread2)
        self.w_prev2, self.w_prev, self.n_w = self.w_prev, w, min(self.n_w + 1, 2)
        self.v, self.last_dt, self.rest_detector = prefilter_rotate(self.v, dq), dt, rest
        self.n_rest_updates += int(rest.rest)
        return Status.OK

    def update_accel(self, acc) -> Status:
        a = _vec3(acc, "acc")
        if not self.initialized:
            return Status.ERR_NOT_INITIALIZED
        if not finite(a):
            return Status.ERR_NONFINITE
        st = self._check_accel(a)
        if st != Status.OK:
            return st
        s = self._s
        dt = self.last_dt if self.last_dt > 0 else 1e-3
        a_c = a if self.ba is None else a - self.ba
        rest = dataclasses.replace(self.rest_detector)
        rest.accel(a_c, dt, s)
        if self.level_n > 0:
            return self._level(a_c, dt, rest)
        v = prefilter_blend(self.v, a_c, dt, s.accel_tau)
        d2 = float((a_c - v) @ (a_c - v))
        sustained = math.sqrt(float(v @ v)) - s.gravity  # what the pre-filter did not average out
        r = (s.accel_sigma ** 2 + self.spread2) * (1.0 + sustained ** 2 / s.dynamic_sigma ** 2)
        y = v - h_gravity(self.q, None, s.gravity)  # z − h: the b_a in z = v + b_a and in h cancel
        consider, learning = [vertical_gyro_bias(self.q, s.n)], None
        if self.ba is not None:
            excitation, learning = accel_bias_observable(self.q, self.v, rest, self.yaw_excitation, dt, s)
            consider += unlearnt_axes(learning)
        st = self._apply("accel", y, H_gravity(self.q, s.gravity, s.n), r, s.accel_innovation_gate,
                         consider=np.column_stack(consider))
        if st in (Status.OK, Status.REJECTED_GATE):  # the pre-filter and the detector move on either way
            if learning is not None:
                self.yaw_excitation, self.accel_bias_learning = excitation, learning
            self.v, self.rest_detector, self.dynamic = v, rest, d2 > s.dynamic_threshold ** 2
            self.n_dynamic += int(self.dynamic)
            e = a_c - self.a_prev  # white noise σ² per axis gives E|e|² = 6σ²; a smooth motion almost 0
            self.spread2 += dt / (s.spread_tau + dt) * (float(e @ e) / 6.0 - self.spread2)
            self.a_prev = a_c
        return st

    def _level(self, a_c, dt, rest) -> Status:
        """A sample of the levelling window: v the running mean of the bias-corrected specific force in the
        gyro-propagated frame, q re-levelled onto it, the tilt's variance from the spread measured."""
        s, n = self._s, self.level_n + 1
        v = self.v + (a_c - self.v) / n
        d = a_c - v
        sum2, elapsed = self.level_sum2 + float(d @ d) / 3.0, self.level_elapsed + dt
        q = relevel(self.q, v)
        P = reset_tilt(self.P, level_tilt_var(sum2 / n, elapsed, s))
        if not (finite(q, v, P) and healthy(q, P)):
            return Status.ERR_NUMERIC
        self.q, self.P, self.v, self.rest_detector, self.a_prev = q, P, v, rest, a_c
        self.level_sum2, self.level_elapsed = sum2, elapsed
        if elapsed + 0.5 * dt >= s.level_time:  # done at the sample nearest level_time (as the C: its float
            # sum of dt must end where this one does); the pre-filter goes on from the mean, R_a from its spread
            self.level_n, self.spread2 = 0, sum2 / n
        else:
            self.level_n = n
        return Status.OK

    def update_heading(self, yaw, sigma=None) -> Status:
        sigma = self._s.heading_sigma if sigma is None else float(sigma)
        if not self.initialized:
            return Status.ERR_NOT_INITIALIZED
        if not (math.isfinite(yaw) and math.isfinite(sigma)):
            return Status.ERR_NONFINITE
        if sigma <= 0:
            return Status.ERR_RANGE
        y = np.array([math.cos(yaw), math.sin(yaw)]) - h_heading(self.q, "full")
        return self._apply("heading", y, H_heading_error(self.q, self._s.n), sigma ** 2,
                           self._s.heading_innovation_gate, self._unlearnt())

    def _unlearnt(self):
        """The b_a axes the last accel update did not learn, as consider directions (None: every axis
        learnt, or no b_a): no other update learns them either (accel_bias_observable)."""
        if self.ba is None or all(self.accel_bias_learning):
            return None
        return np.column_stack(unlearnt_axes(self.accel_bias_learning))

    def _apply(self, kind, y, H, r, gate, consider=None) -> Status:
        """An update: record its NIS, apply the χ² gate, commit if the result is healthy (as the C)."""
        dx, P, S, nis = update(self.P, y, H, r, consider)
        if not finite(dx, P, S, nis):
            return Status.ERR_NUMERIC
        q, bg, ba = inject(self.q, self.bg, self.ba, dx)
        if not finite(q, bg, P):
            return Status.ERR_NUMERIC
        if gate > 0 and nis > gate:
            self._record(kind, y, S, nis)
            setattr(self, f"n_{kind}_rejected_gate", getattr(self, f"n_{kind}_rejected_gate") + 1)
            return Status.REJECTED_GATE
        if not healthy(q, P):
            return Status.ERR_NUMERIC
        self._record(kind, y, S, nis)
        self.q, self.bg, self.ba, self.P = q, bg, ba, P
        return Status.OK

    def _record(self, kind, y, S, nis) -> None:
        """The innovation in the axes the C kernels report it in (equal NIS; see model/bias_ekf.py): the
        accelerometer's in world axes for the gyro-bias model, in body axes (as computed) with b_a; the
        heading's (tangent, radial) to the predicted heading."""
        if kind == "accel":
            T = np.eye(3) if self.ba is not None else rotation(self.q)
        else:
            h = h_heading(self.q, "full")
            T = np.array([[-h[1], h[0]], [h[0], h[1]]])
        setattr(self, f"last_{kind}_innovation", (T @ y, T @ S @ T.T, nis))
        setattr(self, f"last_{kind}_nis", nis)

    def get_state(self) -> dict:
        return {"q": self.q.copy(), "bg": self.bg.copy(), "ba": None if self.ba is None else self.ba.copy(),
                "P": self.P.copy(), "v": self.v.copy(), "rest": dataclasses.replace(self.rest_detector),
                "last_dt": self.last_dt, "dynamic": self.dynamic, "initialized": self.initialized,
                "spread2": self.spread2, "a_prev": self.a_prev.copy(), "gyro_spread2": self.gyro_spread2,
                "w_prev": self.w_prev.copy(), "w_prev2": self.w_prev2.copy(), "n_w": self.n_w, "level": (self.level_n, self.level_elapsed, self.level_sum2),
                "yaw_excitation": self.yaw_excitation, "accel_bias_learning": self.accel_bias_learning}

    def set_state(self, st: dict) -> None:
        self.q, self.bg, self.P, self.v = st["q"].copy(), st["bg"].copy(), st["P"].copy(), st["v"].copy()
        self.ba = None if st["ba"] is None else st["ba"].copy()
        self.rest_detector = dataclasses.replace(st["rest"])
        self.last_dt, self.dynamic, self.initialized = st["last_dt"], st["dynamic"], st["initialized"]
        self.spread2, self.a_prev = st.get("spread2", 0.0), st.get("a_prev", self.v).copy()
        self.gyro_spread2, self.w_prev = st.get("gyro_spread2", 0.0), st.get("w_prev", np.zeros(3)).copy()
        self.w_prev2, self.n_w = st.get("w_prev2", np.zeros(3)).copy(), st.get("n_w", 0)
        self.level_n, self.level_elapsed, self.level_sum2 = st.get("level", (0, 0.0, 0.0))
        self.yaw_excitation = st.get("yaw_excitation", 0.0)  # absent: 0, as the C's set_state
        self.accel_bias_learning = st.get("accel_bias_learning", (False, False, False))
