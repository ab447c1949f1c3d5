"""Section 5 metrics against hand computations and analytic rotations."""
import numpy as np
import pytest

from hoverfuse.pyref.evaluation import metrics as m


def q_axis_angle(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    angle = np.asarray(angle, float)[..., None]
    return np.concatenate([np.cos(angle / 2), np.sin(angle / 2) * axis], axis=-1)


def q_euler(roll, pitch, yaw):
    """R = Rz(ψ) Ry(θ) Rx(φ), built independently of metrics.py's helpers."""
    def mul(p, q):
        w1, x1, y1, z1 = p.T
        w2, x2, y2, z2 = q.T
        return np.stack([w1*w2 - x1*x2 - y1*y2 - z1*z2, w1*x2 + x1*w2 + y1*z2 - z1*y2,
                         w1*y2 - x1*z2 + y1*w2 + z1*x2, w1*z2 + x1*y2 - y1*x2 + z1*w2], axis=-1)
    return mul(mul(q_axis_angle([0, 0, 1], yaw), q_axis_angle([0, 1, 0], pitch)), q_axis_angle([1, 0, 0], roll))


def test_euler_roundtrip():
    rng = np.random.default_rng(0)
    eul = np.stack([rng.uniform(-3, 3, 500), rng.uniform(-1.5, 1.5, 500), rng.uniform(-3, 3, 500)], axis=1)
    np.testing.assert_allclose(m.euler_from_quat(q_euler(*eul.T)), eul, atol=1e-10)


def test_mean_accumulated_error_hand_computed():
    # e = [0, 1, 3, 2, 2], N = 2 (M = 5, k = 1..3):
    # k=1: (|0| + |1| + |3|)/2 = 2;  k=2: (0 + |3-1| + |2-1|)/2 = 1.5;  k=3: (0 + |2-3| + |2-3|)/2 = 1
    r = m.mean_accumulated_error([0.0, 1.0, 3.0, 2.0, 2.0], 2)
    np.testing.assert_allclose(r.series, [2.0, 1.5, 1.0])
    assert r.mean == pytest.approx(1.5) and r.max == pytest.approx(2.0)


def test_mean_accumulated_error_brute_force_and_edges():
    e = np.cumsum(np.random.default_rng(1).normal(0, 0.01, 300))
    N = 10
    brute = [sum(abs(e[i] - e[k]) for i in range(k, k + N + 1)) / N for k in range(len(e) - N)]
    np.testing.assert_allclose(m.mean_accumulated_error(e, N).series, brute, rtol=1e-12)
    # a constant error (pure bias) accumulates nothing; a linear drift d per sample gives d(N+1)/2
    assert m.mean_accumulated_error(np.full(50, 0.3), 10).max == 0.0
    np.testing.assert_allclose(m.mean_accumulated_error(0.01 * np.arange(50), 10).series, 0.01 * 11 / 2)
    short = m.mean_accumulated_error([1.0, 2.0], 5)
    assert short.series.size == 0 and np.isnan(short.mean)


def test_cosine_similarity_known_angle_and_scale_invariance():
    rng = np.random.default_rng(2)
    G = rng.normal(size=200)
    u = rng.normal(size=200)
    u -= u.dot(G) / G.dot(G) * G  # u ⊥ G
    theta = 0.3
    E = np.cos(theta) * G / np.linalg.norm(G) + np.sin(theta) * u / np.linalg.norm(u)
    assert m.cosine_similarity(E, G) == pytest.approx(np.cos(theta), abs=1e-12)
    # α ignores scale: a 10 % yaw scale error is invisible
    yaw = np.linspace(-3.0, -1.6, 1000)
    assert m.cosine_similarity(1.1 * yaw, yaw) == pytest.approx(1.0, abs=1e-14)
    assert m.cosine_similarity([1.0, 0.0], [0.0, 1.0]) == pytest.approx(0.0)
    assert np.isnan(m.cosine_similarity([0.0, 0.0], [1.0, 2.0]))


def _gt_motion(t):
    return q_euler(0.05 * np.sin(0.7 * t), 0.04 * np.cos(0.5 * t), -2.0 + 0.6 * np.sin(0.3 * t))


def test_alignment_removes_constant_offset_exactly():
    t = np.linspace(0, 10, 2001)
    q_gt = _gt_motion(t)
    q_est = -m.quat_mul(m.quat_from_yaw(0.7), q_gt)  # offset world yaw, and the opposite sign
    q_al, dpsi = m.align_yaw(q_est, q_gt)
    assert dpsi == pytest.approx(-0.7, abs=1e-12)
    np.testing.assert_allclose(q_al, q_gt, atol=1e-12)  # hemisphere flipped back too
    np.testing.assert_allclose(m.euler_errors(q_al, q_gt), 0.0, atol=1e-12)


def test_alignment_keeps_linear_drift():
    t = np.linspace(0, 10, 2001)
    q_gt = _gt_motion(t)
    q_est = m.quat_mul(m.quat_from_yaw(2.5 + 0.01 * t), q_gt)
    q_al, _ = m.align_yaw(q_est, q_gt)
    err = m.euler_errors(q_al, q_gt)
    np.testing.assert_allclose(err[:, 2], 0.01 * t, atol=1e-12)
    np.testing.assert_allclose(err[:, :2], 0.0, atol=1e-12)  # roll/pitch untouched by a world-z rotation
    assert m.max_abs(err[:, 2]) == pytest.approx(0.1, abs=1e-12)


def test_yaw_error_across_the_pi_wrap():
    psi_gt = np.linspace(2.9, 3.6, 100)  # crosses +π
    e = m.angle_error(m.wrap_angle(psi_gt + 0.05), m.wrap_angle(psi_gt))
    np.testing.assert_allclose(e, 0.05, atol=1e-12)
    # an error that grows past π stays continuous instead of jumping by 2π
    drift = np.linspace(0, 4.0, 400)
    np.testing.assert_allclose(m.angle_error(m.wrap_angle(drift), np.zeros(400)), drift, atol=1e-12)


def test_slerp_interpolation_matches_analytic_rotation():
    axis, w = np.array([0.3, -0.5, 0.8]), 1.3  # constant rate about a fixed axis: slerp is exact
    t_gt = np.arange(0, 5.0001, 0.1)
    q_gt = q_axis_angle(axis, w * t_gt)
    q_gt[1::2] *= -1  # GT sign flips must not matter
    t = np.random.default_rng(3).uniform(-0.5, 5.5, 400)
    q, inside = m.interpolate_groundtruth(t_gt, q_gt, t)
    assert inside.sum() == np.sum((t >= 0) & (t <= t_gt[-1])) and (~inside).sum() > 0
    truth = q_axis_angle(axis, w * t[inside])
    np.testing.assert_allclose(np.abs(np.sum(q * truth, axis=1)), 1.0, atol=1e-12)
    # integer nanoseconds give the same answer
    q_ns, inside_ns = m.interpolate_groundtruth((t_gt * 1e9).round().astype(np.int64), q_gt,
                                                (t * 1e9).round().astype(np.int64))
    assert np.array_equal(inside, inside_ns)
    np.testing.assert_allclose(np.abs(np.sum(q_ns * truth, axis=1)), 1.0, atol=1e-12)
    with pytest.raises(ValueError):
        m.interpolate_groundtruth(np.array([0.0, 0.0]), q_gt[:2], t)


def test_three_sigma_fraction_gaussian():
    rng = np.random.default_rng(4)
    sigma = np.array([0.01, 0.02, 0.005, 0.1])
    err = rng.normal(size=(200_000, 4)) * sigma
    frac = m.sigma_bound_fraction(err, np.tile(sigma**2, (len(err), 1)))
    np.testing.assert_allclose(frac, 0.9973, atol=1e-3)
    # an overconfident P (σ/2) is caught: 3·σ/2 = 1.5σ → 86.6 %
    frac_bad = m.sigma_bound_fraction(err, np.tile((sigma / 2) ** 2, (len(err), 1)))
    np.testing.assert_allclose(frac_bad, 0.8664, atol=3e-3)


def test_quat_errors_in_estimate_frame():
    t = np.linspace(0, 10, 500)
    q_gt = _gt_motion(t)
    q_est = m.quat_mul(m.quat_from_yaw(1.2), q_gt)  # only a world-yaw offset: zero error in P's frame
    _, dpsi = m.align_yaw(q_est, q_gt)
    np.testing.assert_allclose(m.quat_errors_in_estimate_frame(-q_est, q_gt, dpsi), 0.0, atol=1e-12)


def test_quat_from_rotmat_roundtrip():
    rng = np.random.default_rng(5)
    for _ in range(50):
        q = m.quat_normalize(rng.normal(size=4))
        w, x, y, z = q
        R = np.array([[1 - 2*(y*y + z*z), 2*(x*y - w*z), 2*(x*z + w*y)],
                      [2*(x*y + w*z), 1 - 2*(x*x + z*z), 2*(y*z - w*x)],
                      [2*(x*z - w*y), 2*(y*z + w*x), 1 - 2*(x*x + y*y)]])
        np.testing.assert_allclose(m.quat_from_rotmat(R), q * np.sign(q[0]), atol=1e-12)
