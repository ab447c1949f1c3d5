"""Quaternion algebra of the numpy reference, checked against independent constructions."""
import math

import numpy as np
import pytest

from hoverfuse.pyref.reference import quaternion as Q
from support.rotations import rx as Rx, ry as Ry, rz as Rz



def rand_q(rng, n=None):
    return Q.normalize(rng.normal(size=(4,) if n is None else (n, 4)))


def test_multiply_identity_inverse_associative():
    rng = np.random.default_rng(20140101)
    p, q, r = rand_q(rng), rand_q(rng), rand_q(rng)
    e = np.array([1.0, 0, 0, 0])
    np.testing.assert_allclose(Q.multiply(e, q), q, atol=0)
    np.testing.assert_allclose(Q.multiply(q, Q.conjugate(q)), e, atol=1e-15)
    np.testing.assert_allclose(Q.multiply(Q.multiply(p, q), r), Q.multiply(p, Q.multiply(q, r)), atol=1e-15)
    # the basis units obey Hamilton's i j = k, j k = i, k i = j, i² = −1
    i, j, k = np.eye(4)[1], np.eye(4)[2], np.eye(4)[3]
    np.testing.assert_array_equal(Q.multiply(i, j), k)
    np.testing.assert_array_equal(Q.multiply(j, k), i)
    np.testing.assert_array_equal(Q.multiply(k, i), j)
    np.testing.assert_array_equal(Q.multiply(i, i), -e)


def test_multiply_vectorised_matches_loop():
    rng = np.random.default_rng(20140102)
    p, q = rand_q(rng, 7), rand_q(rng, 7)
    out = Q.multiply(p, q)
    assert out.shape == (7, 4)
    for n in range(7):
        np.testing.assert_array_equal(out[n], Q.multiply(p[n], q[n]))


def test_rotation_matrix_is_sandwich_product():
    rng = np.random.default_rng(20140103)
    for _ in range(20):
        q, v = rand_q(rng), rng.normal(size=3)
        rotated = Q.multiply(Q.multiply(q, np.r_[0.0, v]), Q.conjugate(q))
        np.testing.assert_allclose(Q.to_rotation_matrix(q) @ v, rotated[1:], atol=1e-14)
        assert abs(rotated[0]) < 1e-14


def test_rotation_matrix_composition_and_orthogonality():
    rng = np.random.default_rng(20140104)
    p, q = rand_q(rng), rand_q(rng)
    np.testing.assert_allclose(Q.to_rotation_matrix(Q.multiply(p, q)),
                               Q.to_rotation_matrix(p) @ Q.to_rotation_matrix(q), atol=1e-14)
    R = Q.to_rotation_matrix(q)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-14)
    assert abs(np.linalg.det(R) - 1) < 1e-14


def test_from_rotation_matrix_round_trip_all_branches():
    rng = np.random.default_rng(20140105)
    qs = np.vstack([rand_q(rng, 200), np.eye(4), Q.normalize(np.array([[0.0, 1, 1, 0], [1e-9, 0, 0, 1]]))])
    back = Q.from_rotation_matrix(Q.to_rotation_matrix(qs))
    sign = np.where(np.sum(back * qs, axis=1) < 0, -1.0, 1.0)[:, None]
    np.testing.assert_allclose(back, sign * qs, atol=1e-14)
    assert np.all(back[:, 0] >= 0)


def test_from_euler_matches_rz_ry_rx_and_round_trip():
    rng = np.random.default_rng(20140106)
    for _ in range(50):
        roll, yaw = rng.uniform(-math.pi, math.pi, size=2)
        pitch = rng.uniform(-1.5, 1.5)
        q = Q.from_euler(roll, pitch, yaw)
        np.testing.assert_allclose(Q.to_rotation_matrix(q), Rz(yaw) @ Ry(pitch) @ Rx(roll), atol=1e-14)
        r2, p2, y2 = Q.to_euler(q)
        assert isinstance(r2, float)
        np.testing.assert_allclose([r2, p2, y2], [roll, pitch, yaw], atol=1e-12)


