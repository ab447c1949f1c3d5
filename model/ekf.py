"""Whole EKF steps as symbolic functions, so the generated C does the complete algebra at once.

The generic pieces (``ekf_predict``, ``ekf_update_sequential``) know nothing about quaternions: they
take the state's process and measurement expressions and differentiate them. ``attitude_kernels``
instantiates them for the paper's 4-state quaternion filter; a variant with gyro-bias states reuses the
generic pieces with a longer state vector (normalizing and carrying only its quaternion part).

The covariance travels as its upper triangle (row by row), so every kernel sees and returns a
symmetric P by construction and never computes the redundant lower half.
"""
from dataclasses import dataclass

import casadi as ca
import numpy as np

from . import measurement, process
from .quaternion import conjugate, from_half_angles, left_product_matrix, multiply, normalize, right_product_matrix, xi


def symmetric_from_upper(p, n):
    """n×n symmetric matrix whose (i, j) and (j, i) entries are the same element of p."""
    rows = [[None] * n for _ in range(n)]
    k = 0
    for i in range(n):
        for j in range(i, n):
            rows[i][j] = rows[j][i] = p[k]
            k += 1
    return ca.vertcat(*[ca.horzcat(*r) for r in rows])


def upper(M):
    n = M.shape[0]
    return ca.vertcat(*[M[i, j] for i in range(n) for j in range(i, n)])


def n_upper(n):
    return n * (n + 1) // 2


def ekf_predict(x, P, x_next, Q):
    """x⁻ = f(x), P⁻ = F P Fᵀ + Q with F = ∂f/∂x (Eq. 32–33)."""
    F = ca.jacobian(x_next, x)
    return x_next, ca.mtimes([F, P, F.T]) + Q


def ekf_update_sequential(x, P, z, h, r, H=None):
    """Eq. 34–36 for R = r I, one measurement component at a time: the same x⁺, P⁺, S and NIS in exact
    arithmetic as the batch form K = P Hᵀ S⁻¹ (it is the LDLᵀ factorization of S applied in place), with fewer
    operations and far fewer values alive at once (P, x, one column), so an MCU keeps it in registers.

    Component i, with P_i the covariance after components 0..i−1 and c_i = P_i H_iᵀ:
      s_i = H_i c_i + r,  ν_i = y_i − Σ_{j<i} (H_i c_j / s_j) ν_j  (y_i minus the part already used),
      x += c_i ν_i / s_i,  P_{i+1} = P_i − c_i c_iᵀ / s_i,  NIS = Σ ν_i² / s_i,
    and S itself from the same dot products: S_ij = H_j c_i + Σ_{l<i} (H_i c_l)(H_j c_l) / s_l (i ≤ j).
    H, if given, is ∂h/∂x in a closed form (cheaper than differentiating h).
    """
    H = ca.jacobian(h, x) if H is None else H
    m, n = H.shape
    y = z - h
    x_new, Pi = x, P
    s, inv_s, nu, cross = [], [], [], {}  # cross[(j, i)] = H_j c_i
    nis = 0
    for i in range(m):
        c = ca.mtimes(Pi, H[i, :].T)
        for j in range(i, m):
            cross[(j, i)] = ca.mtimes(H[j, :], c)
        s.append(cross[(i, i)] + r)
        inv_s.append(1 / s[i])
        nu.append(y[i] - sum(cross[(i, j)] * inv_s[j] * nu[j] for j in range(i)))
        k = c * inv_s[i]
        x_new = x_new + k * nu[i]
        nis = nis + nu[i] * nu[i] * inv_s[i]
        Pi = symmetric_from_upper(upper(Pi - ca.mtimes(k, c.T)), n)  # only the upper triangle is computed
    S = [[None] * m for _ in range(m)]
    for i in range(m):
        for j in range(i, m):
            S[i][j] = S[j][i] = (cross[(j, i)] + (r if i == j else 0)
                                 + sum(cross[(i, l)] * cross[(j, l)] * inv_s[l] for l in range(i)))
    S = ca.vertcat(*[ca.horzcat(*row) for row in S])
    return x_new, Pi, y, S, nis


# Variance of P along q. No measurement sees the norm of q (H q = 0 for both models), predictions keep
# this variance constant and updates carry it along, so it never affects the estimate: its only job is
# to keep P positive definite and well conditioned. Far above float rounding of P (~1e-11), far below
# the yaw variance's range, so the float cancellations in P Hᵀ (H q = 0) stay small.
NORM_VAR = 1e-6


