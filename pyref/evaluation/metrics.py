"""Evaluation metrics of Araguás et al. 2014, Section 5, as pure numpy functions.

Quaternions are ``[q0, q1, q2, q3]`` (scalar first, Hamilton, body-to-world, world z up), arrays of shape
``(n, 4)``; angles in radians. The small quaternion helpers are local on purpose: the metrics must not
share code (and so bugs) with the filter they judge.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

# --------------------------------------------------------------------------- quaternion helpers


def quat_normalize(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def quat_mul(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product ``p ⊗ q`` (broadcasts over leading dimensions)."""
    p, q = np.broadcast_arrays(np.asarray(p, float), np.asarray(q, float))
    p0, p1, p2, p3 = np.moveaxis(p, -1, 0)
    q0, q1, q2, q3 = np.moveaxis(q, -1, 0)
    return np.stack([p0 * q0 - p1 * q1 - p2 * q2 - p3 * q3,
                     p0 * q1 + p1 * q0 + p2 * q3 - p3 * q2,
                     p0 * q2 - p1 * q3 + p2 * q0 + p3 * q1,
                     p0 * q3 + p1 * q2 - p2 * q1 + p3 * q0], axis=-1)


def quat_conj(q: np.ndarray) -> np.ndarray:
    return np.asarray(q, float) * np.array([1.0, -1.0, -1.0, -1.0])


def quat_from_yaw(psi) -> np.ndarray:
    """Rotation ``q_z(ψ)`` about the world z axis."""
    psi = np.asarray(psi, dtype=float)
    z = np.zeros_like(psi)
    return np.stack([np.cos(psi / 2), z, z, np.sin(psi / 2)], axis=-1)


