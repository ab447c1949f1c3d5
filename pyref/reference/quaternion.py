"""Unit-quaternion algebra for the numpy reference filter (no CasADi, on purpose).

Conventions (README "Conventions"): ``q = [q0, q1, q2, q3]``, scalar first, Hamilton product,
body-to-world (``v_world = R(q) v_body``), world z up, Z-Y-X Euler angles ``R = Rz(ψ) Ry(θ) Rx(φ)``.

Every function accepts a single quaternion/vector or a stack of them along leading axes
(``(..., 4)``, ``(..., 3)``), and returns arrays of the matching leading shape.
"""
from __future__ import annotations

import numpy as np

__all__ = [
    "multiply", "conjugate", "normalize", "xi", "omega", "to_rotation_matrix", "from_rotation_matrix",
    "from_euler", "to_euler", "yaw", "from_axis_angle", "wrap_angle",
]


def _vec(x, n: int, name: str) -> np.ndarray:
    """Float array whose last axis has length n (else ValueError: shape bugs must not broadcast silently)."""
    a = np.asarray(x, dtype=float)
    if a.ndim == 0 or a.shape[-1] != n:
        raise ValueError(f"{name} must have last dimension {n}, got shape {a.shape}")
    return a


def multiply(p, q) -> np.ndarray:
    """Hamilton product p ⊗ q."""
    p = _vec(p, 4, "p")
    q = _vec(q, 4, "q")
    p0, p1, p2, p3 = np.moveaxis(p, -1, 0)
    q0, q1, q2, q3 = np.moveaxis(q, -1, 0)
    return np.stack([
        p0 * q0 - p1 * q1 - p2 * q2 - p3 * q3,
        p0 * q1 + p1 * q0 + p2 * q3 - p3 * q2,
        p0 * q2 - p1 * q3 + p2 * q0 + p3 * q1,
        p0 * q3 + p1 * q2 - p2 * q1 + p3 * q0,
    ], axis=-1)


def conjugate(q) -> np.ndarray:
    """q* = [q0, −q1, −q2, −q3] (the inverse of a unit quaternion)."""
    q = _vec(q, 4, "q")
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def normalize(q) -> np.ndarray:
    """q / ‖q‖ (a zero quaternion gives NaN rather than an exception: callers check finiteness)."""
    q = _vec(q, 4, "q")
    with np.errstate(invalid="ignore", divide="ignore"):
        return q / np.linalg.norm(q, axis=-1, keepdims=True)


def xi(q) -> np.ndarray:
    """Ξ(q), the 4×3 matrix with q ⊗ [0, ω] = Ξ(q) ω (so q̇ = ½ Ξ(q) ω)."""
    q = _vec(q, 4, "q")
    q0, q1, q2, q3 = np.moveaxis(q, -1, 0)
    rows = [
        [-q1, -q2, -q3],
        [q0, -q3, q2],
        [q3, q0, -q1],
        [-q2, q1, q0],
    ]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def omega(w) -> np.ndarray:
    """Ω(ω) of Eq. 18: [[0, −ωᵀ], [ω, −[ω]×]], so that Ω(ω) q = q ⊗ [0, ω]."""
    w = _vec(w, 3, "w")
    wx, wy, wz = np.moveaxis(w, -1, 0)
    z = np.zeros_like(wx)
    rows = [
        [z, -wx, -wy, -wz],
        [wx, z, wz, -wy],
        [wy, -wz, z, wx],
        [wz, wy, -wx, z],
    ]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def to_rotation_matrix(q) -> np.ndarray:
    """R(q) with v_world = R v_body (q is normalized first, so any non-zero q is accepted)."""
    q = normalize(q)
    q0, q1, q2, q3 = np.moveaxis(q, -1, 0)
    rows = [
        [q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3, 2 * (q1 * q2 - q0 * q3), 2 * (q1 * q3 + q0 * q2)],
        [2 * (q1 * q2 + q0 * q3), q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3, 2 * (q2 * q3 - q0 * q1)],
        [2 * (q1 * q3 - q0 * q2), 2 * (q2 * q3 + q0 * q1), q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3],
    ]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def from_rotation_matrix(R) -> np.ndarray:
    """Unit q with R(q) = R (Shepperd's method: pivot on the largest of q0², …, q3²); q0 ≥ 0."""
    R = np.asarray(R, dtype=float)
    if R.shape[-2:] != (3, 3):
        raise ValueError(f"R must have trailing shape (3, 3), got {R.shape}")
    r00, r11, r22 = R[..., 0, 0], R[..., 1, 1], R[..., 2, 2]
    # 4·qi² for each component; the largest gives a well-conditioned division.
    d = np.stack([1 + r00 + r11 + r22, 1 + r00 - r11 - r22, 1 - r00 + r11 - r22, 1 - r00 - r11 + r22], -1)
    k = np.argmax(d, axis=-1)
    s = 2.0 * np.sqrt(np.maximum(np.take_along_axis(d, k[..., None], -1)[..., 0], 0.0))  # 4·|q_k|
    a = R[..., 2, 1] - R[..., 1, 2]  # 4 q0 q1
    b = R[..., 0, 2] - R[..., 2, 0]  # 4 q0 q2
    c = R[..., 1, 0] - R[..., 0, 1]  # 4 q0 q3
    e = R[..., 0, 1] + R[..., 1, 0]  # 4 q1 q2
    f = R[..., 0, 2] + R[..., 2, 0]  # 4 q1 q3
    g = R[..., 1, 2] + R[..., 2, 1]  # 4 q2 q3
    cands = np.stack([
        np.stack([s / 4, a / s, b / s, c / s], -1),
        np.stack([a / s, s / 4, e / s, f / s], -1),
        np.stack([b / s, e / s, s / 4, g / s], -1),
        np.stack([c / s, f / s, g / s, s / 4], -1),
    ], -2)
    q = np.take_along_axis(cands, k[..., None, None], -2)[..., 0, :]
    q = np.where(q[..., :1] < 0, -q, q)
    return normalize(q)


