"""The bias-aware C filter's getters (hf_bias.h) against values, on constructed sequences (host float build):
the biases, the Euler angles, the attitude sigma, the rest flag and the counters of rest updates, gate rejections and dynamic
samples.

The sequence, 200 Hz, from a level start: 4 s still (a constant gyro bias, small noise), 1 s turning about
the vertical (level: the accelerometer still reads g) with five 8 m/s² spikes, 1.5 s still with the
accelerometer tilted by 0.66 rad (|a| = g: a pull the gate refuses as its innovation grows).
"""
import ctypes

import numpy as np
import pytest

from hoverfuse.firmware_c.bias_binding import CBias, CBiasLibrary
from hoverfuse.pyref.reference.bias_ekf import BiasEkf, BiasEkfSettings
from support.rounding import EPS, double_walk, in_eps
from support.views import body_R, quat_of

OK, REJECTED_GATE = 0, 9
ERR_ARG = 1
FLAG_DYNAMIC, FLAG_ACCEL_REJECTED, FLAG_REST = 0x02, 0x04, 0x10
DT, G = 0.005, 9.81
BIAS = np.array([0.01, -0.006, 0.004])
STILL, TURN, TILT = range(0, 800), range(800, 1000), range(1000, 1300)
SPIKES = [820, 850, 880, 910, 940]
GATE = 16.27
NO_SPREAD = dict(level_time=0.0, spread_tau=1e30)
# the rest detector's low-passes, double C against pyref: condition · √n · ε · scale (tests/support/rounding.py),
# scale the gyro noise σ (the bias removed, the low-passed rate is of that size) and g: measured 2.4e-18 rad/s
# (condition 2.4) and 0 (the same operations in the same order) over 500 steps; the condition 10 is 4x
REST_CONDITION = 10.0


def _sequence(seed):
    rng = np.random.default_rng(seed)
    n = TILT.stop
    gyro = BIAS + rng.normal(0, 1e-4, (n, 3))
    gyro[TURN.start:TURN.stop, 2] += 0.5
    acc = np.array([0.0, 0.0, G]) + rng.normal(0, 0.01, (n, 3))
    acc[SPIKES, 0] += 8.0
    acc[TILT.start:TILT.stop] = [6.0, 0.0, 7.76]
    return gyro, acc


def _run(accel_bias):
    """The sequence through the separate calls, with what each sample's getters and state said."""
    # the levelling window and the spread off: this sequence builds the gate's and the counters' events from
    # its first sample, and the spread would widen R_a under the tilted phase (test_bias_level.py has both)
    f = CBias(BiasEkfSettings(accel_bias=accel_bias, accel_innovation_gate=GATE, **NO_SPREAD),
              library=CBiasLibrary("float"))
    assert f.init([0.0, 0.0, G], 0.0) == OK
    s = f.f.settings
    alpha = np.float32(DT) / (s.accel_tau + np.float32(DT))
    log = {k: [] for k in ("rest_before", "rest", "flags", "accel_status", "nis", "d2", "counters", "gyro_bias")}
    gyro, acc = _sequence(seed=7)
    for k in range(len(gyro)):
        log["rest_before"].append(f.get_rest())
        assert f.predict(gyro[k], DT) == OK
        before = f.get_state()
        a_c = acc[k] - np.array(before.accel_bias[:])
        v = np.array(before.gravity_lp[:]) + alpha * (a_c - np.array(before.gravity_lp[:]))  # the pre-filter
        log["d2"].append(np.sum((a_c - v) ** 2))  # d = |a - b_a - v+|
        log["accel_status"].append(f.update_accel(acc[k]))
        log["nis"].append(f.get_accel_innovation()[9])
        log["rest"].append(f.get_rest())
        log["flags"].append(f.get_flags())
        log["counters"].append(f.get_counters())
        log["gyro_bias"].append(f.get_gyro_bias())
    return f, {k: np.array(v) if k != "counters" else v for k, v in log.items()}


@pytest.fixture(scope="module", params=[False, True], ids=["gyro-bias", "gyro-accel-bias"])
def run(request):
    return _run(request.param)


def test_rest_flag_is_set_after_the_window_and_cleared_by_motion(run):
    f, log = run
    rest = log["rest"]
    window = int(round(f.f.settings.rest_time / DT))  # 300 samples still before the detector says so
    assert not rest[:window - 1].any() and rest[window + 1:STILL.stop].all()
    assert not rest[TURN.start:].any()  # turning, then the accelerometer's jump: never at rest again
    in_still = np.arange(len(rest)) < TURN.start
    assert np.array_equal((log["flags"] & FLAG_REST) != 0, (log["rest_before"] == 1) & in_still)