def quat_from_rotmat(R: np.ndarray) -> np.ndarray:
    """Unit quaternion of a single 3×3 rotation matrix (Shepperd's method, stable for any angle)."""
    R = np.asarray(R, dtype=float)
    tr = np.trace(R)
    i = int(np.argmax([tr, R[0, 0], R[1, 1], R[2, 2]]))
    if i == 0:
        s = 2.0 * np.sqrt(1.0 + tr)
        q = [s / 4, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s]
    elif i == 1:
        s = 2.0 * np.sqrt(1.0 + 2 * R[0, 0] - tr)
        q = [(R[2, 1] - R[1, 2]) / s, s / 4, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s]
    elif i == 2:
        s = 2.0 * np.sqrt(1.0 + 2 * R[1, 1] - tr)
        q = [(R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, s / 4, (R[1, 2] + R[2, 1]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 + 2 * R[2, 2] - tr)
        q = [(R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, s / 4]
    q = np.array(q)
    return q if q[0] >= 0 else -q


def euler_from_quat(q: np.ndarray) -> np.ndarray:
    """Z-Y-X Euler angles ``(n, 3) = [roll φ, pitch θ, yaw ψ]`` with the README's formulas."""
    q0, q1, q2, q3 = np.moveaxis(quat_normalize(q), -1, 0)
    roll = np.arctan2(2 * (q0 * q1 + q2 * q3), q0**2 - q1**2 - q2**2 + q3**2)
    pitch = np.arcsin(np.clip(2 * (q0 * q2 - q1 * q3), -1.0, 1.0))
    yaw = np.arctan2(2 * (q0 * q3 + q1 * q2), q0**2 + q1**2 - q2**2 - q3**2)
    return np.stack([roll, pitch, yaw], axis=-1)


def wrap_angle(a):
    """Wrap to [−π, π)."""
    return (np.asarray(a, dtype=float) + np.pi) % (2 * np.pi) - np.pi


def make_continuous(q: np.ndarray) -> np.ndarray:
    """Flip signs so that consecutive quaternions lie in the same hemisphere (q and −q are one rotation)."""
    q = np.array(q, dtype=float)
    if len(q) == 0:
        return q
    flips = np.sum(q[1:] * q[:-1], axis=1) < 0
    sign = np.concatenate([[1.0], np.where(np.cumsum(flips) % 2 == 1, -1.0, 1.0)])
    return q * sign[:, None]


def same_hemisphere(q: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """Return ``q`` with each row negated where ``q·ref < 0``, so components can be compared to ``ref``."""
    q = np.asarray(q, dtype=float)
    return np.where((np.sum(q * ref, axis=-1) < 0)[..., None], -q, q)


# --------------------------------------------------------------------------- ground-truth interpolation


def slerp(qa: np.ndarray, qb: np.ndarray, u) -> np.ndarray:
    """Spherical linear interpolation ``qa → qb`` at fraction ``u`` ∈ [0, 1] (row-wise, shortest arc)."""
    qa, qb = quat_normalize(qa), quat_normalize(qb)
    u = np.asarray(u, dtype=float)[..., None]
    qb = same_hemisphere(qb, qa)
    dot = np.clip(np.sum(qa * qb, axis=-1, keepdims=True), -1.0, 1.0)
    theta = np.arccos(dot)
    small = theta < 1e-8  # sin θ → 0: the linear formula is exact to rounding there
    sin_t = np.where(small, 1.0, np.sin(theta))
    wa = np.where(small, 1.0 - u, np.sin((1.0 - u) * theta) / sin_t)
    wb = np.where(small, u, np.sin(u * theta) / sin_t)
    return quat_normalize(wa * qa + wb * qb)


def interpolate_groundtruth(t_gt: np.ndarray, q_gt: np.ndarray, t: np.ndarray):
    """Ground-truth orientation at times ``t`` by slerp between the neighbouring GT samples.

    Returns ``(q, inside)``: ``inside`` is the boolean mask of the ``t`` within ``[t_gt[0], t_gt[-1]]``
    (the others are dropped, never extrapolated) and ``q`` the ``(inside.sum(), 4)`` interpolated
    quaternions, made sign-continuous. Times may be float seconds or integer nanoseconds.
    """
    t_gt, t = np.asarray(t_gt), np.asarray(t)
    q_gt = np.asarray(q_gt, dtype=float)
    if len(t_gt) < 2 or np.any(np.diff(t_gt) <= 0):
        raise ValueError("ground-truth timestamps must be strictly increasing (at least 2 samples)")
    inside = (t >= t_gt[0]) & (t <= t_gt[-1])
    ti = t[inside]
    j = np.clip(np.searchsorted(t_gt, ti, side="right") - 1, 0, len(t_gt) - 2)
    # subtract before converting so int64 nanoseconds keep their precision
    u = (ti - t_gt[j]).astype(float) / (t_gt[j + 1] - t_gt[j]).astype(float)
    return make_continuous(slerp(q_gt[j], q_gt[j + 1], u)), inside


# --------------------------------------------------------------------------- alignment and errors


def align_yaw(q_est: np.ndarray, q_gt: np.ndarray):
    """Align an estimate to the ground truth by the initial yaw offset only.

    The world yaw reference of an IMU/camera filter is arbitrary, so the estimate is rotated about world z
    by ``Δψ = ψ_gt(t0) − ψ_est(t0)`` at the first common sample: ``q_aligned = q_z(Δψ) ⊗ q_est``. This
    changes yaw by exactly Δψ and leaves roll and pitch untouched. Deliberately no best-fit alignment: that
    would absorb part of the drift the evaluation is meant to show. The result is flipped into the
    hemisphere of ``q_gt`` so components compare directly. Returns ``(q_aligned, Δψ)``.
    """
    q_est, q_gt = quat_normalize(q_est), quat_normalize(q_gt)
    dpsi = float(wrap_angle(euler_from_quat(q_gt[0])[2] - euler_from_quat(q_est[0])[2]))
    q_aligned = quat_mul(quat_from_yaw(dpsi), q_est)
    return same_hemisphere(q_aligned, q_gt), dpsi


def angle_error(est, ref) -> np.ndarray:
    """Signed error ``e = wrap(est − ref)``, then unwrapped along the series.

    Unwrapping keeps the error continuous if it ever grows past ±π (long IMU-only drift), so the first
    sample is in [−π, π) and the rest never jump by 2π. Used for yaw (Fig. 4b, 8a) and roll.
    """
    return np.unwrap(wrap_angle(np.asarray(est, float) - np.asarray(ref, float)))


def euler_errors(q_est: np.ndarray, q_gt: np.ndarray) -> np.ndarray:
    """``(n, 3)`` signed roll, pitch, yaw errors of (already aligned) ``q_est`` against ``q_gt``."""
    e_est, e_gt = euler_from_quat(q_est), euler_from_quat(q_gt)
    return np.stack([angle_error(e_est[:, 0], e_gt[:, 0]),
                     e_est[:, 1] - e_gt[:, 1],
                     angle_error(e_est[:, 2], e_gt[:, 2])], axis=-1)


def rmse(e) -> float:
    e = np.asarray(e, dtype=float)
    return float(np.sqrt(np.mean(e**2))) if e.size else float("nan")


def max_abs(e) -> float:
    e = np.asarray(e, dtype=float)
    return float(np.max(np.abs(e))) if e.size else float("nan")


# --------------------------------------------------------------------------- Section 5 figures of merit


def cosine_similarity(E, G) -> float:
    """Cosine similarity ``α = (E·G) / (‖E‖ ‖G‖)`` of an estimated and a ground-truth angle series.

    The benchmark of the paper's dataset (Section 5). It measures the agreement only globally, and it
    ignores scale: ``E = 1.1 G`` (a 10 % yaw scale error) still gives α = 1 exactly; a constant offset in
    both series (the world yaw reference) pushes α towards 1 as well. Use unwrapped yaw. NaN for a zero
    series.
    """
    E, G = np.asarray(E, dtype=float).ravel(), np.asarray(G, dtype=float).ravel()
    if E.shape != G.shape:
        raise ValueError(f"cosine_similarity: shapes differ ({E.shape} vs {G.shape})")
    den = np.linalg.norm(E) * np.linalg.norm(G)
    return float(np.dot(E, G) / den) if den > 0 else float("nan")


class AccumulatedError(NamedTuple):
    series: np.ndarray  # ε^k_N for k = 0 .. M−N−1 (0-based), aligned with the samples k
    mean: float
    max: float


def mean_accumulated_error(e, N: int) -> AccumulatedError:
    """Mean accumulated error of Eq. 37: ``ε^k_N = (1/N) Σ_{i=k}^{k+N} |e_i − e_k|``, k = 1..M−N.

    ``e`` is the signed error series (the i = k term is 0, so the sum has N non-trivial terms). A
    measure of local drift that, unlike the absolute error, is not hidden by later compensating motions.
    Returns the series (one value per start sample k, M−N of them), its mean and its max (NaN if M ≤ N).
    """
    e = np.asarray(e, dtype=float)
    if N < 1:
        raise ValueError("mean_accumulated_error: N must be >= 1")
    m = len(e) - N
    if m <= 0:
        return AccumulatedError(np.empty(0), float("nan"), float("nan"))
    acc = np.zeros(m)
    for j in range(1, N + 1):  # N vectorised passes: O(M) memory even for long IMU series
        acc += np.abs(e[j:j + m] - e[:m])
    eps = acc / N
    return AccumulatedError(eps, float(eps.mean()), float(eps.max()))


def quat_errors_in_estimate_frame(q_est: np.ndarray, q_gt: np.ndarray, dpsi: float) -> np.ndarray:
    """Quaternion component errors ``q_est,i − q_gt,i`` expressed where the filter's P lives (Fig. 9).

    Aligning the estimate (``q_z(Δψ) ⊗ q_est``) would mix q0↔q3 and q1↔q2 and so need the off-diagonal
    covariance terms; instead the ground truth is moved into the estimate's world frame,
    ``q_z(−Δψ) ⊗ q_gt``, and put in the hemisphere of ``q_est``. The errors are then comparable with
    ``±3√P_ii`` as they are. (Identical to the aligned comparison when Δψ = 0.)
    """
    q_est = quat_normalize(q_est)
    q_ref = same_hemisphere(quat_mul(quat_from_yaw(-dpsi), quat_normalize(q_gt)), q_est)
    return q_est - q_ref


def sigma_bound_fraction(err: np.ndarray, var: np.ndarray, nsigma: float = 3.0) -> np.ndarray:
    """Per-component fraction of samples with ``|err_i| ≤ nsigma·√var_i`` (the ±3σ bounds of Fig. 9).

    ``err`` are quaternion component errors ``q_est,i − q_gt,i`` and ``var`` the filter's ``P_ii``, both
    ``(n, k)``, in the frame the covariance belongs to. For a consistent filter with Gaussian errors the
    3σ fraction is ≈ 0.9973. Rows with a non-finite entry are ignored.
    """
    err, var = np.asarray(err, float), np.asarray(var, float)
    ok = np.all(np.isfinite(err) & np.isfinite(var), axis=1)
    if not ok.any():
        return np.full(err.shape[1], np.nan)
    inside = np.abs(err[ok]) <= nsigma * np.sqrt(np.maximum(var[ok], 0.0))
    return inside.mean(axis=0)