def renormalized_covariance(q_raw, q_unit, P):
    """P carried through q ↦ q/‖q‖: J P Jᵀ with J = (I − q̂q̂ᵀ)/‖q‖, plus NORM_VAR along q̂.

    In exact arithmetic this changes nothing but the scale (the variance along q is NORM_VAR already and
    uncorrelated with the rest), but in float that variance is the small difference of large entries
    once the yaw variance grows (IMU-only), and it would decay until P looked singular. Re-imposing it
    every prediction keeps P's conditioning at (largest variance)/NORM_VAR for good.
    With M = P/‖q‖², v = M q̂ and a = q̂ᵀ v: J P Jᵀ + N q̂q̂ᵀ = M − v q̂ᵀ − q̂ vᵀ + (a + N) q̂q̂ᵀ.
    """
    M = P / ca.sumsqr(q_raw)
    v = ca.mtimes(M, q_unit)
    a = ca.dot(q_unit, v)
    return M - ca.mtimes(v, q_unit.T) - ca.mtimes(q_unit, v.T) + (a + NORM_VAR) * ca.mtimes(q_unit, q_unit.T)


@dataclass(frozen=True)
class FilterOptions:
    transition: str = "linear"  # "linear" (Eq. 21/24) or "exact" (Eq. 20)
    heading: str = "full"       # "full" ([c, s]/‖(c, s)‖) or "paper" (Eq. 31)

    def __post_init__(self):
        if self.transition not in process.TRANSITIONS:
            raise ValueError(f"transition must be one of {sorted(process.TRANSITIONS)}")
        if self.heading not in measurement.HEADINGS:
            raise ValueError(f"heading must be one of {sorted(measurement.HEADINGS)}")


def _signed_sum(terms):
    """Σ s·x over (s, x), s = ±1, as additions and subtractions only (a positive term first)."""
    terms = sorted(terms, key=lambda t: -t[0])
    if terms[0][0] < 0:
        return -_signed_sum([(1, x) for _, x in terms])
    total = terms[0][1]
    for sign, x in terms[1:]:
        total = total + x if sign > 0 else total - x
    return total


# B[i][j] = L(e_i) R(e_j) for the unit quaternions e_1..e_3 (L, R: left and right product matrices):
# symmetric, four entries ±1 each, and with I a basis of the symmetric 4×4 matrices.
_E = np.eye(4)
_B = [[np.array(ca.mtimes(left_product_matrix(_E[i]), right_product_matrix(_E[j]))).astype(int)
       for j in (1, 2, 3)] for i in (1, 2, 3)]


def right_congruence(d, P):
    """R(d) P R(d)ᵀ for a symmetric P, R(d) the matrix of v ↦ v ⊗ d: ~100 operations instead of ~180.

    Write P = p I + Σ_ij M_ij B_ij. L(e_i) commutes with R(d), and R(d) R(e_j) R(d)ᵀ = R(d* ⊗ e_j ⊗ d),
    so the congruence only maps p ↦ ‖d‖² p and M ↦ M C, C = ‖d‖² Rot(d) (Rot: v ↦ d ⊗ v ⊗ d*/‖d‖²),
    a 3×3 product. M_ij = tr(B_ij P)/4 is a signed sum of two off-diagonal entries of P (i ≠ j) or of
    the four diagonal ones (i = j). Identical to the 4×4 products in exact arithmetic, for any d and P.
    """
    X = [[None] * 3 for _ in range(3)]  # X = 2 M, and C/2 below, so that X (C/2) = M C
    for i in range(3):
        for j in range(3):
            B = _B[i][j]
            if i == j:
                X[i][j] = 0.5 * _signed_sum([(B[a, a], P[a, a]) for a in range(4)])
            else:
                X[i][j] = _signed_sum([(B[a, b], P[a, b]) for a in range(4) for b in range(a + 1, 4) if B[a, b]])
    d0, d1, d2, d3 = d[0], d[1], d[2], d[3]
    dd = ca.sumsqr(d)
    half = 0.5 * dd
    C_half = ca.vertcat(
        ca.horzcat(d0 * d0 + d1 * d1 - half, d1 * d2 - d0 * d3, d1 * d3 + d0 * d2),
        ca.horzcat(d1 * d2 + d0 * d3, d0 * d0 + d2 * d2 - half, d2 * d3 - d0 * d1),
        ca.horzcat(d1 * d3 - d0 * d2, d2 * d3 + d0 * d1, d0 * d0 + d3 * d3 - half))
    M_new = ca.mtimes(ca.vertcat(*[ca.horzcat(*row) for row in X]), C_half)
    p_new = 0.25 * dd * (P[0, 0] + P[1, 1] + P[2, 2] + P[3, 3])
    rows = [[None] * 4 for _ in range(4)]
    for a in range(4):
        for b in range(a, 4):
            terms = [(_B[i][j][a, b], M_new[i, j]) for i in range(3) for j in range(3) if _B[i][j][a, b]]
            rows[a][b] = rows[b][a] = _signed_sum(terms if a != b else [(1, p_new)] + terms)
    return ca.vertcat(*[ca.horzcat(*r) for r in rows])


