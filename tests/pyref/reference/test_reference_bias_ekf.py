"""The bias-aware reference filter (pyref/reference/bias_ekf.py): hand-derived Jacobians against finite
differences, and its behaviour on constructed motions (bias convergence, observability, rest, dynamics)."""
import math

import numpy as np
import pytest

from hoverfuse.pyref.reference import bias_ekf as be
from hoverfuse.pyref.reference.ekf import Status, h_heading

G = 9.81
NO_REST = {"rest_time": 1e9}


def exp_left(dtheta, q):
    """exp(δθ) ⊗ q, exactly."""
    a = float(np.linalg.norm(dtheta))
    e = np.array([1.0, 0, 0, 0]) if a == 0 else np.r_[math.cos(a / 2), math.sin(a / 2) * dtheta / a]
    return be.quat_mul(e, q)


def random_q(rng):
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


def numeric_jacobian(f, n, eps=1e-6):
    cols = [(f(eps * e) - f(-eps * e)) / (2 * eps) for e in np.eye(n)]
    return np.stack(cols, axis=1)


@pytest.mark.parametrize("n", [6, 9])
def test_gravity_jacobian_matches_finite_differences(n):
    rng = np.random.default_rng(1)
    for _ in range(5):
        q, ba = random_q(rng), rng.normal(0, 0.1, 3)

        def h(dx):
            return be.h_gravity(exp_left(dx[0:3], q), ba + dx[6:9] if n == 9 else None, G)
        assert np.allclose(be.H_gravity(q, G, n), numeric_jacobian(h, n), atol=1e-7)


def test_heading_jacobian_matches_finite_differences():
    rng = np.random.default_rng(2)
    for _ in range(5):
        q = random_q(rng)
        J = numeric_jacobian(lambda dx: h_heading(exp_left(dx[0:3], q), "full"), 6)
        assert np.allclose(be.H_heading_error(q, 6), J, atol=1e-7)


def test_transition_matches_finite_differences():
    """δθ⁺ of the propagated true state (bias error δb) against F's first block row."""
    rng = np.random.default_rng(3)
    q, bg, w_m, dt = random_q(rng), rng.normal(0, 0.02, 3), rng.normal(0, 2, 3), 0.01

    def err_after(dx):
        q_true = exp_left(dx[0:3], q)
        qt = be.quat_mul(q_true, be.increment(w_m - bg - dx[3:6], dt))
        qe = be.quat_mul(q, be.increment(w_m - bg, dt))
        d = be.quat_mul(qt, qe * np.array([1, -1, -1, -1]))  # exp(δθ⁺) = q_true⁺ ⊗ q⁺*
        return np.r_[2 * d[1:4] * np.sign(d[0]), dx[3:6]]
    F = be.transition(q, dt, 6, 1.0, 1.0)
    J = numeric_jacobian(err_after, 6)
    # F uses R at the prior q; the exact Jacobian has R(q⁺)·J_r(ωΔt), which differs by O(|ω|Δt) ≈ 3e-2 relative
    assert np.allclose(F[0:3], J[0:3], atol=0.05 * dt)
    assert np.allclose(F[0:3, 0:3], J[0:3, 0:3], atol=1e-8)


def test_increment_angle_is_exact_to_fifth_order():
    for rate in (0.5, 5.0, 35.0):
        w, dt = rate * np.array([0.6, -0.8, 0.0]), 0.005
        d = be.increment(w, dt)
        angle = 2 * math.atan2(np.linalg.norm(d[1:]), d[0])
        phi = rate * dt / 2
        assert np.allclose(d[1:] / np.linalg.norm(d[1:]), w / rate, atol=1e-15)
        assert abs(angle - rate * dt) <= 2 / 45 * phi ** 5 * 1.01 + 1e-16, (rate, angle - rate * dt)


