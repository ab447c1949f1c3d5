"""Independent numpy reference of the paper's quaternion EKF (Araguás et al. 2014, Sec. 4.2).

The generated C is cross-checked against it, so it imports nothing from ``hoverfuse.model`` or ``codegen``
and derives every Jacobian by hand. It computes README "The filter" step by step on the 4×4 P; the
derivations and the paper's Appendix A errata are in docs/filter.md.
"""
from __future__ import annotations

import dataclasses
import enum
import math
from dataclasses import dataclass

import numpy as np

from hoverfuse.pyref.reference import quaternion as quat

__all__ = [
    "Status", "EkfSettings", "Ekf", "pack_upper", "unpack_upper", "symmetrize_upper",
    "transition_matrix", "noise_jacobian", "predict", "h_accel", "H_accel", "h_heading", "H_heading",
    "update", "update_accel", "update_heading", "init_state", "h_accel_paper", "H_accel_paper",
    "carry_covariance", "right_product_matrix", "tangent_basis", "error_covariance", "healthy",
    "paper_H_accel_printed", "paper_H_heading_printed",
]

_IU = np.triu_indices(4)  # row by row: P00 P01 P02 P03 P11 P12 P13 P22 P23 P33
# Variance of P along q (see README "The filter"): no measurement sees ‖q‖ (H q = 0), updates carry it
# and each prediction re-imposes it, so it never changes the estimate; it keeps P positive definite.
NORM_VAR = 1e-6


class Status(enum.IntEnum):
    """Return codes; the C runtime uses the same numbers."""
    OK = 0
    ERR_ARG = 1
    ERR_NOT_INITIALIZED = 2
    ERR_NONFINITE = 3
    ERR_DT = 4
    ERR_RANGE = 5
    ERR_ZERO_ACCEL = 6
    ERR_NUMERIC = 7
    SKIPPED_DYNAMIC = 8
    REJECTED_GATE = 9


# ----------------------------------------------------------------------------------------- helpers

def _arr(x, shape: tuple, name: str) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {a.shape}")
    return a


def pack_upper(P) -> np.ndarray:
    """The 10 upper-triangle entries of a 4×4 P, row by row (the C storage order)."""
    return _arr(P, (4, 4), "P")[_IU].copy()


def unpack_upper(p10) -> np.ndarray:
    """The symmetric 4×4 matrix whose upper triangle is p10 (inverse of pack_upper)."""
    p10 = _arr(p10, (10,), "p10")
    P = np.zeros((4, 4))
    P[_IU] = p10
    return np.triu(P) + np.triu(P, 1).T


def symmetrize_upper(P) -> np.ndarray:
    """triu(P) + triu(P, 1)ᵀ: only the upper triangle counts, as in the C (bit-exactly symmetric).

    Every P a step takes or returns goes through this, so the reference and the C read the same numbers."""
    P = _arr(P, (4, 4), "P")
    return np.triu(P) + np.triu(P, 1).T


# --------------------------------------------------------------------------------------- predict

_SINC_SERIES_BELOW = 1e-4  # s(θ): next Taylor term θ⁶/5040 < 2e-28
_U_SERIES_BELOW = 0.1      # u(θ): closed form loses ~3ε/θ² relative; series truncation < 1e-18 here


def _sinc(theta: float) -> float:
    """s(θ) = sin θ / θ, smooth through 0."""
    if theta < _SINC_SERIES_BELOW:
        t2 = theta * theta
        return 1.0 - t2 / 6.0 + t2 * t2 / 120.0
    return math.sin(theta) / theta


def _u(theta: float) -> float:
    """u(θ) = s'(θ)/θ = (θ cos θ − sin θ)/θ³ = Σ_{k≥1} (−1)^k 2k/(2k+1)! θ^(2k−2)."""
    if theta < _U_SERIES_BELOW:
        t2 = theta * theta
        # k = 1..6: −1/3, 1/30, −1/840, 1/45360, −1/3991680, 1/518918400
        return -1.0 / 3.0 + t2 * (1.0 / 30.0 + t2 * (-1.0 / 840.0 + t2 * (
            1.0 / 45360.0 + t2 * (-1.0 / 3991680.0 + t2 / 518918400.0))))
    return (theta * math.cos(theta) - math.sin(theta)) / theta ** 3