def test_counters_count_the_constructed_events(run):
    f, log = run
    c = log["counters"][-1]
    assert c == f.get_counters()
    # a zero-rate update in each still sample's prediction whose detector was at rest (the first turning
    # sample's gyro clears it first)
    assert c["rest_updates"] == log["rest_before"][:TURN.start].sum() > 400
    assert log["rest_before"][TURN.start] == 1 and log["counters"][TURN.start]["rest_updates"] == c["rest_updates"]
    # the gate: exactly the updates whose NIS is above it (only in the tilted phase)
    rejected = log["accel_status"] == REJECTED_GATE
    assert np.array_equal(rejected, log["nis"] > GATE)
    assert np.array_equal(rejected, (log["flags"] & FLAG_ACCEL_REJECTED) != 0)
    assert c["accel_rejected"] == rejected.sum() > 100 and not rejected[:TILT.start].any()
    assert set(log["accel_status"][~rejected]) == {OK}
    # dynamic: d^2 above dynamic_threshold^2, the five spikes and the tilted phase (d well away from it)
    threshold2 = f.f.settings.dynamic_threshold ** 2
    dynamic = log["d2"] > threshold2
    assert np.all(np.abs(log["d2"] / threshold2 - 1) > 0.05)
    assert np.array_equal(np.flatnonzero(dynamic[:TILT.start]), SPIKES) and dynamic[TILT.start:].all()
    assert np.array_equal(dynamic, (log["flags"] & FLAG_DYNAMIC) != 0)
    assert c["dynamic"] == len(SPIKES) + len(TILT) and c["heading_rejected"] == 0


def test_gyro_bias_is_learnt_at_rest_and_read_back(run):
    f, log = run
    assert np.array_equal(f.get_gyro_bias(), np.array(f.get_state().gyro_bias[:], dtype=np.float32))
    learnt = log["gyro_bias"][TURN.start - 1]  # after 2.5 s of zero-rate updates
    assert np.abs(learnt - BIAS).max() < 2e-4, learnt
    assert np.abs(log["gyro_bias"][0]).max() < 1e-4  # the prior: 0


def test_attitude_sigma_is_the_root_of_the_attitude_variances(run):
    """hf_bias.h: the sigma of the world-frame rotation-vector error per axis, the square roots of the first
    three diagonal entries of P (upper triangle row by row: entries 0, n, 2n - 1), correctly rounded; for the
    gyro-bias model x and y add (accel_bias_sigma / gravity)^2, the tilt an unestimated b_a leaves."""
    f, _ = run
    s = f.f.settings
    P = np.array(f.get_state().P[:], dtype=np.float32)
    n = f.n
    floor = np.float32(0.0) if n == 9 else np.float32(s.accel_bias_sigma) / np.float32(s.gravity)
    expected = np.sqrt(P[[0, n, 2 * n - 1]] + np.array([floor * floor, floor * floor, 0], dtype=np.float32))
    assert np.array_equal(f.get_attitude_sigma(), expected)
    assert (floor > 0.005) == (n == 6)  # 0.05 / 9.81: the gyro-bias model's, above its P's tilt sigma here
    assert np.allclose(f.get_attitude_sigma(), np.sqrt(np.diag(f.attitude_covariance())), rtol=1e-6, atol=0)


@pytest.mark.parametrize("accel_bias", [False, True], ids=["gyro-bias", "gyro-accel-bias"])
def test_bias_getters_read_a_restored_state(accel_bias):
    f = CBias(BiasEkfSettings(accel_bias=accel_bias), library=CBiasLibrary("float"))
    assert f.init([0.1, -0.2, 9.8], 0.3) == OK
    st = f.get_state()
    st.gyro_bias[:] = [0.011, -0.007, 0.003]
    if accel_bias:
        st.accel_bias[:] = [0.03, -0.02, 0.01]
    assert f.set_state(st) == OK
    assert np.array_equal(f.get_gyro_bias(), np.float32([0.011, -0.007, 0.003]))
    assert np.array_equal(f.get_accel_bias(), np.float32([0.03, -0.02, 0.01] if accel_bias else [0.0, 0.0, 0.0]))
    diag = np.array(st.P[:], dtype=np.float32)[[0, f.n, 2 * f.n - 1]]
    # the gyro-bias model's b_a floor on x and y (test_attitude_sigma_is_the_root_of_the_attitude_variances)
    assert np.allclose(f.get_attitude_sigma() ** 2, diag + np.diag(f.attitude_floor()), rtol=1e-6, atol=0)


