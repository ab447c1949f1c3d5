"""The CasADi model against the paper's equations, written out independently here, and finite differences."""
import casadi as ca
import numpy as np
import pytest

from hoverfuse.model import measurement, process
from hoverfuse.model.ekf import NORM_VAR, FilterOptions, attitude_kernels, symmetric_from_upper, upper
from hoverfuse.model.quaternion import omega, xi

Q_SYM = ca.SX.sym("q", 4)
W_SYM = ca.SX.sym("w", 3)
DT_SYM = ca.SX.sym("dt")


def random_quaternions(rng, n=20):
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def numeric(expr, *syms):
    return ca.Function("f", list(syms), [expr])


def hamilton(p, q):
    p0, pv, q0, qv = p[0], np.asarray(p[1:]), q[0], np.asarray(q[1:])
    return np.concatenate([[p0 * q0 - pv @ qv], p0 * qv + q0 * pv + np.cross(pv, qv)])


def rotation(q):
    q0, q1, q2, q3 = q
    return np.array([
        [q0*q0 + q1*q1 - q2*q2 - q3*q3, 2*(q1*q2 - q0*q3), 2*(q1*q3 + q0*q2)],
        [2*(q1*q2 + q0*q3), q0*q0 - q1*q1 + q2*q2 - q3*q3, 2*(q2*q3 - q0*q1)],
        [2*(q1*q3 - q0*q2), 2*(q2*q3 + q0*q1), q0*q0 - q1*q1 - q2*q2 + q3*q3]])


def quat_exp(v):
    v = np.asarray(v, dtype=float)
    a = np.linalg.norm(v)
    return np.concatenate([[np.cos(a)], np.sin(a) * v / a]) if a > 0 else np.array([1.0, 0, 0, 0])


def test_omega_is_the_hamilton_product_eq16_17():
    rng = np.random.default_rng(7)
    f_omega = numeric(omega(W_SYM), W_SYM)
    f_xi = numeric(xi(Q_SYM), Q_SYM)
    for q in random_quaternions(rng):
        w = rng.normal(size=3)
        expected = hamilton(q, np.concatenate([[0.0], w]))
        np.testing.assert_allclose(np.array(f_omega(w)) @ q, expected, atol=1e-14)
        np.testing.assert_allclose(np.array(f_xi(q)) @ w, expected, atol=1e-14)


@pytest.mark.parametrize("transition", ["linear", "exact"])
def test_transitions_eq20_eq21(transition):
    rng = np.random.default_rng(8)
    f = numeric(process.predict_state(Q_SYM, W_SYM, DT_SYM, transition), Q_SYM, W_SYM, DT_SYM)
    for q in random_quaternions(rng, 10):
        w, dt = rng.normal(size=3), 0.005
        exact = hamilton(q, quat_exp(0.5 * w * dt))  # q ⊗ exp(½ω Δt): the solution of Eq. 16
        got = np.array(f(q, w, dt)).ravel()
        if transition == "exact":
            np.testing.assert_allclose(got, exact, atol=1e-15)
        else:
            linear = q + 0.5 * dt * hamilton(q, np.concatenate([[0.0], w]))
            np.testing.assert_allclose(got, linear, atol=1e-15)
            # first order: the error is O((|ω|Δt)²)
            assert np.linalg.norm(got - exact) < (np.linalg.norm(w) * dt) ** 2
    # the exact form is smooth through ω = 0 (its series branch): no NaN, identity at 0
    np.testing.assert_allclose(np.array(f([1, 0, 0, 0], [0, 0, 0], 0.005)).ravel(), [1, 0, 0, 0])
    np.testing.assert_allclose(np.array(f([1, 0, 0, 0], [1e-9, 0, 0], 0.005)).ravel(),
                               [1, 0.5e-9 * 0.005, 0, 0], atol=1e-20)