def _theta(w: np.ndarray, dt: float) -> float:
    return math.sqrt(float(w @ w)) * dt / 2.0


def transition_matrix(w, dt, exact: bool = False) -> np.ndarray:
    """F(ω, Δt): I + ½Ω(ω)Δt (Eq. 24), or exact Eq. 20 written as cos θ I + (Δt/2) s(θ) Ω(ω)."""
    w = _arr(w, (3,), "w")
    dt = float(dt)
    Om = quat.omega(w)
    if not exact:
        return np.eye(4) + 0.5 * dt * Om
    theta = _theta(w, dt)
    return math.cos(theta) * np.eye(4) + (0.5 * dt * _sinc(theta)) * Om


def noise_jacobian(q, w, dt, exact: bool = False) -> np.ndarray:
    """G = ∂(F(ω)q)/∂ω (4×3) at q: ½Δt Ξ(q), or the exact transition's (docs/filter.md)."""
    q = _arr(q, (4,), "q")
    w = _arr(w, (3,), "w")
    dt = float(dt)
    X = quat.xi(q)
    h = 0.5 * dt
    if not exact:
        return h * X
    theta = _theta(w, dt)
    s = _sinc(theta)
    u = _u(theta)
    return h * (s * X + (h * h * u) * np.outer(X @ w, w) - (h * s) * np.outer(q, w))


def predict(q, P, w, dt, gyro_var, exact: bool = False):
    """One time update; returns (q⁻, P⁻).  Q = σω² G Gᵀ with G at the prior q (README)."""
    q = _arr(q, (4,), "q")
    P = symmetrize_upper(P)
    w = _arr(w, (3,), "w")
    F = transition_matrix(w, dt, exact)
    G = noise_jacobian(q, w, dt, exact)
    q_raw = F @ q
    qn = quat.normalize(q_raw)
    # J P Jᵀ + NORM_VAR q̂q̂ᵀ, J = (I − q̂q̂ᵀ)/‖Fq‖: the errors scale with the normalization, and the
    # (unobservable) variance along q is re-imposed so float rounding cannot erode it
    J = (np.eye(4) - np.outer(qn, qn)) / math.sqrt(float(q_raw @ q_raw))
    Pn = J @ (F @ P @ F.T + float(gyro_var) * (G @ G.T)) @ J.T + NORM_VAR * np.outer(qn, qn)
    return qn, symmetrize_upper(Pn)


# ----------------------------------------------------------------------------------- measurements

def h_accel_paper(q, g) -> np.ndarray:
    """Eq. 26: gravity [0, 0, g] seen in the body frame, R(q)ᵀ[0, 0, g] (for unit q)."""
    q0, q1, q2, q3 = _arr(q, (4,), "q")
    return float(g) * np.array([
        2 * (q1 * q3 - q0 * q2),
        2 * (q2 * q3 + q0 * q1),
        q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3,
    ])


def H_accel_paper(q, g) -> np.ndarray:
    """∂(Eq. 26)/∂q (3×4): g times the matrix printed as Eq. 38."""
    q0, q1, q2, q3 = _arr(q, (4,), "q")
    return 2.0 * float(g) * np.array([
        [-q2, q3, -q0, q1],
        [q1, q0, q3, q2],
        [q0, -q1, -q2, q3],
    ])


def h_accel(q, g) -> np.ndarray:
    """The filter's accelerometer model: Eq. 26 / ‖q‖², equal on unit q but blind to ‖q‖ (H q = 0).

    Eq. 26 is homogeneous of degree 2, so with it the accelerometer's magnitude error would correct the
    quaternion's norm, and through any norm–yaw correlation, the (unobservable) yaw.
    """
    q = _arr(q, (4,), "q")
    return h_accel_paper(q, g) / float(q @ q)


