"""The numpy reference EKF: models, hand-derived Jacobians, Appendix A, filter behaviour, validation."""
import math

import numpy as np
import pytest

from hoverfuse.pyref.reference import ekf
from hoverfuse.pyref.reference import quaternion as Q
from hoverfuse.pyref.reference.ekf import Ekf, EkfSettings, Status

G0 = 9.81


def rand_q(rng):
    return Q.normalize(rng.normal(size=4))


def rand_spd(rng, scale=1e-2):
    A = rng.normal(size=(4, 4))
    return scale * (A @ A.T + 0.1 * np.eye(4))


def fd_jacobian(f, x, eps):
    """Central finite differences, one column per component of x."""
    x = np.asarray(x, dtype=float)
    cols = [(f(x + eps * e) - f(x - eps * e)) / (2 * eps) for e in np.eye(x.size)]
    return np.stack(cols, axis=-1)


def quats_with_c_away_from_zero(n, rng, margin=0.2):
    out = []
    while len(out) < n:
        q = rand_q(rng)
        if abs(q[0] ** 2 + q[1] ** 2 - q[2] ** 2 - q[3] ** 2) > margin:
            out.append(q)
    return out


# ------------------------------------------------------------------------------ P storage helpers

def test_pack_unpack_upper_order_and_symmetrize():
    rng = np.random.default_rng(31)
    P = np.arange(16.0).reshape(4, 4)
    np.testing.assert_array_equal(ekf.pack_upper(P), [0, 1, 2, 3, 5, 6, 7, 10, 11, 15])
    U = ekf.unpack_upper(ekf.pack_upper(P))
    np.testing.assert_array_equal(U, U.T)
    np.testing.assert_array_equal(np.triu(U), np.triu(P))
    np.testing.assert_array_equal(ekf.symmetrize_upper(P), U)  # lower triangle is ignored
    S = rand_spd(rng)
    np.testing.assert_array_equal(ekf.unpack_upper(ekf.pack_upper(S)), ekf.symmetrize_upper(S))


def test_functions_use_only_the_upper_triangle_of_P():
    rng = np.random.default_rng(32)
    q, w, P = rand_q(rng), rng.normal(size=3), rand_spd(rng)
    junk = P.copy()
    junk[np.tril_indices(4, -1)] = 123.0
    for exact in (False, True):
        a = ekf.predict(q, P, w, 0.01, 1e-4, exact)
        b = ekf.predict(q, junk, w, 0.01, 1e-4, exact)
        np.testing.assert_array_equal(a[1], b[1])
        np.testing.assert_array_equal(a[1], a[1].T)
    a = ekf.update_accel(q, P, [0.1, 0.2, 9.7], 0.25, G0)
    b = ekf.update_accel(q, junk, [0.1, 0.2, 9.7], 0.25, G0)
    np.testing.assert_array_equal(a[1], b[1])
    np.testing.assert_array_equal(a[1], a[1].T)


# ---------------------------------------------------------------------------- measurement models

def test_h_accel_is_gravity_in_body_frame():
    rng = np.random.default_rng(33)
    for _ in range(20):
        q = rand_q(rng)
        np.testing.assert_allclose(ekf.h_accel(q, G0), Q.to_rotation_matrix(q).T @ [0, 0, G0], atol=1e-13)
    np.testing.assert_allclose(ekf.h_accel([1, 0, 0, 0], G0), [0, 0, G0])  # +g on body z when level


@pytest.mark.parametrize("psi0", [0.0, math.pi / 2, -math.pi / 2, math.pi, -math.pi])
def test_h_heading_full_and_paper_around_quadrant_boundaries(psi0):
    rng = np.random.default_rng(34)
    for d in (-1e-3, -1e-7, 1e-7, 1e-3, 0.3, -0.3):
        psi = psi0 + d
        roll, pitch = rng.uniform(-0.5, 0.5, size=2)
        q = Q.from_euler(roll, pitch, psi)
        truth = np.array([math.cos(psi), math.sin(psi)])
        np.testing.assert_allclose(ekf.h_heading(q, "full"), truth, atol=1e-12)
        np.testing.assert_allclose(ekf.h_heading(q), truth, atol=1e-12)  # "full" is the default
        hp = ekf.h_heading(q, "paper")
        inside = abs(Q.wrap_angle(psi)) < math.pi / 2
        np.testing.assert_allclose(hp, truth if inside else -truth, atol=1e-12)
        # and it is Eq. 29-31 literally
        c = q[0] ** 2 + q[1] ** 2 - q[2] ** 2 - q[3] ** 2
        gam = 2 * (q[0] * q[3] + q[1] * q[2]) / c
        np.testing.assert_allclose(hp, np.array([1, gam]) / math.sqrt(1 + gam ** 2), atol=1e-12)