@pytest.mark.parametrize("transition", ["linear", "exact"])
def test_process_noise_is_G_sigma_Gt(transition):
    rng = np.random.default_rng(9)
    var = ca.SX.sym("var")
    f_q = numeric(process.process_noise(Q_SYM, W_SYM, DT_SYM, var, transition), Q_SYM, W_SYM, DT_SYM, var)
    f_x = numeric(process.predict_state(Q_SYM, W_SYM, DT_SYM, transition), Q_SYM, W_SYM, DT_SYM)
    for q in random_quaternions(rng, 5):
        w, dt, v = rng.normal(size=3), 0.005, 3e-4
        G = np.empty((4, 3))
        for j in range(3):
            e = np.zeros(3)
            e[j] = 1e-6
            G[:, j] = (np.array(f_x(q, w + e, dt)) - np.array(f_x(q, w - e, dt))).ravel() / 2e-6
        np.testing.assert_allclose(np.array(f_q(q, w, dt, v)), v * G @ G.T, atol=1e-14)
        if transition == "linear":
            X = np.array([[-q[1], -q[2], -q[3]], [q[0], -q[3], q[2]], [q[3], q[0], -q[1]], [-q[2], q[1], q[0]]])
            np.testing.assert_allclose(np.array(f_q(q, w, dt, v)), v * dt * dt / 4 * X @ X.T, atol=1e-18)


def test_h_accel_is_gravity_in_the_body_frame_eq25_26():
    rng = np.random.default_rng(10)
    g = ca.SX.sym("g")
    f = numeric(measurement.h_accel(Q_SYM, g), Q_SYM, g)
    for q in random_quaternions(rng):
        np.testing.assert_allclose(np.array(f(q, 9.81)).ravel(), rotation(q).T @ [0, 0, 9.81], atol=1e-13)


def test_filter_accel_model_is_eq26_on_unit_q_and_norm_blind():
    rng = np.random.default_rng(11)
    g = ca.SX.sym("g")
    f = numeric(measurement.h_accel(Q_SYM, g), Q_SYM, g)
    f_paper = numeric(measurement.h_accel_paper(Q_SYM, g), Q_SYM, g)
    f_H = numeric(ca.jacobian(measurement.h_accel(Q_SYM, 9.81), Q_SYM), Q_SYM)
    for q in random_quaternions(rng, 5):
        np.testing.assert_allclose(np.array(f(q, 9.81)), np.array(f_paper(q, 9.81)), atol=1e-14)
        np.testing.assert_allclose(np.array(f(2.5 * q, 9.81)), np.array(f(q, 9.81)), atol=1e-13)
        np.testing.assert_allclose(np.array(f_H(q)) @ q, 0.0, atol=1e-13)


def yaw_quaternion(psi, tilt=(0.05, -0.03)):
    """q with yaw psi and a small roll/pitch (R = Rz Ry Rx)."""
    qz = np.array([np.cos(psi / 2), 0, 0, np.sin(psi / 2)])
    qy = np.array([np.cos(tilt[1] / 2), 0, np.sin(tilt[1] / 2), 0])
    qx = np.array([np.cos(tilt[0] / 2), np.sin(tilt[0] / 2), 0, 0])
    return hamilton(hamilton(qz, qy), qx)


EDGES = [np.pi / 2 - 1e-3, np.pi / 2 + 1e-3, -np.pi / 2 - 1e-3, -np.pi / 2 + 1e-3, np.pi - 1e-3, -np.pi + 1e-3, 0.0]


@pytest.mark.parametrize("psi", EDGES)
def test_heading_models_around_the_folds_eq28_31(psi):
    full = numeric(measurement.h_heading_full(Q_SYM), Q_SYM)
    paper = numeric(measurement.h_heading_paper(Q_SYM), Q_SYM)
    q = yaw_quaternion(psi)
    np.testing.assert_allclose(np.array(full(q)).ravel(), [np.cos(psi), np.sin(psi)], atol=1e-12)
    # Eq. 31 is [cos ψ, sin ψ] only for |ψ| < π/2: beyond it, the antipode
    sign = 1.0 if abs(psi) < np.pi / 2 else -1.0
    np.testing.assert_allclose(np.array(paper(q)).ravel(), sign * np.array([np.cos(psi), np.sin(psi)]), atol=1e-12)


def test_full_heading_is_continuous_across_pi():
    full = numeric(measurement.h_heading_full(Q_SYM), Q_SYM)
    a = np.array(full(yaw_quaternion(np.pi - 1e-6))).ravel()
    b = np.array(full(yaw_quaternion(-np.pi + 1e-6))).ravel()
    assert np.linalg.norm(a - b) < 3e-6


def finite_difference_jacobian(f, x, eps=1e-6):
    cols = []
    for j in range(len(x)):
        e = np.zeros(len(x))
        e[j] = eps
        cols.append((np.array(f(x + e)).ravel() - np.array(f(x - e)).ravel()) / (2 * eps))
    return np.stack(cols, axis=1)