def H_accel(q, g) -> np.ndarray:
    """∂(h_a/‖q‖²)/∂q = H_a/‖q‖² − 2 h_a qᵀ/‖q‖⁴, with h_a, H_a of Eq. 26 / Eq. 38."""
    q = _arr(q, (4,), "q")
    n2 = float(q @ q)
    return H_accel_paper(q, g) / n2 - 2.0 * np.outer(h_accel_paper(q, g), q) / (n2 * n2)


def _heading_parts(q):
    q0, q1, q2, q3 = _arr(q, (4,), "q")
    c = q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3
    s = 2 * (q0 * q3 + q1 * q2)
    J = 2.0 * np.array([[q0, q1, -q2, -q3], [q3, q2, q1, q0]])  # ∂(c, s)/∂q
    return c, s, J


def _paper_sign(c: float) -> float:
    # Eq. 31 is [1, γ]/√(1+γ²) = sign(c)·[c, s]/n; at c = 0 (γ = ±∞) it is undefined.
    return math.copysign(1.0, c) if c != 0 else math.nan


def _check_model(model: str) -> None:
    if model not in ("full", "paper"):
        raise ValueError(f"heading model must be 'full' or 'paper', got {model!r}")


def h_heading(q, model: str = "full") -> np.ndarray:
    """Predicted [cos ψ, sin ψ]: [c, s]/‖(c, s)‖ ("full"), or Eq. 31 ("paper", |ψ| < π/2 only)."""
    _check_model(model)
    c, s, _ = _heading_parts(q)
    with np.errstate(invalid="ignore", divide="ignore"):
        h = np.array([c, s]) / math.hypot(c, s) if (c or s) else np.full(2, np.nan)
    return h if model == "full" else _paper_sign(c) * h


def H_heading(q, model: str = "full") -> np.ndarray:
    """∂h_h/∂q (2×4): (I − hhᵀ) J / n for "full"; sign(c) times that for "paper" (docs/filter.md)."""
    _check_model(model)
    c, s, J = _heading_parts(q)
    n = math.hypot(c, s)
    if n == 0:
        return np.full((2, 4), np.nan)
    h = np.array([c, s]) / n
    H = (np.eye(2) - np.outer(h, h)) @ J / n
    return H if model == "full" else _paper_sign(c) * H


# ----------------------------------------------------------------------------------------- update

def update(q, P, z, h, H, R):
    """Eq. 34–36 at the incoming q; returns (q⁺, P⁺, y, S, nis).

    h and H are the predicted measurement and its Jacobian at q (arrays, or callables of q).
    A singular S raises numpy.linalg.LinAlgError.
    """
    q = _arr(q, (4,), "q")
    P = symmetrize_upper(P)
    z = np.asarray(z, dtype=float)
    if z.ndim != 1:
        raise ValueError(f"z must be a vector, got shape {z.shape}")
    m = z.shape[0]
    h = _arr(h(q) if callable(h) else h, (m,), "h")
    H = _arr(H(q) if callable(H) else H, (m, 4), "H")
    R = _arr(R, (m, m), "R")
    y = z - h
    PHt = P @ H.T
    S = H @ PHt + R
    K = np.linalg.solve(S.T, PHt.T).T  # K = P Hᵀ S⁻¹
    nis = float(y @ np.linalg.solve(S, y))
    qn = quat.normalize(q + K @ y)
    Pn = carry_covariance(q, qn, symmetrize_upper((np.eye(4) - K @ H) @ P))
    return qn, symmetrize_upper(Pn), y, S, nis


def right_product_matrix(d) -> np.ndarray:
    """The matrix of v ↦ v ⊗ d."""
    d0, d1, d2, d3 = d
    return np.array([[d0, -d1, -d2, -d3], [d1, d0, d3, -d2], [d2, -d3, d0, d1], [d3, d2, -d1, d0]])


def carry_covariance(q, q_new, P) -> np.ndarray:
    """P of an update made at unit q, re-expressed at the unit result q_new: T P Tᵀ, T = (v ↦ v ⊗ q*⊗q_new).

    T maps q to q_new and every world-frame error direction v ⊗ q to v ⊗ q_new, so the yaw variance stays
    along the yaw direction of the new state instead of leaking into what the accelerometer sees.
    """
    T = right_product_matrix(quat.multiply(quat.conjugate(q), q_new))
    return T @ P @ T.T