def simulate(f, seconds, dt, rng, rate_z=0.0, roll=0.0, bg=(0, 0, 0), ba=(0, 0, 0), heading_every=0,
             gyro_noise=1e-3, accel_noise=0.05, record=()):
    """Body turning about the world vertical at rate_z (rad/s, or a function of t) with a constant roll;
    constant biases."""
    bg, ba = np.asarray(bg, float), np.asarray(ba, float)
    rate = rate_z if callable(rate_z) else (lambda t: rate_z)
    qx = np.array([math.cos(roll / 2), math.sin(roll / 2), 0, 0])
    a_body = be.rotation(qx).T @ np.array([0, 0, G])
    out = {k: [] for k in record}
    yaw = 0.0
    for k in range(int(round(seconds / dt))):
        r = rate((k + 0.5) * dt)  # midpoint: the yaw below is exact for the zero-order-held rate
        w_body = be.rotation(qx).T @ np.array([0, 0, r])
        yaw += r * dt
        assert f.predict(w_body + bg + rng.normal(0, gyro_noise, 3), dt) == Status.OK
        assert f.update_accel(a_body + ba + rng.normal(0, accel_noise, 3)) == Status.OK
        if heading_every and k % heading_every == 0:
            assert f.update_heading(math.atan2(math.sin(yaw), math.cos(yaw)), 0.01) == Status.OK
        for key in record:
            out[key].append(np.copy(getattr(f, key)) if key != "sigma" else f.sigma())
    return {k: np.array(v) for k, v in out.items()}


def make(accel_bias=False, roll=0.0, **kw):
    f = be.BiasEkf(be.BiasEkfSettings(accel_bias=accel_bias, gyro_noise_density=1e-4, **kw))
    assert f.init(be.rotation(np.array([math.cos(roll / 2), math.sin(roll / 2), 0, 0])).T @ [0, 0, G]) == 0
    return f


def test_gyro_bias_converges_with_heading():
    rng = np.random.default_rng(4)
    f = make(**NO_REST)
    truth = np.array([0.01, -0.02, 0.015])
    rec = simulate(f, 60.0, 0.01, rng, rate_z=0.3, bg=truth, heading_every=5, record=("bg",))
    assert abs(rec["bg"][2999, 2] - truth[2]) < 5e-4  # vertical, through the heading: fast
    # horizontal, through the pre-filtered gravity: its τ_acc lag slows this to a ~15 s time constant
    assert np.abs(f.bg[0:2] - truth[0:2]).max() < 1.5e-3, f.bg


def test_vertical_gyro_bias_bounded_without_heading():
    """Without heading the world-vertical bias is unobservable: its estimate must not move and its σ must
    stay at most the prior (the Gauss–Markov ceiling); the horizontal components still converge."""
    rng = np.random.default_rng(5)
    f = make(**NO_REST)
    truth = np.array([0.0, 0.0, 0.015])
    rec = simulate(f, 60.0, 0.01, rng, bg=truth, record=("bg", "P"))
    assert np.abs(f.bg[0:2]).max() < 5e-4
    assert abs(f.bg[2]) < 1e-3  # stays at its prior mean instead of wandering off
    sigma_z = np.sqrt(rec["P"][:, 5, 5])
    assert sigma_z.max() <= f.settings.gyro_bias_sigma * (1 + 1e-9)


@pytest.mark.parametrize("accel_bias", [False, True])
@pytest.mark.parametrize("cause", ["accelerometer bias", "initial tilt"])
def test_vertical_gyro_bias_does_not_wander_in_a_spin_without_heading(accel_bias, cause):
    """Issue 11: without heading the vertical gyro bias's estimate must not wander. A level body spinning
    at 1 rad/s with a tilt error in the estimate: a 0.13 m/s² accelerometer bias (unmodelled in "g",
    ambiguous with tilt at first in "ga") or a 0.05 rad initial roll error. Through the δθ–δb_g
    cross-covariance the gravity update used to feed it: 0.006 rad/s after 10 s from the accelerometer
    bias, 0.1 rad/s (5× its prior σ) from the initial tilt. What the consider update leaves is second order:
    corrections orthogonal to the *estimated* vertical have a component tilt error × |Δb_g| along the true
    one (0.0014 rad/s here from the initial tilt, so the bound is 3e-3 there)."""
    rng = np.random.default_rng(13)
    f = make(accel_bias=accel_bias, **NO_REST)
    ba, bound = (0.1, -0.08, 0.0), 1e-3
    if cause == "initial tilt":  # the truth stays level; the filter starts rolled by 0.05 rad
        ba, bound = (0.0, 0.0, 0.0), 3e-3
        assert f.init(be.rotation(np.array([math.cos(0.025), math.sin(0.025), 0, 0])).T @ [0, 0, G]) == 0
    rec = simulate(f, 10.0, 0.01, rng, rate_z=1.0, ba=ba, record=("bg",))
    assert np.abs(rec["bg"][:, 2]).max() < bound, rec["bg"][-1]


