"""The accel-bias model learns b_a only where it is observable (hf_bias.c accel_bias_observable, pyref's
accel_bias_observable; docs/bias_filter.md "Learning b_a where it is observable"): a constructed level body
with a known b_a, first still (only the vertical axis is learnt), then turning its yaw at 0.8 rad/s (every
axis), then carried back and forth (none: a hand-held move would enter b_a). What each phase may learn is
asserted; how well a turn separates b_a from the tilt is not (docs/bias_filter.md). The C against the numpy
reference on the bits and the estimates, and each phase against what its observability allows."""
import numpy as np
import pytest

from hoverfuse.firmware_c.bias_binding import CBias
from hoverfuse.pyref.reference.bias_ekf import BiasEkf, BiasEkfSettings

DT, G = 0.005, 9.81
PHASES = {"still": 15.0, "turning": 15.0, "moving": 10.0}  # s, in this order
B_A = np.array([0.08, -0.06, 0.05])  # m/s², body frame: below the 0.05 prior's 2σ on x, y
YAW_RATE = 0.8  # rad/s: the excitation low-passed over accel_tau (3 s) passes 0.5 after ~3 s
MOVE = (1.5, 0.4)  # m/s², Hz: a horizontal back-and-forth of ±23 cm


def imu(rng):
    """(gyro, accel, phase of each sample) of the level body: b_g 0, white noise at the defaults' densities."""
    n = {k: int(round(v / DT)) for k, v in PHASES.items()}
    phase = np.repeat(list(n), list(n.values()))
    t = np.arange(len(phase)) * DT
    gyro = np.zeros((len(t), 3))
    gyro[phase == "turning", 2] = YAW_RATE
    acc = np.tile([0.0, 0.0, G], (len(t), 1)) + B_A  # yaw does not move a level body's gravity
    moving = phase == "moving"
    acc[moving, 0] += MOVE[0] * np.sin(2 * np.pi * MOVE[1] * t[moving])  # yaw 0 there: world x is body x
    gyro += rng.normal(0.0, 1.7e-4 / np.sqrt(DT), gyro.shape)
    acc += rng.normal(0.0, 0.02, acc.shape)
    return gyro, acc, phase


@pytest.fixture(scope="module")
def runs():
    rng = np.random.default_rng(21)
    gyro, acc, phase = imu(rng)
    c, py = CBias(model=1), BiasEkf(BiasEkfSettings(accel_bias=True))
    for f in (c, py):
        f.init(acc[0], 0.0)
    log = {"c_bits": [], "py_bits": [], "c_ba": [], "py_ba": []}
    for k in range(len(gyro)):
        if k:
            c.predict(gyro[k], DT)
            py.predict(gyro[k], DT)
        c.update_accel(acc[k])
        py.update_accel(acc[k])
        log["c_bits"].append(c.get_accel_bias_learning())
        log["py_bits"].append(sum(1 << i for i, on in enumerate(py.accel_bias_learning) if on))
        log["c_ba"].append(np.array(c.ba, dtype=float))
        log["py_ba"].append(py.ba.copy())
    return {k: np.array(v) for k, v in log.items()}, phase


def test_c_learns_the_axes_the_reference_learns(runs):
    log, _ = runs
    same = log["c_bits"] == log["py_bits"]
    assert same.mean() > 0.999  # a float threshold crossing may differ by a sample
    # float against double: 10x the 1e-5 m/s² float walk of tests/c/bias/test_bias_cross_check.py
    assert np.abs(log["c_ba"] - log["py_ba"]).max() < 1e-4


def test_still_level_learns_only_the_vertical_axis(runs):
    log, phase = runs
    still = phase == "still"
    late = still & (np.arange(len(phase)) * DT > 2.0)  # after the levelling window and the detector's start
    assert np.all(log["c_bits"][late] == 0b100)
    # the horizontal axes never move (init leaves b_a at 0); z converges on the truth (σ 0.05 prior, 13 s)
    assert np.all(log["c_ba"][still, 0:2] == 0.0)
    # closer to the truth than the prior's mean by half (measured 0.012 off after the 1 s window's overshoot)
    assert abs(log["c_ba"][still][-1, 2] - B_A[2]) < 0.5 * B_A[2]


def test_a_turning_yaw_lets_every_axis_learn(runs):
    log, phase = runs
    turning = np.flatnonzero(phase == "turning")
    assert np.all(log["c_bits"][turning[len(turning) // 2:]] == 0b111)  # from 7.5 s of turning on
    moved = log["c_ba"][turning[-1], 0:2]
    # learning, and bounded: within the prior's 3σ (measured -0.011, -0.129 against the true 0.08, -0.06: 10 s
    # of turning separate b_a from the tilt the levelling gave it only in part, as without the gating)
    assert np.all(moved != 0.0) and np.all(np.abs(moved) < 3 * 0.05)


def test_a_hand_held_move_learns_no_horizontal_axis(runs):
    log, phase = runs
    moving = np.flatnonzero(phase == "moving")
    moving = moving[int(3.0 / DT):]  # after the turn's excitation has decayed below 0.5 rad/s (τ 3 s from 0.8)
    bits = log["c_bits"][moving]
    assert np.all(bits & 0b011 == 0)  # x, y: neither vertical nor turning
    # the steady-force test, |lp(a) - v| < 0.5 m/s², refuses even the vertical axis over most of the move
    # (the 1.5 m/s² swing passes near 0 twice a period: measured 44 % of the samples refused)
    assert (bits == 0).mean() > 0.3
    ba = log["c_ba"][moving]
    assert np.all(ba[:, 0:2] == ba[0, 0:2])  # the horizontal b_a bit for bit
