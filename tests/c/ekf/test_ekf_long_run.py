"""One hour at 200 Hz (720,000 steps, heading every 10th) through the C batch entry point: the float build
stays healthy and within a stated bound of the double build. And a run split in two (state saved and
restored midway) equals an uninterrupted one bit for bit."""
import numpy as np
import pytest

from hoverfuse.firmware_c.binding import CEkf

RATE = 200.0
N_HOUR = 720_000
# Float vs double over the hour (measured: max 4.0e-5, almost all in q3, i.e. yaw): float
# rounding of the gyro integration is a random walk that the heading updates (sigma 0.02 rad, 20 Hz) pull
# back only slowly, so the yaw gap is larger than the tilt gap (< 4e-6) but bounded, and it does not grow.
FLOAT_VS_DOUBLE_Q = 1e-4


def _quat(roll, pitch, yaw):
    cr, sr, cp, sp = np.cos(roll / 2), np.sin(roll / 2), np.cos(pitch / 2), np.sin(pitch / 2)
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    return np.stack([cy * cp * cr + sy * sp * sr, cy * cp * sr - sy * sp * cr,
                     cy * sp * cr + sy * cp * sr, sy * cp * cr - cy * sp * sr], axis=-1)


def _mul(a, b):
    a0, a1, a2, a3 = np.moveaxis(a, -1, 0)
    b0, b1, b2, b3 = np.moveaxis(b, -1, 0)
    return np.stack([a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3, a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
                     a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1, a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0], axis=-1)


def hover_hour(n=N_HOUR, seed=1):
    """Analytic hover attitude (slow roll/pitch sway, yaw turning back and forth), exact body rates between
    samples, accelerometer = gravity in the body frame, all with MEMS-like noise and a small gyro bias."""
    rng = np.random.default_rng(seed)
    t = np.arange(n + 1) / RATE
    roll = 0.06 * np.sin(2 * np.pi * t / 7.0) + 0.02 * np.sin(2 * np.pi * t / 1.3)
    pitch = 0.05 * np.sin(2 * np.pi * t / 9.0 + 1.0)
    yaw = 1.5 * np.sin(2 * np.pi * t / 300.0) + 0.3 * np.sin(2 * np.pi * t / 17.0)
    q = _quat(roll, pitch, yaw)
    d = _mul(q[:-1] * np.array([1, -1, -1, -1]), q[1:])       # q_{k-1}^-1 q_k
    angle = 2 * np.arctan2(np.linalg.norm(d[:, 1:], axis=1), d[:, 0])
    axis = d[:, 1:] / np.maximum(np.linalg.norm(d[:, 1:], axis=1, keepdims=True), 1e-300)
    gyro = axis * (angle * RATE)[:, None] + np.array([0.0005, -0.0003, 0.0004]) + rng.normal(0, 0.003, (n, 3))
    q0, q1, q2, q3 = q[1:].T
    g = 9.81 * np.stack([2 * (q1 * q3 - q0 * q2), 2 * (q2 * q3 + q0 * q1), q0 ** 2 - q1 ** 2 - q2 ** 2 + q3 ** 2], 1)
    acc = g + rng.normal(0, 0.1, (n, 3))
    yaw_meas = np.full(n, np.nan)
    yaw_meas[9::10] = yaw[1:][9::10] + rng.normal(0, 0.02, n // 10)
    acc0 = 9.81 * np.array([2 * (q[0, 1] * q[0, 3] - q[0, 0] * q[0, 2]), 2 * (q[0, 2] * q[0, 3] + q[0, 0] * q[0, 1]),
                            q[0, 0] ** 2 - q[0, 1] ** 2 - q[0, 2] ** 2 + q[0, 3] ** 2])
    return gyro, acc, np.full(n, 1.0 / RATE), yaw_meas, acc0, float(yaw[0]), q[1:]


def _run(lib, seq, **settings):
    gyro, acc, dt, yaw, acc0, yaw0, _ = seq
    ekf = CEkf(library=lib, heading_sigma=0.02, **settings)
    assert ekf.init(acc0, yaw0) == 0
    q, status, P = ekf.run_batch(gyro, acc, dt, yaw, with_P=True)
    return ekf, q.astype(np.float64), status, P.astype(np.float64)


@pytest.fixture(scope="module")
def hour():
    return hover_hour()


def test_one_hour_float_stays_healthy_and_close_to_double(hour, clib_float, clib_double):
    _, qf, sf, Pf = _run(clib_float, hour)
    _, qd, sd, _ = _run(clib_double, hour)
    assert len(qf) == N_HOUR and set(sf) == {0} and set(sd) == {0}
    assert np.abs(np.linalg.norm(qf, axis=1) - 1).max() <= 1e-6
    iu = np.triu_indices(4)
    P = np.zeros((N_HOUR, 4, 4))
    P[:, iu[0], iu[1]] = Pf
    P[:, iu[1], iu[0]] = Pf
    eig = np.linalg.eigvalsh(P[::100])
    assert eig.min() > 0 and eig.max() < 1e-2  # positive definite and bounded: no collapse, no blow-up
    sign = np.sign(np.sum(qf * qd, axis=1, keepdims=True))
    diff = np.abs(qf - sign * qd).max(axis=1)
    gap, early, late = diff.max(), diff[:N_HOUR // 2].max(), diff[N_HOUR // 2:].max()
    print(f"\nfloat vs double over 1 h: max|dq| = {gap:.2e} (first half {early:.2e}, second half {late:.2e})")
    assert gap <= FLOAT_VS_DOUBLE_Q
    assert late <= 2 * early  # no drift
    q_true = hour[-1]
    err = 2 * np.degrees(np.arccos(np.minimum(1, np.abs(np.sum(qf * q_true, axis=1)))))
    assert np.sqrt(np.mean(err ** 2)) < 2.0  # and it is a working estimate, not just two equal numbers


@pytest.mark.parametrize("precision", ["float", "double"])
def test_split_run_equals_uninterrupted(clib_float, clib_double, precision):
    lib = clib_float if precision == "float" else clib_double
    seq = hover_hour(20_000, seed=5)
    gyro, acc, dt, yaw, acc0, yaw0, _ = seq
    gated = dict(accel_norm_gate=0.2, accel_innovation_gate=16.3, heading_innovation_gate=13.8)
    whole, q_whole, s_whole, _ = _run(lib, seq, **gated)
    for split in (1, 7_777, 19_999):
        first = CEkf(library=lib, heading_sigma=0.02, **gated)
        first.init(acc0, yaw0)
        qa, sa = first.run_batch(gyro[:split], acc[:split], dt[:split], yaw[:split])
        saved = first.state_bytes()
        second = CEkf(library=lib, heading_sigma=0.02)  # other settings: restore brings the saved ones
        second.restore(saved)
        qb, sb = second.run_batch(gyro[split:], acc[split:], dt[split:], yaw[split:])
        assert second.state_bytes() == whole.state_bytes()
        np.testing.assert_array_equal(np.concatenate([qa, qb]), q_whole.astype(qa.dtype))
        np.testing.assert_array_equal(np.concatenate([sa, sb]), s_whole)
