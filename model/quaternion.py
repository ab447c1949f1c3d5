"""Quaternion algebra on CasADi symbols: q = [q0, q1, q2, q3], scalar first, Hamilton, body-to-world."""
import casadi as ca


def omega(w):
    """Ω(ω) of Eq. 18, so that q̇ = ½ Ω(ω) q = ½ q ⊗ [0, ω]."""
    wx, wy, wz = w[0], w[1], w[2]
    return ca.vertcat(
        ca.horzcat(0, -wx, -wy, -wz),
        ca.horzcat(wx, 0, wz, -wy),
        ca.horzcat(wy, -wz, 0, wx),
        ca.horzcat(wz, wy, -wx, 0),
    )


def xi(q):
    """Ξ(q), 4×3, with q ⊗ [0, v] = Ξ(q) v: maps a body-frame rotation vector to a quaternion change."""
    q0, q1, q2, q3 = q[0], q[1], q[2], q[3]
    return ca.vertcat(
        ca.horzcat(-q1, -q2, -q3),
        ca.horzcat(q0, -q3, q2),
        ca.horzcat(q3, q0, -q1),
        ca.horzcat(-q2, q1, q0),
    )


def rotation_scaled(q):
    """‖q‖² R(q), R the body-to-world rotation matrix of q/‖q‖: quadratic in q, no division."""
    q0, q1, q2, q3 = q[0], q[1], q[2], q[3]
    return ca.vertcat(
        ca.horzcat(q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3, 2 * (q1 * q2 - q0 * q3), 2 * (q1 * q3 + q0 * q2)),
        ca.horzcat(2 * (q1 * q2 + q0 * q3), q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3, 2 * (q2 * q3 - q0 * q1)),
        ca.horzcat(2 * (q1 * q3 - q0 * q2), 2 * (q2 * q3 + q0 * q1), q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3),
    )


def tangent_basis(q):
    """E(q) = [e1 ⊗ q, e2 ⊗ q, e3 ⊗ q] (4×3): a world-frame error δ moves q to q + E δ = (1, δ) ⊗ q,
    a rotation by 2δ about the world axes. Its columns and q are orthogonal, each of norm ‖q‖."""
    return right_product_matrix(q)[:, 1:4]


def from_half_angles(cr, sr, cp, sp, cy, sy):
    """q of R = Rz(yaw) Ry(pitch) Rx(roll) from the cosines and sines of the half angles (no trigonometry)."""
    return ca.vertcat(
        cy * cp * cr + sy * sp * sr,
        cy * cp * sr - sy * sp * cr,
        cy * sp * cr + sy * cp * sr,
        sy * cp * cr - cy * sp * sr,
    )


def normalize(q):
    return q / ca.norm_2(q)


def right_product_matrix(d):
    """The 4×4 matrix of v ↦ v ⊗ d (Ω(ω) is this matrix for d = [0, ω])."""
    d0, d1, d2, d3 = d[0], d[1], d[2], d[3]
    return ca.vertcat(
        ca.horzcat(d0, -d1, -d2, -d3),
        ca.horzcat(d1, d0, d3, -d2),
        ca.horzcat(d2, -d3, d0, d1),
        ca.horzcat(d3, d2, -d1, d0),
    )


def multiply(p, q):
    """Hamilton product p ⊗ q."""
    return ca.mtimes(right_product_matrix(q), p)
