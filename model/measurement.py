"""The two measurement models (Section 4.2)."""
import casadi as ca

from .quaternion import rotation_scaled


def h_accel_paper(q, g):
    """Eq. 26: gravity [0, 0, g] rotated into the body frame, R(q)ᵀ [0, 0, g] for a unit q."""
    q0, q1, q2, q3 = q[0], q[1], q[2], q[3]
    return g * ca.vertcat(
        2 * (q1 * q3 - q0 * q2),
        2 * (q2 * q3 + q0 * q1),
        q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3,
    )


def h_accel(q, g):
    """Eq. 26 divided by ‖q‖²: the same value on the unit sphere, but blind to the norm of q.

    Eq. 26 grows as ‖q‖², so its Jacobian (Eq. 38) lets the accelerometer's magnitude error |a| − g
    (bias, vibration) "correct" the norm of q; any correlation between the norm and the yaw then turns
    it into a yaw change, which the accelerometer cannot observe. With the division, H q = 0, like the
    heading model, and only the attitude is updated.
    """
    return h_accel_paper(q, g) / ca.sumsqr(q)


def tangent_jacobian_accel(q, g):
    """∂h_accel/∂δ at δ = 0 for q + E(q) δ (world-frame errors, see quaternion.tangent_basis), 3×3.

    (1, δ) ⊗ q rotates the world by 2δ, so h = Rᵀ g e_z becomes Rᵀ (g e_z − 2δ × g e_z):
    2g Rᵀ [e_z]× = 2g [R[1, :]ᵀ, −R[0, :]ᵀ, 0]. Equal to jacobian(h_accel) · E(q) for every q (R from
    q/‖q‖); the third column is zero: gravity cannot see a rotation about the vertical."""
    R = rotation_scaled(q)
    c = 2 * g / ca.sumsqr(q)
    return ca.horzcat(c * R[1, :].T, -c * R[0, :].T, ca.SX.zeros(3, 1))


def tangent_jacobian_heading(q, h):
    """∂h_heading/∂δ for q + E(q) δ, 2×3, either heading model, given its value h at q.

    Both models are ±[cos ψ, sin ψ], so ∂h/∂ψ = [−h1, h0]; and a world rotation 2δ moves
    ψ = atan2(R10, R00) by 2 [−R20 R00, −R20 R10, R00² + R10²] δ / (R00² + R10²): rank one."""
    R = rotation_scaled(q)
    c, s, t = R[0, 0], R[1, 0], R[2, 0]
    k = 2 / (c * c + s * s)
    dpsi = ca.horzcat(-k * t * c, -k * t * s, 2)
    return ca.mtimes(ca.vertcat(-h[1], h[0]), dpsi)


def yaw_components(q):
    """c, s with ψ = atan2(s, c) (Eq. 28 writes γ = s / c)."""
    q0, q1, q2, q3 = q[0], q[1], q[2], q[3]
    return q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3, 2 * (q0 * q3 + q1 * q2)


def h_heading_full(q):
    """[cos ψ, sin ψ] on the whole circle: [c, s] / ‖(c, s)‖.

    Eq. 31 builds the same vector from arctan(γ), which only covers |ψ| < π/2: beyond it the paper's
    prediction is the antipode. This form has no such fold and is the default.
    """
    c, s = yaw_components(q)
    r = ca.sqrt(c * c + s * s)
    return ca.vertcat(c / r, s / r)


def h_heading_paper(q):
    """Eq. 29–31 literally: [1, γ] / √(1 + γ²), γ = s / c  (= sign(c)·[c, s]/‖(c, s)‖)."""
    c, s = yaw_components(q)
    gamma = s / c
    d = ca.sqrt(gamma * gamma + 1)
    return ca.vertcat(1 / d, gamma / d)


HEADINGS = {"full": h_heading_full, "paper": h_heading_paper}