def test_h_heading_full_all_yaws_and_singularities():
    rng = np.random.default_rng(35)
    for psi in np.linspace(-math.pi, math.pi, 73):
        q = Q.from_euler(0.2, -0.3, psi)
        np.testing.assert_allclose(ekf.h_heading(q), [math.cos(psi), math.sin(psi)], atol=1e-12)
        assert abs(Q.wrap_angle(math.atan2(*ekf.h_heading(q)[::-1]) - Q.yaw(q))) < 1e-12
    s = math.sqrt(0.5)
    assert np.all(np.isnan(ekf.h_heading([s, 0, 0, s], "paper")))   # c = 0 exactly: Eq. 31 undefined
    assert np.all(np.isnan(ekf.H_heading([s, 0, 0, s], "paper")))
    np.testing.assert_allclose(ekf.h_heading([s, 0, 0, s]), [0, 1], atol=1e-15)
    assert np.all(np.isnan(ekf.h_heading([s, 0, s, 0])))             # pitch 90°: no heading
    with pytest.raises(ValueError):
        ekf.h_heading(rand_q(rng), "atan")


# ------------------------------------------------------------------------------------- Jacobians

def test_H_accel_vs_finite_differences():
    rng = np.random.default_rng(36)
    for _ in range(20):
        q = rng.normal(size=4)  # the polynomial model is defined off the unit sphere too
        num = fd_jacobian(lambda x: ekf.h_accel(x, G0), q, 1e-5)
        np.testing.assert_allclose(ekf.H_accel(q, G0), num, atol=1e-8)


@pytest.mark.parametrize("model", ["full", "paper"])
def test_H_heading_vs_finite_differences(model):
    rng = np.random.default_rng(37)
    for q in quats_with_c_away_from_zero(20, rng):
        q = q * rng.uniform(0.8, 1.2)
        num = fd_jacobian(lambda x: ekf.h_heading(x, model), q, 1e-6)
        np.testing.assert_allclose(ekf.H_heading(q, model), num, atol=1e-8)


def test_linear_transition_and_noise_jacobian_vs_quaternion_kinematics():
    rng = np.random.default_rng(38)
    for _ in range(10):
        q, w, dt = rand_q(rng), rng.normal(size=3), rng.uniform(1e-3, 0.1)
        step = lambda x, w_=w: x + 0.5 * dt * Q.multiply(x, np.r_[0.0, w_])  # Eq. 16, one Euler step
        np.testing.assert_allclose(ekf.transition_matrix(w, dt) @ q, step(q), atol=1e-15)
        np.testing.assert_allclose(ekf.transition_matrix(w, dt), fd_jacobian(step, q, 1e-3), atol=1e-12)
        num = fd_jacobian(lambda v: ekf.transition_matrix(v, dt) @ q, w, 1e-3)
        np.testing.assert_allclose(ekf.noise_jacobian(q, w, dt), num, atol=1e-12)
        np.testing.assert_allclose(ekf.noise_jacobian(q, w, dt), 0.5 * dt * Q.xi(q), atol=0)


@pytest.mark.parametrize("theta", [0.0, 1e-12, 1e-8, 5e-5, 9.99e-5, 1.001e-4, 1e-3, 0.0999, 0.1001, 0.5, 1.2, 1.7])
def test_exact_transition_and_noise_jacobian(theta):
    rng = np.random.default_rng(39)
    q, dt = rand_q(rng), 0.05
    n = Q.normalize(np.r_[0.0, rng.normal(size=3)])[1:]
    w = n * (2 * theta / dt)
    F = ekf.transition_matrix(w, dt, exact=True)
    # Eq. 20 is right-multiplication by the rotation of angle |ω|Δt about ω
    np.testing.assert_allclose(F @ q, Q.multiply(q, Q.from_axis_angle(n, 2 * theta)), atol=1e-15)
    np.testing.assert_allclose(F.T @ F, np.eye(4), atol=1e-15)
    G = ekf.noise_jacobian(q, w, dt, exact=True)
    eps = 1e-4 * max(1.0, np.linalg.norm(w))
    num = fd_jacobian(lambda v: ekf.transition_matrix(v, dt, exact=True) @ q, w, eps)
    np.testing.assert_allclose(G, num, atol=1e-9 * dt)
    if theta < 1e-6:
        # G = ½Δt [s(θ) Ξ(q) − sin θ q nᵀ + O(θ²)]: ½Δt Ξ(q) up to ½Δt θ |q nᵀ| <= Δt θ, for any draw
        np.testing.assert_allclose(G, 0.5 * dt * Q.xi(q), rtol=0, atol=(1e-14 + theta) * dt)


