"""Whole EKF steps as symbolic functions, so the generated C does the complete algebra at once.

The paper's filter has a 4-state quaternion with a 4×4 covariance P. Every one of its steps keeps P of
the form  P = E(q) Σ E(q)ᵀ + NORM_VAR q qᵀ,  E(q) = [e1 ⊗ q, e2 ⊗ q, e3 ⊗ q] (quaternion.tangent_basis),
with Σ the 3×3 covariance of world-frame attitude errors δ (q + E δ, a rotation by 2δ):

- prediction: F is right multiplication by the increment δω (process.py), so F E(q) = E(F q) and F q ∥ q⁻:
  F P Fᵀ keeps Σ, scaled by ‖F q‖², which the renormalization (J = (I − q̂q̂ᵀ)/‖F q‖) removes again; Q
  adds E(q̂)ᵀ Q E(q̂), and the variance along q̂ is re-imposed as NORM_VAR;
- update: both measurement models are blind to ‖q‖ (H q = 0), so P Hᵀ = E Σ (H E)ᵀ, the update of P is
  E (Σ − Σ Hδᵀ S⁻¹ Hδ Σ) Eᵀ + NORM_VAR q qᵀ with Hδ = H E (3 columns), and the covariance carry to the
  new state (v ↦ v ⊗ q* ⊗ q⁺, which maps E(q) to E(q⁺) and q to q⁺) leaves Σ as it is.

So the kernels keep q and Σ (6 numbers instead of P's 10) and give the same q and P in exact arithmetic
(tests/test_model.py and the cross-check against the 4-state reference in pyref show it numerically),
for a fraction of the work: no 4×4 congruences, no carry, and 3 instead of 4 columns in every update.
Σ travels as its upper triangle (row by row): Σ00 Σ01 Σ02 Σ11 Σ12 Σ22.
"""
from dataclasses import dataclass

import casadi as ca

from . import measurement, process
from .quaternion import from_half_angles, normalize, rotation_scaled, tangent_basis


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


def ekf_update_sequential(P, y, H, r, consider=None):
    """Eq. 34–36 for R = r I in the error coordinates (state error 0 before the update), one measurement
    component at a time: the same correction, P⁺, S and NIS in exact arithmetic as the batch form
    K = P Hᵀ S⁻¹ (it is the LDLᵀ factorization of S applied in place), with fewer operations and fewer
    values alive at once (P, the correction, one column), so an MCU keeps them in registers.

    Component i, with P_i the covariance after components 0..i−1 and c_i = P_i H_iᵀ:
      s_i = H_i c_i + r,  ν_i = y_i − Σ_{j<i} (H_i c_j / s_j) ν_j  (y_i minus the part already used),
      δ += c_i ν_i / s_i,  P_{i+1} = P_i − c_i c_iᵀ / s_i,  NIS = Σ ν_i² / s_i,
    and S itself from the same dot products: S_ij = H_j c_i + Σ_{l<i} (H_i c_l)(H_j c_l) / s_l (i ≤ j).
    Returns the correction δ, P⁺, S and the NIS.

    consider: a unit direction w the update must not estimate (Schmidt's consider update, K' = (I − wwᵀ) K).
    The Joseph form of that gain reduces to the optimal P⁺ plus one rank-one term: with C = K S Kᵀ =
    Σ c_i c_iᵀ / s_i the optimal update's reduction, (I − K'H) P (I − K'H)ᵀ + K' R K'ᵀ = P − C + (wᵀCw) wwᵀ
    (docs/bias_filter.md), and wᵀCw = Σ (w·c_i)² / s_i is summed here, non-negative by construction.
    """
    m, n = H.shape
    delta, Pi = ca.SX.zeros(n, 1), P
    inv_s, nu, cross = [], [], {}  # cross[(j, i)] = H_j c_i
    nis = kept = 0
    for i in range(m):
        c = ca.mtimes(Pi, H[i, :].T)
        for j in range(i, m):
            cross[(j, i)] = ca.mtimes(H[j, :], c)
        inv_s.append(1 / (cross[(i, i)] + r))
        if consider is not None:
            kept = kept + ca.mtimes(consider.T, c) ** 2 * inv_s[i]
        nu.append(y[i] - sum(cross[(i, j)] * inv_s[j] * nu[j] for j in range(i)))
        k = c * inv_s[i]
        delta = delta + k * nu[i]
        nis = nis + nu[i] * nu[i] * inv_s[i]
        Pi = symmetric_from_upper(upper(Pi - ca.mtimes(k, c.T)), n)  # only the upper triangle is computed
    if consider is not None:
        delta = delta - consider * ca.mtimes(consider.T, delta)
        Pi = symmetric_from_upper(upper(Pi + ca.mtimes(kept * consider, consider.T)), n)
    return delta, Pi, innovation_covariance(cross, inv_s, r, m), nis


def innovation_covariance(cross, inv_s, r, m):
    """The joint S = H P Hᵀ + r I of a sequential update (i ≤ j), from its products cross[(j, i)] = H_j c_i
    (c_i = P_i H_iᵀ, P_i after the i earlier components) and inv_s[l] = 1/s_l:
    S_ij = H_j c_i + r δ_ij + Σ_{l<i} (H_i c_l)(H_j c_l)/s_l (P_i = P − Σ_{l<i} c_l c_lᵀ/s_l)."""
    S = [[None] * m for _ in range(m)]
    for i in range(m):
        for j in range(i, m):
            S[i][j] = S[j][i] = (cross[(j, i)] + (r if i == j else 0)
                                 + sum(cross[(i, l)] * cross[(j, l)] * inv_s[l] for l in range(i)))
    return ca.vertcat(*[ca.horzcat(*row) for row in S])