def update_accel(q, P, a, accel_var, g):
    """Accelerometer update (z = a, R = σa² I₃); returns (q⁺, P⁺, y, S, nis)."""
    a = _arr(a, (3,), "a")
    return update(q, P, a, h_accel(q, g), H_accel(q, g), float(accel_var) * np.eye(3))


def update_heading(q, P, yaw, heading_var, model: str = "full"):
    """Heading update (z = [cos ψ, sin ψ], R = σh² I₂); returns (q⁺, P⁺, y, S, nis)."""
    yaw = float(yaw)
    z = np.array([math.cos(yaw), math.sin(yaw)])
    return update(q, P, z, h_heading(q, model), H_heading(q, model), float(heading_var) * np.eye(2))


# ------------------------------------------------------------------------------------------- init

def init_state(acc, yaw0, tilt_sigma, yaw_sigma):
    """q from the accelerometer's roll/pitch and a given yaw; P0 = ¼Ξ diag(σt²,σt²,σψ²) Ξᵀ + NORM_VAR qqᵀ.

    ¼Ξ Σ Ξᵀ is the covariance of δq = ½ q⊗[0, δθ] for small body-frame angle errors δθ; the
    NORM_VAR qqᵀ term keeps P full rank along q itself.
    """
    ax, ay, az = _arr(acc, (3,), "acc")
    roll = math.atan2(ay, az)
    pitch = math.atan2(-ax, math.hypot(ay, az))
    q = quat.from_euler(roll, pitch, float(yaw0))
    X = quat.xi(q)
    t2, y2 = float(tilt_sigma) ** 2, float(yaw_sigma) ** 2
    P = 0.25 * (X @ np.diag([t2, t2, y2]) @ X.T) + NORM_VAR * np.outer(q, q)
    return q, symmetrize_upper(P)


# ------------------------------------------------------------------------------ Appendix A (printed)

def paper_H_accel_printed(q) -> np.ndarray:
    """Eq. 38 exactly as printed (no factor g, although Eq. 26 has one)."""
    q0, q1, q2, q3 = _arr(q, (4,), "q")
    return np.array([
        [-2 * q2, 2 * q3, -2 * q0, 2 * q1],
        [2 * q1, 2 * q0, 2 * q3, 2 * q2],
        [2 * q0, -2 * q1, -2 * q2, 2 * q3],
    ])


def paper_H_heading_printed(q, corrected: bool = False) -> np.ndarray:
    """Eqs. 39–51 transcribed literally (2×4).  corrected=True repairs the two misprints
    (docs/filter.md, "Appendix A errata"): Eq. 46's "4q1(q1q2)" -> 4q1(q0q3 + q1q2) and Eq. 48's
    "8q0(q0q3+)" -> 8q0(q0q3 + q1q2)."""
    q0, q1, q2, q3 = _arr(q, (4,), "q")
    N = q0 * q3 + q1 * q2                       # (q0q3 + q1q2)
    D = -q3 ** 2 - q2 ** 2 + q1 ** 2 + q0 ** 2  # (−q3² − q2² + q1² + q0²)
    W = 4 * N ** 2 / D ** 2 + 1                 # (4(q0q3+q1q2)²/(…)² + 1)
    den = 2 * W ** 1.5
    h11 = -(8 * q3 * N / D ** 2 - 16 * q0 * N ** 2 / D ** 3) / den   # Eq. 40
    h12 = -(8 * q2 * N / D ** 2 - 16 * q1 * N ** 2 / D ** 3) / den   # Eq. 41
    h13 = -(8 * q1 * N / D ** 2 + 16 * q2 * N ** 2 / D ** 3) / den   # Eq. 42
    h14 = -(8 * q0 * N / D ** 2 + 16 * q3 * N ** 2 / D ** 3) / den   # Eq. 43
    d1 = D * math.sqrt(W)                                            # Eq. 49
    d2 = D ** 2 * math.sqrt(W)                                       # Eq. 50
    d3 = D * W ** 1.5                                                # Eq. 51
    h21 = 2 * q3 / d1 - 4 * q0 * N / d2 - N * (8 * q3 * N / D ** 2 - 16 * q0 * N ** 2 / D ** 3) / d3  # 45
    n46 = N if corrected else q1 * q2            # printed: 4q1(q1q2)
    h22 = 2 * q2 / d1 - 4 * q1 * n46 / d2 - N * (8 * q2 * N / D ** 2 - 16 * q1 * N ** 2 / D ** 3) / d3  # 46
    h23 = 2 * q1 / d1 + 4 * q2 * N / d2 - N * (8 * q1 * N / D ** 2 + 16 * q2 * N ** 2 / D ** 3) / d3  # 47
    n48 = N if corrected else q0 * q3            # printed: 8q0(q0q3+)
    h24 = 2 * q0 / d1 + 4 * q3 * N / d2 - N * (8 * q0 * n48 / D ** 2 + 16 * q3 * N ** 2 / D ** 3) / d3  # 48
    return np.array([[h11, h12, h13, h14], [h21, h22, h23, h24]])