def test_series_branches_join_the_closed_forms():
    t = ekf._SINC_SERIES_BELOW
    lo, hi = t * (1 - 1e-12), t * (1 + 1e-12)
    assert abs(ekf._sinc(lo) - ekf._sinc(hi)) < 1e-15
    t = ekf._U_SERIES_BELOW  # the closed form of u cancels (~3ε/θ²), hence the later switch
    lo, hi = t * (1 - 1e-12), t * (1 + 1e-12)
    assert abs(ekf._u(lo) - ekf._u(hi)) < 1e-13
    assert ekf._sinc(0.0) == 1.0 and ekf._u(0.0) == -1.0 / 3.0


def test_linear_and_exact_transition_differ_at_second_order():
    rng = np.random.default_rng(40)
    q, w, dt = rand_q(rng), rng.normal(size=3), 1e-3
    lin = Q.normalize(ekf.transition_matrix(w, dt) @ q)
    ex = ekf.transition_matrix(w, dt, exact=True) @ q
    err = np.linalg.norm(lin - ex)
    assert 0 < err < (np.linalg.norm(w) * dt) ** 3


# ------------------------------------------------------------------------------------ Appendix A

def test_accel_model_is_eq26_on_the_unit_sphere_and_blind_to_the_norm():
    rng = np.random.default_rng(41)
    for q in [rand_q(rng) for _ in range(10)]:
        np.testing.assert_allclose(ekf.h_accel(q, G0), ekf.h_accel_paper(q, G0), atol=1e-13)
        np.testing.assert_allclose(ekf.h_accel(3.0 * q, G0), ekf.h_accel(q, G0), atol=1e-13)
        np.testing.assert_allclose(ekf.H_accel(q, G0) @ q, 0.0, atol=1e-12)
        assert np.abs(ekf.H_accel_paper(q, G0) @ q).max() > 1.0  # Eq. 38 sees the norm: H q = 2 h


def test_appendix_a_eq38_is_H_accel_without_g():
    rng = np.random.default_rng(42)
    for _ in range(10):
        q = rand_q(rng)
        np.testing.assert_allclose(G0 * ekf.paper_H_accel_printed(q), ekf.H_accel_paper(q, G0), atol=1e-13)
        num = fd_jacobian(lambda x: ekf.h_accel_paper(x, G0), q, 1e-5)
        np.testing.assert_allclose(ekf.H_accel_paper(q, G0), num, atol=1e-8)
        assert np.abs(ekf.paper_H_accel_printed(q) - ekf.H_accel_paper(q, G0)).max() > 1.0  # the missing g


def test_appendix_a_heading_jacobian_printed_vs_derivative_of_eq31():
    rng = np.random.default_rng(43)
    for q in quats_with_c_away_from_zero(30, rng):
        ref = ekf.H_heading(q, "paper")  # validated against finite differences above
        np.testing.assert_allclose(ref, fd_jacobian(lambda x: ekf.h_heading(x, "paper"), q, 1e-6), atol=1e-8)
        printed = ekf.paper_H_heading_printed(q)
        ok = np.ones((2, 4), bool)
        ok[1, 1] = ok[1, 3] = False  # Eq. 46 (h22) and Eq. 48 (h24)
        np.testing.assert_allclose(printed[ok], ref[ok], rtol=1e-9, atol=1e-9)
        # the misprints are real: exactly the dropped terms (worked out by hand)
        q0, q1, q2, q3 = q
        D = q0 ** 2 + q1 ** 2 - q2 ** 2 - q3 ** 2
        N = q0 * q3 + q1 * q2
        W = 1 + 4 * N ** 2 / D ** 2
        np.testing.assert_allclose(printed[1, 1] - ref[1, 1], 4 * q1 * q0 * q3 / (D ** 2 * math.sqrt(W)), atol=1e-9)
        np.testing.assert_allclose(printed[1, 3] - ref[1, 3], 8 * q0 * q1 * q2 * N / (D ** 3 * W ** 1.5), atol=1e-9)
        np.testing.assert_allclose(ekf.paper_H_heading_printed(q, corrected=True), ref, rtol=1e-9, atol=1e-9)
    # and they are not small at a generic attitude
    q = Q.from_euler(0.4, -0.3, 0.6)
    bad = np.abs(ekf.paper_H_heading_printed(q) - ekf.H_heading(q, "paper"))
    assert bad[1, 1] > 0.3 and bad[1, 3] > 0.04
    # where the dropped products vanish (level attitude: q1 = q2 = 0) the printed entries happen to be right
    q = Q.from_euler(0.0, 0.0, 0.7)
    np.testing.assert_allclose(ekf.paper_H_heading_printed(q), ekf.H_heading(q, "paper"), atol=1e-12)