def carry_covariance(q, q_new, P):
    """P, the covariance of an update made at the unit q, re-expressed at the unit result q_new.

    The additive update q + K y moves the state, but P still describes errors around q: its yaw
    direction [0, 0, 0, 1] ⊗ q is no longer the yaw direction at q_new, so later accelerometer updates
    would see part of the (large, unobservable) yaw variance as tilt and feed it back into yaw.
    T = right multiplication by d = q* ⊗ q_new maps q to q_new and v ⊗ q to v ⊗ q_new for every world-frame
    error v, so T P Tᵀ is the same world-frame uncertainty around the new state (T is orthogonal).
    """
    return right_congruence(multiply(conjugate(q), q_new), P)


def _function(name, inputs, outputs):
    """A CasADi Function whose outputs share their common subexpressions."""
    names_in = [n for n, _ in inputs]
    names_out = [n for n, _ in outputs]
    expr = ca.cse([e for _, e in outputs])
    return ca.Function(name, [s for _, s in inputs], expr, names_in, names_out)


def attitude_kernels(options=FilterOptions()):
    """The four kernels of the paper's filter: init, predict, update_accel, update_heading."""
    q = ca.SX.sym("q", 4)
    p = ca.SX.sym("P", n_upper(4))
    P = symmetric_from_upper(p, 4)

    # Init takes [cos, sin] of the half roll, pitch and yaw, computed by the runtime (roll = atan2(ay, az),
    # pitch = atan2(-ax, sqrt(ay^2 + az^2))): the float runtime uses its own trigonometry so an MCU and
    # a PC give bit-identical results (their libm sinf/cosf/atan2f differ in the last bit).
    half = ca.SX.sym("half_cs", 6)
    tilt_var = ca.SX.sym("tilt_var")
    yaw_var = ca.SX.sym("yaw_var")
    q_init = from_half_angles(*[half[i] for i in range(6)])
    # P0 = ¼ Ξ diag(σt², σt², σψ²) Ξᵀ + σr² q qᵀ = ¼ σt² ‖q‖² I + ¼ (σψ² − σt²) ξ3 ξ3ᵀ + (σr² − ¼ σt²) q qᵀ,
    # ξ3 = Ξ's yaw column, because Ξ Ξᵀ + q qᵀ = ‖q‖² I (see process.process_noise).
    xi3 = xi(q_init)[:, 2]
    P_init = (0.25 * (tilt_var * ca.sumsqr(q_init) * ca.SX.eye(4) + (yaw_var - tilt_var) * ca.mtimes(xi3, xi3.T))
              + (NORM_VAR - 0.25 * tilt_var) * ca.mtimes(q_init, q_init.T))
    init = _function("init", [("half_cs", half), ("tilt_var", tilt_var), ("yaw_var", yaw_var)],
                     [("q", q_init), ("P", upper(P_init))])

    acc = ca.SX.sym("acc", 3)
    w = ca.SX.sym("gyro", 3)
    dt = ca.SX.sym("dt")
    gyro_var = ca.SX.sym("gyro_var")
    q_next = process.predict_state(q, w, dt, options.transition)
    Q = process.process_noise(q, w, dt, gyro_var, options.transition)
    q_pred, P_pred = ekf_predict(q, P, q_next, Q)
    q_out = normalize(q_pred)
    predict = _function("predict", [("q", q), ("P", p), ("gyro", w), ("dt", dt), ("gyro_var", gyro_var)],
                        [("q_out", q_out), ("P_out", upper(renormalized_covariance(q_pred, q_out, P_pred)))])

    g = ca.SX.sym("g")
    accel_var = ca.SX.sym("accel_var")
    qa, Pa, ya, Sa, nisa = ekf_update_sequential(q, P, acc, measurement.h_accel(q, g), accel_var,
                                                 measurement.jacobian_accel(q, g))
    qa = normalize(qa)
    update_accel = _function(
        "update_accel", [("q", q), ("P", p), ("acc", acc), ("accel_var", accel_var), ("g", g)],
        [("q_out", qa), ("P_out", upper(carry_covariance(q, qa, Pa))), ("innovation", ya), ("S", upper(Sa)),
         ("nis", nisa)])

    zh = ca.SX.sym("z", 2)
    heading_var = ca.SX.sym("heading_var")
    h_h = measurement.HEADINGS[options.heading](q)
    qh, Ph, yh, Sh, nish = ekf_update_sequential(q, P, zh, h_h, heading_var)
    qh = normalize(qh)
    update_heading = _function(
        "update_heading", [("q", q), ("P", p), ("z", zh), ("heading_var", heading_var)],
        [("q_out", qh), ("P_out", upper(carry_covariance(q, qh, Ph))), ("innovation", yh), ("S", upper(Sh)),
         ("nis", nish)])

    return [init, predict, update_accel, update_heading]