# float: measured 5.1e-7, 4x. Double: measured 3.4e-15 (15 ε): the pitch's asin amplifies the sine's rounding
# by 1/cos(pitch), 14 at |pitch| 1.5; the bound is 4 such ε (3.6x; 1e-12 was 290x)
@pytest.mark.parametrize("precision,tol", [("float", 2e-6), ("double", 4 * EPS / np.cos(1.5))],
                         ids=["float", "double"])
def test_euler_getter_returns_the_angles_the_attitude_was_made_from(precision, tol):
    """hf_bias_get_euler of q = quat(Rz(yaw) Ry(pitch) Rx(roll)) gives (roll, pitch, yaw) back, within a few
    float ulps (the runtime's atan2 is within 2.8 ulp); at pitch ±90° the sine rounds past 1 and the angle
    is clamped to ±π/2, not NaN; a NULL output is HF_ERR_ARG."""
    rng = np.random.default_rng(7)
    f = CBias(BiasEkfSettings(), library=CBiasLibrary(precision))
    assert f.init([0.0, 0.0, G], 0.0) == OK
    cases = [rng.uniform([-np.pi, -1.5, -np.pi], [np.pi, 1.5, np.pi]) for _ in range(20)]
    for roll, pitch, yaw in cases:
        f.f.state.q[:] = quat_of(body_R(yaw, roll, pitch))
        np.testing.assert_allclose(f.get_euler(), [roll, pitch, yaw], rtol=0, atol=tol)
    # ±90° pitch with q0 = |q2| one ulp above sqrt(1/2): the sine 2 q0 q2 rounds past ±1; clamped, the pitch
    # is ±π/2 (asin(1) = atan2(1, 0)) to the precision's rounding of π/2, where unclamped it is NaN
    half = np.nextafter(f.L.dtype(np.sqrt(0.5)), f.L.dtype(1.0))
    for sign in (1.0, -1.0):
        f.f.state.q[:] = [half, 0.0, sign * half, 0.0]
        assert 2 * half * half > 1 and abs(f.get_euler()[1] - sign * np.pi / 2) <= 2 * np.finfo(f.L.dtype).eps
    assert f.L.lib.hf_bias_get_euler(ctypes.byref(f.f), None) == ERR_ARG
    assert f.L.lib.hf_bias_get_euler(None, (f.L.real * 3)()) == ERR_ARG


def test_rest_detector_follows_pyrefs_with_a_learnt_bias():
    """The rest detector of the C (double) and of pyref, sample by sample, on a still IMU whose gyro reads
    a bias the filter already holds (0.027 rad/s, near the 0.035 rad/s threshold) with small seeded noise:
    the low-passed gyro and accelerometer equal pyref's to double rounding, the rest flags agree, and the
    detector says still after rest_time (the bias is removed before the test, so |w| ~ 0)."""
    rng = np.random.default_rng(11)
    bias = np.array([0.02, -0.015, 0.01])
    settings = BiasEkfSettings(level_time=0.0)  # levelled at once: the bias is then written into the state
    py = BiasEkf(settings)
    c = CBias(settings, library=CBiasLibrary("double"))
    acc0 = np.array([0.0, 0.0, G])
    assert py.init(acc0) == OK and c.init(acc0, 0.0) == OK
    py.bg = bias.copy()
    st = c.get_state()
    st.gyro_bias[:] = bias
    assert c.set_state(st) == OK
    n = int((settings.rest_time + 1.0) / DT)
    gaps, scale = np.zeros(2), np.array([2e-4, G])  # the low-passed gyro (rad/s) and accelerometer: their scales
    for k in range(n):
        gyro, acc = bias + rng.normal(0, scale[0], 3), acc0 + rng.normal(0, 0.02, 3)
        assert py.predict(gyro, DT) == OK and c.predict(gyro, DT) == OK
        assert py.update_accel(acc) == c.update_accel(acc)
        r = c.f.rest
        gaps = np.maximum(gaps, [np.abs(np.array(r.gyro_lp[:]) - py.rest_detector.gyro_lp).max(),
                                 np.abs(np.array(r.accel_lp[:]) - py.rest_detector.accel_lp).max()] / scale)
        assert bool(r.at_rest) == py.rest, k
    assert py.rest and c.get_rest() == 1
    print(f"\nrest detector, double C vs pyref over {n} steps: gyro_lp {gaps[0] * scale[0]:.1e} rad/s, accel_lp "
          f"{gaps[1] * scale[1]:.1e} m/s² ({in_eps(gaps.max(), n):.2g} √n·ε·scale)")
    assert gaps.max() <= double_walk(n, 1.0, REST_CONDITION)