# ---------------------------------------------------------------------------------- predict/update

def test_predict_matches_independent_assembly():
    rng = np.random.default_rng(44)
    for exact in (False, True):
        q, P, w, dt, var = rand_q(rng), rand_spd(rng), rng.normal(size=3), 0.02, 3e-5
        qn, Pn = ekf.predict(q, P, w, dt, var, exact)
        F = fd_jacobian(lambda x: ekf.transition_matrix(w, dt, exact) @ x, q, 1e-3)  # F q is linear in q
        G = fd_jacobian(lambda v: ekf.transition_matrix(v, dt, exact) @ q, w, 1e-4)
        np.testing.assert_allclose(qn, (F @ q) / np.linalg.norm(F @ q), atol=1e-15)
        # normalization's Jacobian J = (I − q̂q̂ᵀ)/‖Fq‖, and the fixed variance along q̂
        qh = qn
        J = (np.eye(4) - np.outer(qh, qh)) / np.linalg.norm(F @ q)
        expected = J @ (F @ P @ F.T + var * G @ G.T) @ J.T + ekf.NORM_VAR * np.outer(qh, qh)
        np.testing.assert_allclose(Pn, expected, atol=1e-12)
        np.testing.assert_array_equal(Pn, Pn.T)


def test_update_identities():
    """(I−KH)P with the optimal K equals the Joseph form and the information form, and K = P⁺HᵀR⁻¹;
    the returned P is that matrix carried to the new state, T P⁺ Tᵀ with T = (v ↦ v ⊗ q*⊗q⁺)."""
    rng = np.random.default_rng(45)
    for kind in ("accel", "full", "paper"):
        q = quats_with_c_away_from_zero(1, rng)[0]
        P = rand_spd(rng, scale=1e-3)
        if kind == "accel":
            z, R = ekf.h_accel(q, G0) + rng.normal(size=3) * 0.3, 0.25 * np.eye(3)
            h, H = ekf.h_accel(q, G0), ekf.H_accel(q, G0)
            out = ekf.update_accel(q, P, z, 0.25, G0)
        else:
            psi = Q.yaw(q) + 0.05
            z, R = np.array([math.cos(psi), math.sin(psi)]), 0.01 * np.eye(2)
            h, H = ekf.h_heading(q, kind), ekf.H_heading(q, kind)
            out = ekf.update_heading(q, P, psi, 0.01, kind)
        qp, Pp, y, S, nis = out
        np.testing.assert_allclose(y, z - h, atol=1e-15)
        np.testing.assert_allclose(S, H @ P @ H.T + R, atol=1e-12)
        assert abs(nis - y @ np.linalg.inv(S) @ y) < 1e-9 * max(1, nis)
        K = P @ H.T @ np.linalg.inv(S)
        I_KH = np.eye(4) - K @ H
        T = ekf.right_product_matrix(Q.multiply(Q.conjugate(q), qp))
        np.testing.assert_allclose(T @ T.T, np.eye(4), atol=1e-14)
        np.testing.assert_allclose(T @ q, qp, atol=1e-14)
        Pu = T.T @ Pp @ T  # the covariance at q, before it is carried to q⁺
        np.testing.assert_allclose(Pu, I_KH @ P @ I_KH.T + K @ R @ K.T, atol=1e-12)
        np.testing.assert_allclose(np.linalg.inv(Pu), np.linalg.inv(P) + H.T @ np.linalg.inv(R) @ H,
                                   rtol=1e-8)
        np.testing.assert_allclose(qp, Q.normalize(q + Pu @ H.T @ np.linalg.solve(R, y)), atol=1e-12)
        np.testing.assert_array_equal(Pp, Pp.T)
        # the generic update with callables gives the same numbers
        gen = ekf.update(q, P, z, lambda x: h, lambda x: H, R)
        for a, b in zip(gen, out):
            np.testing.assert_array_equal(a, b)


def test_init_state():
    rng = np.random.default_rng(46)
    for _ in range(10):
        roll, pitch, yaw0 = rng.uniform(-1, 1, size=3)
        acc = Q.to_rotation_matrix(Q.from_euler(roll, pitch, 0.0)).T @ [0, 0, 3.7]  # any magnitude
        q, P = ekf.init_state(acc, yaw0, 0.05, 0.2)
        np.testing.assert_allclose(Q.to_euler(q), [roll, pitch, yaw0], atol=1e-12)
        np.testing.assert_allclose(ekf.h_accel(q, 1.0), acc / np.linalg.norm(acc), atol=1e-14)
        X = Q.xi(q)
        np.testing.assert_allclose(X.T @ P @ X, 0.25 * np.diag([0.05 ** 2, 0.05 ** 2, 0.2 ** 2]), atol=1e-16)
        np.testing.assert_allclose(q @ P @ q, ekf.NORM_VAR, atol=1e-16)
        np.testing.assert_array_equal(P, P.T)
    q, P = ekf.init_state([0.0, 0.0, 9.81], 0.3, 0.1, 0.1)
    np.testing.assert_allclose(P, 0.25 * 0.01 * (np.eye(4) - np.outer(q, q)) + ekf.NORM_VAR * np.outer(q, q),
                               atol=1e-17)


