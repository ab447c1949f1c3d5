"""The two measurement models (Section 4.2)."""
import casadi as ca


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


def jacobian_accel(q, g):
    """∂h_accel/∂q in closed form: (H_a − 2 h_a qᵀ/‖q‖²)/‖q‖², H_a = Eq. 38 (the Jacobian of Eq. 26).

    Equal to ca.jacobian(h_accel(q, g), q), but as 2g/‖q‖² times ±q_k plus (−2 h_i/‖q‖²) q_j: one
    product and one sum per entry, where automatic differentiation scales every partial derivative
    separately (~30 more operations in the update kernel)."""
    q0, q1, q2, q3 = q[0], q[1], q[2], q[3]
    inv = 1 / ca.sumsqr(q)
    c = 2 * g * inv
    h = h_accel(q, g)
    # Eq. 38 as (sign, index) per entry: H_a = 2g [[−q2, q3, −q0, q1], [q1, q0, q3, q2], [q0, −q1, −q2, q3]]
    pattern = (((-1, 2), (1, 3), (-1, 0), (1, 1)), ((1, 1), (1, 0), (1, 3), (1, 2)),
               ((1, 0), (-1, 1), (-1, 2), (1, 3)))
    qs = (q0, q1, q2, q3)
    cq = [c * qk for qk in qs]
    rows = []
    for i in range(3):
        v = -2 * inv * h[i]  # −2 h_i/‖q‖²
        rows.append(ca.horzcat(*[v * qs[j] + cq[k] if sign > 0 else v * qs[j] - cq[k]
                                 for j, (sign, k) in enumerate(pattern[i])]))
    return ca.vertcat(*rows)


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