def test_to_euler_vectorised_and_scale_free():
    rng = np.random.default_rng(20140107)
    qs = rand_q(rng, 30)
    r, p, y = Q.to_euler(qs)
    assert r.shape == (30,)
    r3, p3, y3 = Q.to_euler(3.0 * qs)
    np.testing.assert_allclose([r3, p3, y3], [r, p, y], atol=1e-14)
    R = Q.to_rotation_matrix(qs)
    qe = Q.from_euler(r, p, y)  # round trip up to the sign of q
    np.testing.assert_allclose(qe * np.sign(np.sum(qe * qs, axis=1))[:, None], qs, atol=1e-12)
    # yaw is atan2 of the rotation matrix's first column, pitch = −asin(R20), roll = atan2(R21, R22)
    np.testing.assert_allclose(y, np.arctan2(R[:, 1, 0], R[:, 0, 0]), atol=1e-14)
    np.testing.assert_allclose(p, -np.arcsin(R[:, 2, 0]), atol=1e-12)
    np.testing.assert_allclose(r, np.arctan2(R[:, 2, 1], R[:, 2, 2]), atol=1e-14)
    np.testing.assert_allclose(Q.yaw(qs), y, atol=0)


def test_xi_and_omega_are_the_two_sides_of_q_times_pure_omega():
    rng = np.random.default_rng(20140108)
    for _ in range(20):
        q, w = rand_q(rng), rng.normal(size=3)
        qw = Q.multiply(q, np.r_[0.0, w])
        np.testing.assert_allclose(Q.xi(q) @ w, qw, atol=1e-15)
        np.testing.assert_allclose(Q.omega(w) @ q, qw, atol=1e-15)
    w = rng.normal(size=3)
    Om = Q.omega(w)
    np.testing.assert_array_equal(Om, -Om.T)  # skew (Eq. 18)
    np.testing.assert_allclose(Om @ Om, -(w @ w) * np.eye(4), atol=1e-14)
    np.testing.assert_array_equal(Om[0], [0, -w[0], -w[1], -w[2]])
    np.testing.assert_array_equal(Om[1], [w[0], 0, w[2], -w[1]])
    q = rand_q(rng)
    np.testing.assert_allclose(Q.xi(q).T @ Q.xi(q), np.eye(3), atol=1e-15)
    np.testing.assert_allclose(Q.xi(q).T @ q, 0, atol=1e-16)
    assert Q.xi(rand_q(rng, 5)).shape == (5, 4, 3) and Q.omega(rng.normal(size=(5, 3))).shape == (5, 4, 4)


def test_from_axis_angle_is_rodrigues():
    rng = np.random.default_rng(20140109)
    for _ in range(20):
        axis, angle = rng.normal(size=3), rng.uniform(-4, 4)
        n = axis / np.linalg.norm(axis)
        K = np.array([[0, -n[2], n[1]], [n[2], 0, -n[0]], [-n[1], n[0], 0]])
        Rr = np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K
        np.testing.assert_allclose(Q.to_rotation_matrix(Q.from_axis_angle(axis, angle)), Rr, atol=1e-14)
    np.testing.assert_array_equal(Q.from_axis_angle([0, 0, 0], 0.0), [1, 0, 0, 0])
    assert Q.from_axis_angle(np.eye(3), [1.0, 2.0, 3.0]).shape == (3, 4)
    with pytest.raises(ValueError):
        Q.from_axis_angle([0, 0, 0], 1.0)


def test_wrap_angle_range():
    a = np.array([math.pi, -math.pi, 3 * math.pi, -3 * math.pi, 0.0, 1.0, -1.0, 7.0, -7.0, 2 * math.pi])
    w = Q.wrap_angle(a)
    assert np.all(w > -math.pi) and np.all(w <= math.pi)
    np.testing.assert_allclose(np.cos(w), np.cos(a), atol=1e-14)
    np.testing.assert_allclose(np.sin(w), np.sin(a), atol=1e-14)
    assert Q.wrap_angle(math.pi) == math.pi and Q.wrap_angle(-math.pi) == math.pi
    assert isinstance(Q.wrap_angle(0.5), float) and Q.wrap_angle(0.5) == 0.5


def test_normalize_and_shape_errors():
    rng = np.random.default_rng(20140110)
    np.testing.assert_allclose(np.linalg.norm(Q.normalize(rng.normal(size=(9, 4))), axis=1), 1, atol=1e-15)
    assert np.all(np.isnan(Q.normalize(np.zeros(4))))
    with pytest.raises(ValueError):
        Q.multiply(np.ones(3), np.ones(4))
    with pytest.raises(ValueError):
        Q.omega(np.ones(4))