# ------------------------------------------------------------------------------ filter behaviour

def _assert_spd(P):
    np.testing.assert_array_equal(P, P.T)
    assert np.linalg.eigvalsh(P).min() > 0


@pytest.mark.parametrize("transition", ["linear", "exact"])
def test_static_level_imu_converges_to_level(transition):
    rng = np.random.default_rng(5)
    f = Ekf(EkfSettings(transition=transition, gyro_sigma=1e-3, accel_sigma=0.3))
    assert f.init([2.0, -1.5, 9.5], yaw=0.4) == Status.OK  # wrong tilt at start (~12°)
    r0, p0, _ = f.euler
    assert abs(r0) > 0.1 and abs(p0) > 0.1
    for _ in range(2000):  # 10 s at 200 Hz
        assert f.predict(rng.normal(size=3) * 1e-3, 0.005) == Status.OK
        assert f.update_accel(np.array([0, 0, G0]) + rng.normal(size=3) * 0.3) == Status.OK
        _assert_spd(f.P)
    roll, pitch, yw = f.euler
    assert abs(roll) < 0.01 and abs(pitch) < 0.01
    assert abs(np.linalg.norm(f.q) - 1) < 1e-15


@pytest.mark.parametrize("model", ["full", "paper"])
def test_heading_update_pulls_yaw_toward_measurement(model):
    f = Ekf(EkfSettings(heading_model=model, initial_yaw_sigma=0.3))
    assert f.init([0, 0, G0], yaw=0.0) == Status.OK
    target, prev = 0.6, 0.0
    for _ in range(30):
        assert f.update_heading(target) == Status.OK
        yw = f.euler[2]
        assert prev - 1e-12 <= yw <= target + 1e-12
        prev = yw
        _assert_spd(f.P)
    assert abs(prev - target) < 0.01
    roll, pitch, _ = f.euler
    assert abs(roll) < 1e-9 and abs(pitch) < 1e-9  # a level heading update does not tilt


def test_full_model_crosses_pi_and_paper_model_does_not():
    """Near ψ = ±π the full model takes the short way; the paper's Eq. 31 sees the antipode."""
    full = Ekf(EkfSettings(initial_yaw_sigma=0.3))
    paper = Ekf(EkfSettings(heading_model="paper", initial_yaw_sigma=0.3))
    for f in (full, paper):
        assert f.init([0, 0, G0], yaw=3.0) == Status.OK
        for _ in range(20):
            assert f.update_heading(-3.0) == Status.OK  # 0.28 rad away across ±π
    assert abs(Q.wrap_angle(full.euler[2] + 3.0)) < 0.01
    assert abs(Q.wrap_angle(paper.euler[2] + 3.0)) > 0.2


def test_random_run_keeps_P_symmetric_positive_definite_and_tracks_truth():
    rng = np.random.default_rng(11)
    for transition in ("linear", "exact"):
        f = Ekf(EkfSettings(transition=transition))
        dt = 0.005
        q_true = Q.from_euler(0.1, -0.2, 0.5)
        assert f.init(ekf.h_accel(q_true, G0), yaw=0.5) == Status.OK
        for k in range(1000):
            w = np.array([0.3 * math.sin(0.01 * k), 0.2 * math.cos(0.013 * k), 0.5])
            q_true = Q.multiply(q_true, Q.from_axis_angle(w, np.linalg.norm(w) * dt))
            assert f.predict(w + rng.normal(size=3) * 0.01, dt) == Status.OK
            assert f.update_accel(ekf.h_accel(q_true, G0) + rng.normal(size=3) * 0.2) == Status.OK
            if k % 10 == 0:
                assert f.update_heading(Q.yaw(q_true) + rng.normal() * 0.02) == Status.OK
            _assert_spd(f.P)
        err = Q.multiply(Q.conjugate(q_true), f.q)
        assert 2 * math.acos(min(1.0, abs(err[0]))) < 0.02