def test_accel_update_is_a_schmidt_consider_update_of_the_vertical_gyro_bias():
    """pyref's Joseph form with the projected gain against the textbook partitioned Schmidt–Kalman update,
    in orthonormal coordinates whose last axis is w: K_e = (P_ee H_eᵀ + P_ec H_cᵀ) S⁻¹, K_c = 0,
    P_ee⁺ = P_ee − K_e S K_eᵀ, P_ec⁺ = P_ec − K_e (H_e P_ec + H_c P_cc), P_cc⁺ = P_cc."""
    rng = np.random.default_rng(14)
    for n in (6, 9):
        q, r = random_q(rng), 0.04
        A = rng.normal(size=(n, n))
        P = 1e-3 * A @ A.T + 1e-4 * np.eye(n)
        H, y, w = be.H_gravity(q, G, n), rng.normal(0, 0.3, 3), be.vertical_gyro_bias(q, n)
        assert np.allclose(w[3:6], be.rotation(q).T @ [0, 0, 1], atol=1e-15) and not w[0:3].any()
        basis, _ = np.linalg.qr(np.column_stack([w, rng.normal(size=(n, n - 1))]))
        T = np.roll(basis, -1, axis=1)  # columns: n − 1 estimated axes, then ±w
        Pz, Hz, e = T.T @ P @ T, H @ T, n - 1
        S = Hz @ Pz @ Hz.T + r * np.eye(3)
        Ke = (Pz[:e, :e] @ Hz[:, :e].T + Pz[:e, e:] @ Hz[:, e:].T) @ np.linalg.inv(S)
        Pz_new = Pz.copy()
        Pz_new[:e, :e] = Pz[:e, :e] - Ke @ S @ Ke.T
        Pz_new[:e, e:] = Pz[:e, e:] - Ke @ (Hz[:, :e] @ Pz[:e, e:] + Hz[:, e:] @ Pz[e:, e:])
        Pz_new[e:, :e] = Pz_new[:e, e:].T
        dx, P_new, S_got, nis = be.update(P, y, H, r, consider=w)
        assert np.allclose(dx, T @ np.r_[Ke @ y, 0.0], rtol=0, atol=1e-13)
        assert np.allclose(P_new, T @ Pz_new @ T.T, rtol=0, atol=1e-15)
        assert np.allclose(S_got, S, rtol=1e-13) and nis == pytest.approx(float(y @ np.linalg.solve(S, y)))
        assert w @ P_new @ w == pytest.approx(w @ P @ w, rel=1e-12)  # the unseen variance is kept


def test_bias_variance_ceiling_on_a_long_run():
    s = be.BiasEkfSettings(gyro_random_walk=1e-2, gyro_bias_sigma=0.02)
    P = np.diag([1e-4] * 3 + [1e-8] * 3)
    q = np.array([1.0, 0, 0, 0])
    for _ in range(20000):  # 2000 s; the walk alone would reach σ = 1e-2·√2000 ≈ 0.45 rad/s
        q, P, _ = be.predict(q, np.zeros(3), P, np.zeros(3), 0.1, s)
    assert np.sqrt(P[5, 5]) == pytest.approx(0.02, rel=0.02)
    assert np.sqrt(P[5, 5]) <= 0.02 * 1.01


def test_rest_detection_on_still_and_moving_segments():
    rng = np.random.default_rng(6)
    f = make()
    rec = simulate(f, 3.0, 0.01, rng, bg=(0.01, 0, 0), gyro_noise=2e-3, record=("rest",))
    first = int(np.argmax(rec["rest"]))
    assert 1.4 <= first * 0.01 <= 2.0 and rec["rest"][-1]
    assert f.n_rest_updates == len(rec["rest"]) - first - 1  # one zero-rate update per predict at rest
    rec = simulate(f, 2.0, 0.01, rng, rate_z=1.0, record=("rest",))
    assert not rec["rest"].any()
    vib = make()
    rec = simulate(vib, 3.0, 0.01, rng, accel_noise=1.0, record=("rest",))  # vibration: not rest
    assert not rec["rest"].any() and vib.n_rest_updates == 0


def test_zero_rate_update_estimates_the_bias_at_rest():
    rng = np.random.default_rng(7)
    f = make()
    truth = np.array([0.012, -0.008, 0.02])
    simulate(f, 10.0, 0.01, rng, bg=truth)
    assert f.rest and np.abs(f.bg - truth).max() < 3e-4