def from_euler(roll, pitch, yaw) -> np.ndarray:
    """q of R = Rz(yaw) Ry(pitch) Rx(roll), i.e. q = q_z(ψ) ⊗ q_y(θ) ⊗ q_x(φ)."""
    roll, pitch, yaw = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (roll, pitch, yaw)))
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    return np.stack([
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ], axis=-1)


def to_euler(q):
    """(roll, pitch, yaw) with the README formulas; floats for one q, arrays for (N, 4).

    Roll and yaw are atan2 of homogeneous quadratics (scale-free); pitch divides by ‖q‖² so a
    slightly non-unit q still gives asin of a number in [−1, 1].
    """
    q = _vec(q, 4, "q")
    q0, q1, q2, q3 = np.moveaxis(q, -1, 0)
    n2 = q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3
    roll = np.arctan2(2 * (q0 * q1 + q2 * q3), q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3)
    pitch = np.arcsin(np.clip(2 * (q0 * q2 - q1 * q3) / n2, -1.0, 1.0))
    yw = np.arctan2(2 * (q0 * q3 + q1 * q2), q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3)
    if q.ndim == 1:
        return float(roll), float(pitch), float(yw)
    return roll, pitch, yw


def yaw(q):
    """ψ = atan2(2(q0q3 + q1q2), q0² + q1² − q2² − q3²) (float for one q)."""
    return to_euler(q)[2]


def from_axis_angle(axis, angle) -> np.ndarray:
    """q = [cos(α/2), sin(α/2) n], n = axis/‖axis‖ (a zero axis is allowed only with a zero angle)."""
    axis = _vec(axis, 3, "axis")
    angle = np.asarray(angle, dtype=float)
    n = np.linalg.norm(axis, axis=-1, keepdims=True)
    if np.any((n[..., 0] == 0) & (angle != 0)):
        raise ValueError("zero rotation axis with a non-zero angle")
    unit = np.divide(axis, n, out=np.zeros(np.broadcast_shapes(axis.shape, n.shape)), where=n > 0)
    half = angle[..., None] / 2
    vec = np.sin(half) * unit
    return np.concatenate([np.broadcast_to(np.cos(half), vec.shape[:-1] + (1,)), vec], axis=-1)


def wrap_angle(a):
    """a wrapped to (−π, π] (π stays π; −π maps to π)."""
    a = np.asarray(a, dtype=float)
    w = np.pi - np.mod(np.pi - a, 2 * np.pi)
    w = np.where(w <= -np.pi, w + 2 * np.pi, w)
    return float(w) if w.ndim == 0 else w