def test_nis_is_chi_square_consistent():
    """Simulated truth with the filter's own noise levels: mean accel NIS ≈ 3 (3 dof); the heading z is a
    unit vector, so its innovation is ~tangent to the circle and the mean heading NIS ≈ 1, not 2."""
    rng = np.random.default_rng(3)
    f = Ekf(EkfSettings(gyro_sigma=2e-3, accel_sigma=0.3, heading_sigma=0.02))
    q_true, dt = Q.from_euler(0.2, -0.1, 0.4), 0.005
    f.init(ekf.h_accel(q_true, G0) + rng.normal(size=3) * 0.3, Q.yaw(q_true) + rng.normal() * 0.05)
    nis_a, nis_h = [], []
    for k in range(3000):
        w = np.array([0.5 * math.sin(0.003 * k), 0.4, -0.3])
        q_true = Q.multiply(q_true, Q.from_axis_angle(w, np.linalg.norm(w) * dt))
        assert f.predict(w + rng.normal(size=3) * 2e-3, dt) == Status.OK
        assert f.update_accel(ekf.h_accel(q_true, G0) + rng.normal(size=3) * 0.3) == Status.OK
        nis_a.append(f.last_accel_nis)
        if k % 5 == 0:
            assert f.update_heading(Q.yaw(q_true) + rng.normal() * 0.02) == Status.OK
            nis_h.append(f.last_heading_nis)
    assert 2.7 < np.mean(nis_a[500:]) < 3.3
    assert 0.75 < np.mean(nis_h[100:]) < 1.3


def test_gyro_variance_from_density_or_sigma():
    for s, var in ((EkfSettings(gyro_noise_density=2e-3), lambda dt: 4e-6 / dt),
                   (EkfSettings(gyro_sigma=0.01), lambda dt: 1e-4)):
        f = Ekf(s)
        f.init([0.3, 0.1, 9.7], 0.2)
        q, P = f.q, f.P
        w, dt = np.array([0.1, -0.2, 0.3]), 0.004
        assert f.predict(w, dt) == Status.OK
        q2, P2 = ekf.predict(q, P, w, dt, var(dt))
        np.testing.assert_array_equal(f.q, q2)
        np.testing.assert_array_equal(f.P, P2)


def test_class_follows_the_pure_functions_bit_for_bit():
    s = EkfSettings(transition="exact", heading_model="paper", gyro_sigma=2e-3)
    f = Ekf(s)
    acc = np.array([0.5, -0.4, 9.6])
    f.init(acc, 0.3)
    q, P = ekf.init_state(acc, 0.3, s.initial_tilt_sigma, s.initial_yaw_sigma)
    np.testing.assert_array_equal(f.q, q)
    np.testing.assert_array_equal(f.P, P)
    f.predict([0.1, 0.2, -0.3], 0.01)
    q, P = ekf.predict(q, P, [0.1, 0.2, -0.3], 0.01, 4e-6, exact=True)
    f.update_accel(acc)
    q, P, y, S, nis = ekf.update_accel(q, P, acc, 0.25, s.gravity)
    np.testing.assert_array_equal(f.last_accel_innovation, y)
    np.testing.assert_array_equal(f.last_accel_innovation_cov, S)
    assert f.last_accel_nis == nis
    f.update_heading(0.35)
    q, P, y, S, nis = ekf.update_heading(q, P, 0.35, s.heading_sigma ** 2, "paper")
    np.testing.assert_array_equal(f.q, q)
    np.testing.assert_array_equal(f.P, P)
    assert f.last_heading_nis == nis
    np.testing.assert_array_equal(f.last_heading_innovation, y)


# ------------------------------------------------------------------------------------- validation

def _ready(**kw):
    f = Ekf(EkfSettings(**kw))
    assert f.init([0.2, -0.1, 9.8], 0.1) == Status.OK
    assert f.predict([0.01, 0.02, 0.03], 0.01) == Status.OK
    return f


def _snapshot(f):
    return f.q.tobytes(), f.P.tobytes()


def test_status_numbers():
    assert [int(s) for s in Status] == list(range(10))
    assert Status.REJECTED_GATE == 9 and Status.SKIPPED_DYNAMIC == 8 and Status.ERR_NUMERIC == 7


def test_not_initialized_first():
    f = Ekf()
    before = _snapshot(f)
    assert f.predict([np.nan, 0, 0], -1.0) == Status.ERR_NOT_INITIALIZED
    assert f.update_accel([0, 0, 0]) == Status.ERR_NOT_INITIALIZED
    assert f.update_heading(np.nan) == Status.ERR_NOT_INITIALIZED
    assert _snapshot(f) == before and not f.initialized