@pytest.mark.parametrize("model", ["accel", "full", "paper"])
def test_casadi_jacobians_match_finite_differences(model):
    rng = np.random.default_rng(12)
    h = measurement.h_accel(Q_SYM, 9.81) if model == "accel" else measurement.HEADINGS[model](Q_SYM)
    f_h = numeric(h, Q_SYM)
    f_H = numeric(ca.jacobian(h, Q_SYM), Q_SYM)
    for q in random_quaternions(rng, 10):
        np.testing.assert_allclose(np.array(f_H(q)), finite_difference_jacobian(f_h, q), atol=1e-7)


def test_packed_covariance_round_trip():
    p = ca.SX.sym("p", 10)
    f = numeric(upper(symmetric_from_upper(p, 4)), p)
    values = np.arange(10.0)
    np.testing.assert_array_equal(np.array(f(values)).ravel(), values)


def tangent(q):
    """E(q) = [e_i ⊗ q] (4×3), written out here."""
    return np.stack([hamilton(np.eye(4)[i], q) for i in (1, 2, 3)], axis=1)


def right_product(d):
    """The matrix of v ↦ v ⊗ d."""
    return np.stack([hamilton(e, d) for e in np.eye(4)], axis=1)


@pytest.mark.parametrize("model", ["accel", "full", "paper"])
def test_tangent_jacobians_are_H_times_E_for_any_norm(model):
    rng = np.random.default_rng(13)
    h = measurement.h_accel(Q_SYM, 9.81) if model == "accel" else measurement.HEADINGS[model](Q_SYM)
    Ht = (measurement.tangent_jacobian_accel(Q_SYM, 9.81) if model == "accel"
          else measurement.tangent_jacobian_heading(Q_SYM, h))
    f_H, f_Ht = numeric(ca.jacobian(h, Q_SYM), Q_SYM), numeric(Ht, Q_SYM)
    for q in random_quaternions(rng, 10) * rng.uniform(0.5, 2.0, (10, 1)):
        np.testing.assert_allclose(np.array(f_Ht(q)), np.array(f_H(q)) @ tangent(q), atol=1e-12)
    if model == "accel":  # gravity is blind to rotations about the vertical
        np.testing.assert_array_equal(np.array(f_Ht(random_quaternions(rng, 1)[0]))[:, 2], 0.0)


@pytest.mark.parametrize("transition", ["linear", "exact"])
def test_tangent_process_noise_is_Q_in_error_coordinates(transition):
    rng = np.random.default_rng(14)
    var = ca.SX.sym("var")
    q_out = ca.SX.sym("q_out", 4)
    f_Q = numeric(process.process_noise(Q_SYM, W_SYM, DT_SYM, var, transition), Q_SYM, W_SYM, DT_SYM, var)
    f_T = numeric(process.tangent_process_noise(Q_SYM, q_out, W_SYM, DT_SYM, var, transition),
                  Q_SYM, q_out, W_SYM, DT_SYM, var)
    for q in random_quaternions(rng, 5):
        w, dt, v = rng.normal(size=3) * 3, 0.01, 3e-4
        qo = hamilton(q, quat_exp(0.5 * w * dt))  # any unit q_out
        E = tangent(qo)
        np.testing.assert_allclose(np.array(f_T(q, qo, w, dt, v)), E.T @ np.array(f_Q(q, w, dt, v)) @ E,
                                   atol=1e-18)


def four_state_covariance(q, Sigma):
    return tangent(q) @ Sigma @ tangent(q).T + NORM_VAR * np.outer(q, q)


def random_sigma(rng):
    A = rng.normal(size=(3, 3)) * 0.05
    return A @ A.T + 1e-4 * np.eye(3)


