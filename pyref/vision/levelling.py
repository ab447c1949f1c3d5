"""IMU levelling of floor correspondences, and the yaw from a rigid fit between two levelled views.

A downward camera's image rotation is a tilt-coupled mix of yaw, roll and pitch (Eq. 8 neglects the
latter). Levelled instead: a pixel's bearing ray, rotated camera -> body (R_BS) -> gravity-aligned
(the body's tilt T = Rz(-psi) R_WB, i.e. Ry(theta) Rx(phi)), and scaled onto the plane z = -1
below the camera, is the floor point relative to the camera in a frame that differs between two
views only by their yaw. For views A and B of the same floor (camera heights h_A, h_B):

    Rz(psi_B) h_B p_B = Rz(psi_A) h_A p_A + (c_A - c_B)   =>   p_B = s Rz(psi_A - psi_B) p_A + t,

so a 2-D similarity fitted to the levelled points gives psi_B - psi_A directly: body yaw, exactly,
whatever the roll and pitch of either view (the lever arm only enters t).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from itertools import combinations

import numpy as np


def tilt_matrix(R_WB: np.ndarray) -> np.ndarray:
    """T = Rz(-psi) R_WB = Ry(theta) Rx(phi): body -> gravity-aligned frame with the body's heading."""
    R = np.asarray(R_WB, dtype=float)
    psi = math.atan2(R[1, 0], R[0, 0])
    c, s = math.cos(psi), math.sin(psi)
    return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]]) @ R


def tilt_from_up(up_body) -> np.ndarray:
    """The smallest rotation taking the body-frame up vector to e_z (roll/pitch without a heading).

    It differs from Ry(theta) Rx(phi) by a yaw of O(phi theta): levelling with it is exact for
    the tilt but leaves that second-order yaw in; with a full attitude use ``tilt_matrix``.
    """
    up = np.asarray(up_body, dtype=float)
    up = up / np.linalg.norm(up)
    k = np.cross(up, [0.0, 0.0, 1.0])
    sk = np.linalg.norm(k)
    if sk < 1e-12:
        return np.eye(3)
    k /= sk
    Kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + sk * Kx + (1.0 - up[2]) * Kx @ Kx


def level(xn: np.ndarray, R_BS: np.ndarray, T: np.ndarray) -> np.ndarray:
    """Normalized camera coordinates (n, 2) -> levelled floor points (n, 2) on z = -1 (NaN above the horizon)."""
    rays = np.column_stack([xn, np.ones(len(xn))]) @ (T @ R_BS).T
    z = -rays[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(z[:, None] > 1e-6, rays[:, :2] / z[:, None], np.nan)


def unlevel(p: np.ndarray, R_BS: np.ndarray, T: np.ndarray) -> np.ndarray:
    """Inverse of ``level``: levelled floor points (n, 2) -> normalized camera coordinates (NaN behind)."""
    rays = np.column_stack([p, -np.ones(len(p))]) @ (T @ R_BS)  # (T R_BS)^T applied to each row
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(rays[:, 2:3] > 1e-6, rays[:, :2] / rays[:, 2:3], np.nan)


@dataclass
class Similarity:
    """p_B = s R(beta) p_A + t."""
    s: float
    beta: float
    t: np.ndarray

    def apply(self, p: np.ndarray) -> np.ndarray:
        c, sn = math.cos(self.beta), math.sin(self.beta)
        return self.s * p @ np.array([[c, sn], [-sn, c]]) + self.t


def fit_similarity(a: np.ndarray, b: np.ndarray) -> Similarity:
    """Least-squares similarity b ~ s R a + t (closed form via complex numbers; >= 2 points)."""
    za, zb = a[:, 0] + 1j * a[:, 1], b[:, 0] + 1j * b[:, 1]
    ma, mb = za.mean(), zb.mean()
    k = np.vdot(za - ma, zb - mb) / max(np.vdot(za - ma, za - ma).real, 1e-300)  # s e^{i beta}
    t = mb - k * ma
    return Similarity(float(abs(k)), float(np.angle(k)), np.array([t.real, t.imag]))


@dataclass
class RigidFit:
    sim: Similarity
    inliers: np.ndarray     # bool (n,)
    rms: float              # residual rms over the inliers (levelled-plane units)
    sigma_beta: float       # standard error of the rotation (rad)
    moved: float = 0.0      # largest residual shift of an inlier window (px), set by the caller


def robust_fit(a: np.ndarray, b: np.ndarray, threshold: float, min_inliers: int,
               sigma_floor: float) -> RigidFit | None:
    """Consensus over all point pairs (n <= ~12), then least squares on the inliers (twice).

    sigma_beta = sigma_pt / (s sqrt(sum |a_i - mean a|^2)), the rotation's standard error for
    isotropic point noise sigma_pt, estimated from the residuals with 2n - 4 degrees of freedom
    and floored at ``sigma_floor`` (few points estimate their own noise badly).
    """
    n = len(a)
    if n < max(2, min_inliers):
        return None
    # every pair's exact similarity at once: k = (b_j - b_i) / (a_j - a_i), t = b_i - k a_i
    za, zb = a[:, 0] + 1j * a[:, 1], b[:, 0] + 1j * b[:, 1]
    i, j = np.array(list(combinations(range(n), 2))).T
    da = za[j] - za[i]
    k = (zb[j] - zb[i]) / np.where(da != 0, da, 1e-300)
    res = np.abs(k[:, None] * za[None, :] + (zb[i] - k * za[i])[:, None] - zb[None, :])
    inl = (res <= threshold)[int(np.argmax((res <= threshold).sum(axis=1)))]
    for _ in range(2):
        if inl.sum() < max(2, min_inliers):
            return None
        sim = fit_similarity(a[inl], b[inl])
        inl = np.linalg.norm(sim.apply(a) - b, axis=1) <= threshold
    k = int(inl.sum())
    if k < max(2, min_inliers):
        return None
    sim = fit_similarity(a[inl], b[inl])
    res = np.linalg.norm(sim.apply(a[inl]) - b[inl], axis=1)
    rms = float(np.sqrt(np.mean(res ** 2)))
    sigma_pt = math.sqrt(float(np.sum(res ** 2)) / (2 * k - 4)) if k > 2 else 0.0
    sigma_pt = max(sigma_pt, sigma_floor)
    spread = float(np.sum((a[inl] - a[inl].mean(axis=0)) ** 2))
    sigma_beta = sigma_pt / (sim.s * math.sqrt(max(spread, 1e-300)))
    return RigidFit(sim, inl, rms, sigma_beta)