# Variance of P along q. No measurement sees the norm of q (H q = 0 for both models), so it never
# affects the estimate; it makes the 4×4 P (hfk_covariance, pyref) positive definite. The kernels keep
# Σ only, where it does not appear.
NORM_VAR = 1e-6


@dataclass(frozen=True)
class FilterOptions:
    transition: str = "linear"  # "linear" (Eq. 21/24) or "exact" (Eq. 20)
    heading: str = "full"       # "full" ([c, s]/‖(c, s)‖) or "paper" (Eq. 31)

    def __post_init__(self):
        if self.transition not in process.TRANSITIONS:
            raise ValueError(f"transition must be one of {sorted(process.TRANSITIONS)}")
        if self.heading not in measurement.HEADINGS:
            raise ValueError(f"heading must be one of {sorted(measurement.HEADINGS)}")


def _function(name, inputs, outputs):
    """A CasADi Function whose outputs share their common subexpressions."""
    names_in = [n for n, _ in inputs]
    names_out = [n for n, _ in outputs]
    expr = ca.cse([e for _, e in outputs])
    return ca.Function(name, [s for _, s in inputs], expr, names_in, names_out)


def _update(name, q, sigma, y, H, r, inputs):
    """An update kernel: Eq. 34–36 on Σ, then q⁺ = normalize(q + E(q) δ)."""
    Sigma = symmetric_from_upper(sigma, 3)
    delta, Sigma_new, S, nis = ekf_update_sequential(Sigma, y, H, r)
    q_new = normalize(q + ca.mtimes(tangent_basis(q), delta))
    return _function(name, [("q", q), ("Sigma", sigma)] + inputs,
                     [("q_out", q_new), ("Sigma_out", upper(Sigma_new)), ("innovation", y), ("S", upper(S)),
                      ("nis", nis)])


def attitude_kernels(options=FilterOptions()):
    """The kernels of the paper's filter: init, predict, update_accel, update_heading, and covariance
    (the 4×4 P of the state, for the getters)."""
    q = ca.SX.sym("q", 4)
    sigma = ca.SX.sym("Sigma", n_upper(3))
    Sigma = symmetric_from_upper(sigma, 3)

    # Init takes [cos, sin] of the half roll, pitch and yaw, computed by the runtime (roll = atan2(ay, az),
    # pitch = atan2(-ax, sqrt(ay^2 + az^2))): the float runtime uses its own trigonometry so an MCU and
    # a PC give bit-identical results (their libm sinf/cosf/atan2f differ in the last bit).
    half = ca.SX.sym("half_cs", 6)
    tilt_var = ca.SX.sym("tilt_var")
    yaw_var = ca.SX.sym("yaw_var")
    q_init = from_half_angles(*[half[i] for i in range(6)])
    # Body-frame angle errors of variance diag(σt², σt², σψ²), halved (δ is half the angle) and seen in
    # the world frame: ¼ R diag Rᵀ = ¼ (σt² I + (σψ² − σt²) u uᵀ), u = R e_z (q_init is unit).
    u = rotation_scaled(q_init)[:, 2]
    Sigma_init = 0.25 * (tilt_var * ca.SX.eye(3) + (yaw_var - tilt_var) * ca.mtimes(u, u.T))
    init = _function("init", [("half_cs", half), ("tilt_var", tilt_var), ("yaw_var", yaw_var)],
                     [("q", q_init), ("Sigma", upper(Sigma_init))])

    w = ca.SX.sym("gyro", 3)
    dt = ca.SX.sym("dt")
    gyro_var = ca.SX.sym("gyro_var")
    q_pred = process.predict_state(q, w, dt, options.transition)
    q_out = normalize(q_pred)
    Q = process.tangent_process_noise(q, q_out, w, dt, gyro_var, options.transition)
    predict = _function("predict", [("q", q), ("Sigma", sigma), ("gyro", w), ("dt", dt), ("gyro_var", gyro_var)],
                        [("q_out", q_out), ("Sigma_out", upper(Sigma + Q / ca.sumsqr(q_pred)))])

    acc = ca.SX.sym("acc", 3)
    g = ca.SX.sym("g")
    accel_var = ca.SX.sym("accel_var")
    update_accel = _update("update_accel", q, sigma, acc - measurement.h_accel(q, g),
                           measurement.tangent_jacobian_accel(q, g), accel_var,
                           [("acc", acc), ("accel_var", accel_var), ("g", g)])

    zh = ca.SX.sym("z", 2)
    heading_var = ca.SX.sym("heading_var")
    h_h = measurement.HEADINGS[options.heading](q)
    update_heading = _update("update_heading", q, sigma, zh - h_h, measurement.tangent_jacobian_heading(q, h_h),
                             heading_var, [("z", zh), ("heading_var", heading_var)])

    E = tangent_basis(q)
    P = ca.mtimes([E, Sigma, E.T]) + NORM_VAR * ca.mtimes(q, q.T)
    covariance = _function("covariance", [("q", q), ("Sigma", sigma)], [("P", upper(P))])
    return [init, predict, update_accel, update_heading, covariance]