def test_init_validation():
    f = Ekf()
    for bad, st in (([np.nan, 0, 9.8], Status.ERR_NONFINITE), ([0, np.inf, 9.8], Status.ERR_NONFINITE),
                    ([0, 0, 161.0], Status.ERR_RANGE), ([-161.0, 0, 0], Status.ERR_RANGE),
                    ([0, 0, 0], Status.ERR_ZERO_ACCEL), ([np.nan, 0, 200.0], Status.ERR_NONFINITE)):
        assert f.init(bad) == st
        assert not f.initialized
    assert f.init([0, 0, 9.8], yaw=np.nan) == Status.ERR_NONFINITE
    assert f.init([0, 0, 160.0]) == Status.OK  # the limit itself is allowed
    before = _snapshot(f)
    assert f.init([0, 0, 0]) == Status.ERR_ZERO_ACCEL
    assert _snapshot(f) == before and f.initialized


def test_predict_validation_and_order():
    f = _ready()
    before = _snapshot(f)
    cases = [
        (([np.nan, 0, 0], 0.01), Status.ERR_NONFINITE),
        (([0, 0, -np.inf], 0.01), Status.ERR_NONFINITE),
        (([0, 0, 0], np.nan), Status.ERR_NONFINITE),
        (([99.0, 0, 0], np.inf), Status.ERR_NONFINITE),   # non-finite before dt and range
        (([0, 0, 0], 0.0), Status.ERR_DT),
        (([0, 0, 0], -0.01), Status.ERR_DT),
        (([0, 0, 0], 0.1 + 1e-12), Status.ERR_DT),
        (([99.0, 0, 0], 0.0), Status.ERR_DT),             # dt before range
        (([0, -35.0001, 0], 0.01), Status.ERR_RANGE),
    ]
    for args, st in cases:
        assert f.predict(*args) == st, args
        assert _snapshot(f) == before
    assert f.predict([35.0, -35.0, 0.0], 0.1) == Status.OK  # limits inclusive


def test_update_accel_validation_and_order():
    f = _ready(accel_norm_gate=0.1)
    before = _snapshot(f)
    cases = [
        ([0, np.nan, 9.8], Status.ERR_NONFINITE),
        ([0, 0, 170.0], Status.ERR_RANGE),       # range before the dynamic skip
        ([0, 0, 0], Status.ERR_ZERO_ACCEL),      # zero before the dynamic skip
        ([0, 0, 12.0], Status.SKIPPED_DYNAMIC),
        ([0, 0, 8.5], Status.SKIPPED_DYNAMIC),
    ]
    for a, st in cases:
        assert f.update_accel(a) == st, a
        assert _snapshot(f) == before
    assert f.n_accel_skipped_dynamic == 2
    assert f.last_accel_nis is None
    assert f.update_accel([0, 0, 10.7]) == Status.OK  # |‖a‖/g − 1| = 0.0907 < 0.1
    g = _ready()  # gate off: anything non-zero in range is used
    assert g.update_accel([0, 0, 1.0]) == Status.OK and g.n_accel_skipped_dynamic == 0


def test_innovation_gates():
    f = _ready(accel_innovation_gate=16.0, heading_innovation_gate=9.0)
    before = _snapshot(f)
    assert f.update_accel([9.0, 0, 4.0]) == Status.REJECTED_GATE
    assert f.n_accel_rejected_gate == 1 and f.last_accel_nis > 16.0
    np.testing.assert_allclose(f.last_accel_innovation, np.array([9.0, 0, 4.0]) - ekf.h_accel(f.q, G0))
    assert f.last_accel_innovation_cov.shape == (3, 3)
    assert f.update_heading(2.0) == Status.REJECTED_GATE
    assert f.n_heading_rejected_gate == 1 and f.last_heading_nis > 9.0
    assert f.last_heading_innovation.shape == (2,) and f.last_heading_innovation_cov.shape == (2, 2)
    assert _snapshot(f) == before
    assert f.update_accel([0.2, -0.1, 9.8]) == Status.OK and f.last_accel_nis < 16.0
    assert f.update_heading(0.12) == Status.OK and f.n_heading_rejected_gate == 1


def test_non_finite_results_are_err_numeric():
    s = math.sqrt(0.5)
    f = _ready()
    st = f.get_state()
    st["q"] = np.array([s, 0, s, 0])  # pitch 90°: the heading is undefined
    f.set_state(st)
    before = _snapshot(f)
    assert f.update_heading(0.3) == Status.ERR_NUMERIC and _snapshot(f) == before
    assert f.last_heading_nis is None
    p = _ready(heading_model="paper")
    st = p.get_state()
    st["q"] = np.array([s, 0, 0, s])  # ψ = 90° exactly: c = 0, Eq. 31 divides by zero
    p.set_state(st)
    before = _snapshot(p)
    assert p.update_heading(1.5) == Status.ERR_NUMERIC and _snapshot(p) == before
    h = _ready()
    st = h.get_state()
    st["P"] = 1.79e308 * np.eye(4)  # F P Fᵀ overflows (F is slightly expansive)
    h.set_state(st)
    before = _snapshot(h)
    assert h.predict([1.0, 2.0, 3.0], 0.1) == Status.ERR_NUMERIC and _snapshot(h) == before
    assert h.update_accel([0, 0, 9.8]) == Status.ERR_NUMERIC and _snapshot(h) == before