@pytest.mark.parametrize("transition", ["linear", "exact"])
def test_predict_kernel_is_the_4_state_prediction_eq32_33(transition):
    """q⁻ = Fq/‖Fq‖, P⁻ = J (F P Fᵀ + Q) Jᵀ + NORM_VAR q̂q̂ᵀ, J = (I − q̂q̂ᵀ)/‖Fq‖, with numpy here."""
    rng = np.random.default_rng(15)
    kernels = attitude_kernels(FilterOptions(transition=transition))
    predict, covariance = kernels[1], kernels[4]
    f_Q = numeric(process.process_noise(Q_SYM, W_SYM, DT_SYM, 3e-4, transition), Q_SYM, W_SYM, DT_SYM)
    iu3 = np.triu_indices(3)
    for q in random_quaternions(rng, 5):
        Sigma, w, dt = random_sigma(rng), rng.normal(size=3) * 3, 0.01
        P = four_state_covariance(q, Sigma)
        F = np.eye(4) + 0.5 * dt * np.array(numeric(omega(W_SYM), W_SYM)(w)) if transition == "linear" else \
            right_product(quat_exp(0.5 * w * dt))
        qp = F @ q
        qh = qp / np.linalg.norm(qp)
        J = (np.eye(4) - np.outer(qh, qh)) / np.linalg.norm(qp)
        P_expected = J @ (F @ P @ F.T + np.array(f_Q(q, w, dt))) @ J.T + NORM_VAR * np.outer(qh, qh)
        q_out, s_out = predict(q, Sigma[iu3], w, dt, 3e-4)
        np.testing.assert_allclose(np.array(q_out).ravel(), qh, atol=1e-15)
        P_out = np.array(covariance(q_out, s_out)).ravel()
        np.testing.assert_allclose(P_out, P_expected[np.triu_indices(4)], atol=1e-16)


@pytest.mark.parametrize("which", ["accel", "full", "paper"])
def test_update_kernels_are_the_4_state_update_eq34_36(which):
    """The kernel (sequential, on Σ) against Eq. 34–36 on the 4×4 P with numpy, then P carried to q⁺."""
    rng = np.random.default_rng(16)
    kernels = attitude_kernels(FilterOptions(heading="paper" if which == "paper" else "full"))
    update, covariance = (kernels[2] if which == "accel" else kernels[3]), kernels[4]
    h = measurement.h_accel(Q_SYM, 9.81) if which == "accel" else measurement.HEADINGS[which](Q_SYM)
    f_h, f_H = numeric(h, Q_SYM), numeric(ca.jacobian(h, Q_SYM), Q_SYM)
    for q in random_quaternions(rng, 5):
        Sigma = random_sigma(rng)
        P = four_state_covariance(q, Sigma)
        if which == "accel":
            z, r = np.array([0.3, -0.1, 9.7]), 0.25
        else:
            z, r = np.array([np.cos(0.4), np.sin(0.4)]), 0.01
        H = np.array(f_H(q))
        y = z - np.array(f_h(q)).ravel()
        S = H @ P @ H.T + r * np.eye(len(z))
        K = P @ H.T @ np.linalg.inv(S)
        x = q + K @ y
        x = x / np.linalg.norm(x)
        T = right_product(hamilton(q * [1, -1, -1, -1], x))  # v ↦ v ⊗ q* ⊗ x: the carry to x
        P_new = T @ (np.eye(4) - K @ H) @ P @ T.T
        args = (z, r, 9.81) if which == "accel" else (z, r)
        q_out, s_out, y_out, S_out, nis = update(q, Sigma[np.triu_indices(3)], *args)
        np.testing.assert_allclose(np.array(q_out).ravel(), x, atol=1e-14)
        np.testing.assert_allclose(np.array(covariance(q_out, s_out)).ravel(), P_new[np.triu_indices(4)],
                                   atol=1e-15)
        np.testing.assert_allclose(np.array(y_out).ravel(), y, atol=1e-14)
        np.testing.assert_allclose(np.array(S_out).ravel(), S[np.triu_indices(len(z))], atol=1e-14)
        assert float(nis) == pytest.approx(y @ np.linalg.solve(S, y), rel=1e-11)


def test_init_kernel_is_quarter_xi_sigma_xi_t():
    init, covariance = attitude_kernels()[0], attitude_kernels()[4]
    roll, pitch, yaw, t2, y2 = 0.2, -0.4, 2.5, 0.05 ** 2, 0.3 ** 2
    half = [np.cos(roll / 2), np.sin(roll / 2), np.cos(pitch / 2), np.sin(pitch / 2), np.cos(yaw / 2),
            np.sin(yaw / 2)]
    q, s = init(half, t2, y2)
    q = np.array(q).ravel()
    expected_q = hamilton(hamilton(quat_exp([0, 0, yaw / 2]), quat_exp([0, pitch / 2, 0])), quat_exp([roll / 2, 0, 0]))
    np.testing.assert_allclose(q, expected_q, atol=1e-15)
    X = np.array(numeric(xi(Q_SYM), Q_SYM)(q))
    P0 = 0.25 * X @ np.diag([t2, t2, y2]) @ X.T + NORM_VAR * np.outer(q, q)
    np.testing.assert_allclose(np.array(covariance(q, s)).ravel(), P0[np.triu_indices(4)], atol=1e-17)