# ------------------------------------------------------------------------------------- the filter

@dataclass
class EkfSettings:
    """Noise model, limits and options of the filter (same meaning as the C runtime's settings)."""
    gyro_noise_density: float = 1.7e-4   # rad/s/√Hz; gyro_var = density²/Δt when gyro_sigma is None
    gyro_sigma: float | None = None      # rad/s per sample; gyro_var = σ² (overrides the density)
    accel_sigma: float = 0.5             # m/s² per sample
    heading_sigma: float = 0.05          # rad
    gravity: float = 9.81                # m/s²
    initial_tilt_sigma: float = 0.05     # rad
    initial_yaw_sigma: float = 0.05      # rad
    dt_max: float = 0.1                  # s
    gyro_max: float = 35.0               # rad/s, per axis
    accel_max: float = 160.0             # m/s², per axis
    transition: str = "linear"           # "linear" (Eq. 24) or "exact" (Eq. 20)
    heading_model: str = "full"          # "full" or "paper" (Eq. 31)
    accel_norm_gate: float = 0.0         # >0: skip accel updates with |‖a‖/g − 1| > gate
    accel_innovation_gate: float = 0.0   # >0: reject accel updates with nis > gate
    heading_innovation_gate: float = 0.0  # >0: reject heading updates with nis > gate

    def validate(self) -> "EkfSettings":
        """Raise ValueError for settings that make no sense; returns self."""
        def positive(name):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
                raise ValueError(f"{name} must be a finite number > 0, got {v!r}")

        def non_negative(name):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")

        for name in ("gyro_noise_density", "accel_sigma", "heading_sigma", "gravity", "initial_tilt_sigma",
                     "initial_yaw_sigma", "dt_max", "gyro_max", "accel_max"):
            positive(name)
        if self.gyro_sigma is not None:
            positive("gyro_sigma")
        for name in ("accel_norm_gate", "accel_innovation_gate", "heading_innovation_gate"):
            non_negative(name)
        if self.transition not in ("linear", "exact"):
            raise ValueError(f"transition must be 'linear' or 'exact', got {self.transition!r}")
        _check_model(self.heading_model)
        return self


NORM_TOL = 1e-12   # |q·q − 1| accepted after a step (the C double build's threshold)
PIVOT_MIN = 1e-10  # smallest LDLᵀ pivot of Σ relative to its diagonal entry


def tangent_basis(q) -> np.ndarray:
    """E(q) = [e1 ⊗ q, e2 ⊗ q, e3 ⊗ q] (4×3): q + E δ is q turned by the world-frame rotation 2δ."""
    return np.stack([quat.multiply(e, q) for e in np.eye(4)[1:]], axis=1)


def error_covariance(q, P) -> np.ndarray:
    """Σ = E(q)ᵀ P E(q): the covariance of world-frame attitude errors δ (see tangent_basis), the part
    of P that the C runtime stores (P = E Σ Eᵀ + NORM_VAR q qᵀ for a unit q)."""
    E = tangent_basis(q)
    return E.T @ P @ E