def test_dynamic_acceleration_flag_and_counter():
    """A 1 m/s there-and-stop translation (±5 m/s² for 0.2 s each, 0.5 g): flagged, and the pre-filter
    averages it out: its output turns by at most Δv/(g τ_acc) = 1.9°, the estimate by less (a per-sample
    gravity update with the same σ would follow the 27° apparent tilt of the specific force)."""
    rng = np.random.default_rng(8)
    f = make()
    simulate(f, 1.0, 0.01, rng)
    assert f.n_dynamic == 0
    q0, worst = f.q, 0.0
    for push in [5.0] * 20 + [-5.0] * 20 + [0.0] * 600:
        f.predict(np.zeros(3), 0.01)
        f.update_accel(np.array([push, 0, G]))
        worst = max(worst, 2 * math.acos(min(1.0, abs(float(q0 @ f.q)))))
    assert f.n_dynamic >= 40
    assert worst < math.radians(1.0), math.degrees(worst)
    assert 2 * math.acos(min(1.0, abs(float(q0 @ f.q)))) < math.radians(0.3)  # back after 6 s (2 τ_acc)


def test_accel_bias_does_not_absorb_tilt_at_constant_yaw():
    """At a constant yaw a horizontal b_a and a tilt look the same. The prior on b_a (σ_ba ≪ g σ_tilt)
    leaves the filter's b_a_xy near zero and its σ near the prior (it knows it does not know), while the
    vertical b_a, seen in ‖a‖, is learnt."""
    rng = np.random.default_rng(9)
    f = make(accel_bias=True, **NO_REST)
    truth = np.array([0.08, -0.05, 0.1])
    simulate(f, 30.0, 0.01, rng, ba=truth, heading_every=10)
    sigma = np.sqrt(np.diag(f.P)[6:9])
    prior = f.settings.accel_bias_sigma
    assert np.abs(f.ba[0:2]).max() < 0.2 * np.abs(truth[0:2]).max(), f.ba
    assert np.all(sigma[0:2] > 0.7 * prior) and sigma[2] < 0.2 * prior, sigma
    assert abs(f.ba[2] - truth[2]) < 0.01


def test_accel_bias_converges_as_the_yaw_turns():
    """A yaw that turns at a varying rate separates a body-fixed b_a from a world-fixed tilt (a constant
    rate would not: a horizontal gyro bias could turn the tilt error along with the body)."""
    rng = np.random.default_rng(10)
    f = make(accel_bias=True, **NO_REST)
    truth = np.array([0.08, -0.05, 0.1])
    simulate(f, 60.0, 0.01, rng, rate_z=lambda t: 0.8 * math.cos(0.4 * t), ba=truth, heading_every=10)
    # measured 0.017 (R_a adds the accelerometer's measured spread, so b_a is learnt more slowly than with
    # accel_sigma alone): 1.5x of it, a fifth of the prior's 0.05 + the 0.08 truth
    assert np.abs(f.ba - truth).max() < 0.025, f.ba
    assert np.all(np.sqrt(np.diag(f.P)[6:9]) < 0.3 * f.settings.accel_bias_sigma)


def test_refused_calls_leave_the_state_unchanged():
    f = make(accel_bias=True)
    simulate(f, 0.5, 0.01, np.random.default_rng(11))
    before = f.get_state()
    assert f.predict([np.nan, 0, 0], 0.01) == Status.ERR_NONFINITE
    assert f.predict([0, 0, 0], 0.0) == Status.ERR_DT
    assert f.update_accel([0, 0, 0]) == Status.ERR_ZERO_ACCEL
    assert f.update_heading(0.0, -1.0) == Status.ERR_RANGE
    after = f.get_state()
    for k in ("q", "bg", "ba", "P", "v"):
        assert np.array_equal(before[k], after[k])


def test_restart_keeps_the_biases():
    rng = np.random.default_rng(12)
    f = make()
    truth = np.array([0.012, -0.008, 0.02])
    simulate(f, 10.0, 0.01, rng, bg=truth)
    bg, Pb = f.bg.copy(), f.P[3:6, 3:6].copy()
    assert f.init([0, 0, G], 1.0, keep_biases=True) == Status.OK
    assert np.array_equal(f.bg, bg) and np.array_equal(f.P[3:6, 3:6], Pb)
    assert np.all(f.P[0:3, 3:6] == 0)
    assert f.init([0, 0, G], 1.0) == Status.OK and np.all(f.bg == 0)