def test_heading_nonfinite():
    f = _ready()
    before = _snapshot(f)
    for v in (np.nan, np.inf, -np.inf):
        assert f.update_heading(v) == Status.ERR_NONFINITE
    assert _snapshot(f) == before


def test_shape_errors_raise_value_error():
    f = _ready()
    with pytest.raises(ValueError):
        f.predict([0, 0], 0.01)
    with pytest.raises(ValueError):
        f.update_accel([0, 0, 9.8, 0])
    with pytest.raises(ValueError):
        f.init([[0, 0, 9.8]])
    with pytest.raises(ValueError):
        ekf.predict(np.ones(3), np.eye(4), np.zeros(3), 0.01, 1e-6)
    with pytest.raises(ValueError):
        ekf.update(np.ones(4), np.eye(4), np.zeros(3), np.zeros(2), np.zeros((3, 4)), np.eye(3))


def test_settings_validation():
    EkfSettings().validate()
    bad = [dict(accel_sigma=0.0), dict(heading_sigma=-1.0), dict(gyro_sigma=0.0), dict(gyro_noise_density=np.nan),
           dict(gravity=0.0), dict(dt_max=-0.1), dict(gyro_max=0.0), dict(accel_max=np.inf),
           dict(initial_tilt_sigma=0.0), dict(initial_yaw_sigma=-1.0), dict(transition="rk4"),
           dict(heading_model="atan2"), dict(accel_norm_gate=-0.1), dict(accel_innovation_gate=np.nan),
           dict(heading_innovation_gate=-1.0), dict(accel_sigma="0.5")]
    for kw in bad:
        with pytest.raises(ValueError):
            EkfSettings(**kw).validate()
        with pytest.raises(ValueError):
            Ekf(EkfSettings(**kw))


def test_settings_are_copied():
    s = EkfSettings()
    f = Ekf(s)
    s.dt_max = 10.0
    assert f.settings.dt_max == 0.1
    f.init([0, 0, 9.8])
    assert f.predict([0, 0, 0], 1.0) == Status.ERR_DT


def test_get_set_state_round_trip():
    f = _ready(accel_norm_gate=0.2)
    f.update_accel([0, 0, 30.0])
    saved = f.get_state()
    assert saved["n_accel_skipped_dynamic"] == 1

    def run(g):
        for k in range(20):
            g.predict([0.1, -0.05 * k, 0.2], 0.01)
            g.update_accel([0.1, 0.2, 9.7])
            g.update_heading(0.2)
        return g.q.tobytes(), g.P.tobytes(), g.last_heading_nis

    a = run(f)
    g = Ekf(f.settings)
    g.set_state(saved)
    assert g.initialized and g.n_accel_skipped_dynamic == 1
    assert run(g) == a
    saved["q"][0] = 7.0  # get_state returns copies
    assert g.q[0] != 7.0


def test_an_indefinite_result_is_refused_like_the_c_runtime():
    assert ekf.healthy(Q.normalize(np.array([1.0, 0.1, 0.0, 0.2])), np.diag([1e-4, 2e-4, 3e-4, 1e-6]))
    q = np.array([1.0, 0.0, 0.0, 0.0])
    assert not ekf.healthy(q * 1.001, 1e-4 * np.eye(4))  # not unit
    bad = 1e-4 * np.eye(4)
    bad[1, 2] = bad[2, 1] = 1e-4  # singular: the y error fully explained by the x error
    assert not ekf.healthy(q, bad)
    bad[1, 2] = bad[2, 1] = 0.999e-4  # nearly so: the pivot is 2e-3 of its diagonal entry, above 1e-10
    assert ekf.healthy(q, bad)
    assert not ekf.healthy(q, -bad)
    # Σ is what the C checks: E(q) = [e_i ⊗ q] is the identity's last three columns at q = 1
    np.testing.assert_array_equal(ekf.error_covariance(q, bad), bad[1:, 1:])
    f = Ekf(EkfSettings())
    assert f.init([0.0, 0.0, 9.81]) == Status.OK
    state = f.get_state()
    f.set_state({**state, "P": np.diag([1e-4, -1e-4, 1e-4, 1e-4])})  # indefinite, stays so
    before = f.get_state()
    assert f.predict([0.0, 0.0, 0.0], 0.005) == Status.ERR_NUMERIC
    np.testing.assert_array_equal(f.P, before["P"])