def healthy(q, P) -> bool:
    """The C runtime's acceptance test of a step's result: q unit and Σ (error_covariance) safely
    positive definite: Σ00 > 0 and every further LDLᵀ pivot d_i (the variance of error i not explained
    by the errors before it) at least PIVOT_MIN·Σ_ii.
    """
    if not abs(float(q @ q) - 1.0) <= NORM_TOL:
        return False
    S = error_covariance(q, P)
    A = S.copy()
    if not A[0, 0] > 0:
        return False
    for i in range(3):
        d = A[i, i]
        if i > 0 and not d > PIVOT_MIN * S[i, i]:
            return False
        A[i + 1:, i + 1:] -= np.outer(A[i + 1:, i], A[i, i + 1:]) / d
    return True


def finite(*xs) -> bool:
    return all(bool(np.all(np.isfinite(x))) for x in xs)


def predict_check(w: np.ndarray, dt: float, settings, initialized: bool) -> Status:
    """A prediction's arguments, checked in the C runtimes' order; OK when they are valid."""
    if not initialized:
        return Status.ERR_NOT_INITIALIZED
    if not finite(w, dt):
        return Status.ERR_NONFINITE
    if dt <= 0 or dt > settings.dt_max:
        return Status.ERR_DT
    if np.any(np.abs(w) > settings.gyro_max):
        return Status.ERR_RANGE
    return Status.OK


class Ekf:
    """Stateful filter with the C runtime's validation semantics.

    Order of checks (as in the C): not initialized → non-finite argument → dt → range → zero accel →
    dynamic skip → compute → non-finite result (ERR_NUMERIC) → innovation gate.  Any non-OK status
    leaves q and P bit-identical.  Wrong argument shapes are Python bugs and raise ValueError first.
    "last_*" diagnostics are recorded on OK and on REJECTED_GATE (None before the first update).
    """

    def __init__(self, settings: EkfSettings | None = None):
        self._settings = dataclasses.replace(settings or EkfSettings()).validate()
        self._q = np.array([1.0, 0.0, 0.0, 0.0])
        self._P = np.zeros((4, 4))
        self._initialized = False
        self._reset_diagnostics()

    def _reset_diagnostics(self) -> None:
        self.last_accel_innovation = None
        self.last_accel_innovation_cov = None
        self.last_accel_nis = None
        self.last_heading_innovation = None
        self.last_heading_innovation_cov = None
        self.last_heading_nis = None
        self.n_accel_skipped_dynamic = 0
        self.n_accel_rejected_gate = 0
        self.n_heading_rejected_gate = 0

    # --- properties
    @property
    def settings(self) -> EkfSettings:
        return dataclasses.replace(self._settings)

    @property
    def q(self) -> np.ndarray:
        return self._q.copy()

    @property
    def P(self) -> np.ndarray:
        return self._P.copy()

    @property
    def euler(self):
        return quat.to_euler(self._q)

    @property
    def initialized(self) -> bool:
        return self._initialized

    # --- checks shared by init and update_accel
    def _check_accel(self, a: np.ndarray) -> Status:
        if np.any(np.abs(a) > self._settings.accel_max):
            return Status.ERR_RANGE
        if np.all(a == 0):
            return Status.ERR_ZERO_ACCEL
        return Status.OK

    def _commit(self, q, P) -> Status:
        if not finite(q, P) or not healthy(q, P):
            return Status.ERR_NUMERIC
        self._q, self._P = q, P
        return Status.OK

    # --- filter steps
    def init(self, acc, yaw: float = 0.0) -> Status:
        """(Re)start from an accelerometer sample and a yaw; resets counters and diagnostics on OK."""
        a = _arr(acc, (3,), "acc")
        yaw = float(yaw)
        if not finite(a, yaw):
            return Status.ERR_NONFINITE
        st = self._check_accel(a)
        if st != Status.OK:
            return st
        s = self._settings
        with np.errstate(all="ignore"):
            q, P = init_state(a, yaw, s.initial_tilt_sigma, s.initial_yaw_sigma)
        if not finite(q, P):
            return Status.ERR_NUMERIC
        self._q, self._P, self._initialized = q, P, True
        self._reset_diagnostics()
        return Status.OK

    def predict(self, gyro, dt) -> Status:
        w = _arr(gyro, (3,), "gyro")
        dt = float(dt)
        status = predict_check(w, dt, self._settings, self._initialized)
        if status != Status.OK:
            return status
        s = self._settings
        gyro_var = s.gyro_sigma ** 2 if s.gyro_sigma is not None else s.gyro_noise_density ** 2 / dt
        with np.errstate(all="ignore"):
            q, P = predict(self._q, self._P, w, dt, gyro_var, exact=(s.transition == "exact"))
        return self._commit(q, P)

    def update_accel(self, acc) -> Status:
        a = _arr(acc, (3,), "acc")
        if not self._initialized:
            return Status.ERR_NOT_INITIALIZED
        if not finite(a):
            return Status.ERR_NONFINITE
        st = self._check_accel(a)
        if st != Status.OK:
            return st
        s = self._settings
        if s.accel_norm_gate > 0 and abs(float(np.linalg.norm(a)) / s.gravity - 1.0) > s.accel_norm_gate:
            self.n_accel_skipped_dynamic += 1
            return Status.SKIPPED_DYNAMIC
        return self._apply_update("accel", s.accel_innovation_gate,
                                  lambda: update_accel(self._q, self._P, a, s.accel_sigma ** 2, s.gravity))

    def update_heading(self, yaw, sigma=None) -> Status:
        """Heading update with the settings' sigma, or this measurement's own (rad, finite, > 0)."""
        yaw = float(yaw)
        sigma = self._settings.heading_sigma if sigma is None else float(sigma)
        if not self._initialized:
            return Status.ERR_NOT_INITIALIZED
        if not (math.isfinite(yaw) and math.isfinite(sigma)):
            return Status.ERR_NONFINITE
        if sigma <= 0:
            return Status.ERR_RANGE
        s = self._settings
        return self._apply_update("heading", s.heading_innovation_gate,
                                  lambda: update_heading(self._q, self._P, yaw, sigma ** 2, s.heading_model))

    def _apply_update(self, kind: str, gate: float, step) -> Status:
        """Run an update step; record its innovation, apply the χ² gate, commit if healthy (as the C)."""
        try:
            with np.errstate(all="ignore"):
                q, P, y, S, nis = step()
        except np.linalg.LinAlgError:
            return Status.ERR_NUMERIC
        if not finite(q, P, S, nis):
            return Status.ERR_NUMERIC
        setattr(self, f"last_{kind}_innovation", y)
        setattr(self, f"last_{kind}_innovation_cov", S)
        setattr(self, f"last_{kind}_nis", nis)
        if gate > 0 and nis > gate:
            setattr(self, f"n_{kind}_rejected_gate", getattr(self, f"n_{kind}_rejected_gate") + 1)
            return Status.REJECTED_GATE
        return self._commit(q, P)

    # --- save / restore
    _DIAG = ("last_accel_innovation", "last_accel_innovation_cov", "last_accel_nis",
             "last_heading_innovation", "last_heading_innovation_cov", "last_heading_nis",
             "n_accel_skipped_dynamic", "n_accel_rejected_gate", "n_heading_rejected_gate")

    def get_state(self) -> dict:
        """Everything but the settings, as independent copies (q, P, initialized, diagnostics)."""
        state = {"q": self._q.copy(), "P": self._P.copy(), "initialized": self._initialized}
        for k in self._DIAG:
            v = getattr(self, k)
            state[k] = v.copy() if isinstance(v, np.ndarray) else v
        return state

    def set_state(self, state: dict) -> None:
        """Restore a get_state() dict (P is rebuilt from its upper triangle, as everywhere)."""
        q = _arr(state["q"], (4,), "q").copy()
        P = symmetrize_upper(state["P"])
        if not finite(q, P):
            raise ValueError("state q and P must be finite")
        self._q, self._P = q, P
        self._initialized = bool(state.get("initialized", True))
        for k in self._DIAG:
            v = state.get(k, 0 if k.startswith("n_") else None)
            setattr(self, k, v.copy() if isinstance(v, np.ndarray) else v)
