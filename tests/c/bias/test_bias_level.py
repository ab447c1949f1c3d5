"""The levelling window and the measured spreads of the bias-aware filter (hf_bias.c, pyref's BiasEkf;
docs/bias_filter.md "Levelling and the measured spreads"), on constructed still sequences with white
accelerometer and gyro noise of known σ (a vibration the settings do not state):

- after level_time the tilt is the window's mean, within the bound its spread gives, while the first
  sample alone is far off; the window ends at the sample nearest level_time in C and pyref alike;
- re-levelling keeps the Z-Y-X yaw;
- the spreads converge to the σ² of the noise, and R_a and the rate variance use them;
- C (double) follows pyref sample by sample through the window and after it.
"""
import math

import numpy as np
import pytest

from hoverfuse.firmware_c.bias_binding import CBias, CBiasLibrary
from hoverfuse.pyref.reference.bias_ekf import BiasEkf, BiasEkfSettings
from hoverfuse.pyref.reference import quaternion as quat
from support.rounding import EPS, double_walk, in_eps

DT, G = 0.005, 9.81
TILT = np.array([0.06, -0.04])  # roll, pitch of the still body, rad
# double C against pyref, q through the window and after: condition · √n · ε (tests/support/rounding.py),
# measured 2.8e-15 / 2.4e-15 over 400 steps (conditions 0.64 / 0.54, b_g / b_g+b_a); the condition 3 is 5x
Q_CONDITION = 3.0
# the spreads after 2,000 steps, relative: double measured 0 (the same operations in the same order), bound
# 4 ε for a multiply-add contracted on one side; float measured 2.2e-7 and 1.9e-7, bound 1.5e-6 (7x; 1e-4 was 450x)
SPREAD_BOUND = {"double": 4 * EPS, "float": 1.5e-6}


def _still(n, seed, accel_sigma, gyro_sigma, yaw=0.7):
    """A still body at TILT and yaw: the specific force g up in the body frame plus white noise."""
    rng = np.random.default_rng(seed)
    q = quat.from_euler(TILT[0], TILT[1], yaw)
    g_body = quat.to_rotation_matrix(q).T @ np.array([0.0, 0.0, G])
    acc = g_body + rng.normal(0, accel_sigma, (n, 3))
    gyro = rng.normal(0, gyro_sigma, (n, 3))
    return gyro, acc, q


def _run(f, gyro, acc, yaw=0.7):
    assert f.init(acc[0], yaw) == 0
    out = {"q": [], "levelling": [], "spread": [], "gyro_spread": []}
    for k in range(1, len(gyro)):
        assert f.predict(gyro[k], DT) == 0 and f.update_accel(acc[k]) == 0
        c = isinstance(f, CBias)
        out["q"].append(f.q)
        out["levelling"].append(bool(f.get_levelling()) if c else f.levelling)
        out["spread"].append(float(f.f.spread2) if c else f.spread2)
        out["gyro_spread"].append(float(f.f.gyro_spread2) if c else f.gyro_spread2)
    return {k: np.array(v) for k, v in out.items()}


def _tilt_error(q, q_true):
    """The inclination between two attitudes: the angle between their gravity directions in the body."""
    a, b = (quat.to_rotation_matrix(x)[2] for x in (q, q_true))
    return math.acos(min(1.0, float(a @ b)))


@pytest.mark.parametrize("accel_bias", [False, True], ids=["gyro-bias", "gyro-accel-bias"])
def test_the_window_levels_on_the_mean_and_ends_at_level_time(accel_bias):
    gyro, acc, q_true = _still(400, seed=3, accel_sigma=2.0, gyro_sigma=0.0)
    s = BiasEkfSettings(accel_bias=accel_bias)
    c, r = _run(CBias(s, library=CBiasLibrary("double")), gyro, acc), _run(BiasEkf(s), gyro, acc)
    # the init sample and 199 more make level_time = 1 s at 200 Hz: the flag falls at the 199th update
    assert not c["levelling"][199:].any() and c["levelling"][:198].all()
    assert np.array_equal(c["levelling"], r["levelling"])
    gap, n = np.abs(c["q"] - r["q"]).max(), len(gyro)  # double C = pyref, window and after
    print(f"\nlevelling, double C vs pyref, q over {n} steps: {gap:.1e} ({in_eps(gap, n):.2g} √n·ε)")
    assert gap <= double_walk(n, 1.0, Q_CONDITION)
    first = _tilt_error(quat.from_euler(*quat.to_euler(c["q"][0])), q_true)
    levelled = _tilt_error(c["q"][198], q_true)
    # the mean of 200 samples of σ 2 m/s² per axis: its tilt error ~ 2/√200/g = 0.014 rad per axis, 0.02
    # over both (measured 0.026); the bound 0.04 is 2σ of that, while the one sample is 0.33 rad off
    assert levelled < 0.04 < first


def test_relevelling_keeps_the_yaw():
    """In the window every sample re-levels q; the Z-Y-X yaw it had stays (a minimal rotation would move
    it by roll·pitch), to double rounding, in C and in pyref."""
    gyro, acc, _ = _still(100, seed=4, accel_sigma=1.0, gyro_sigma=0.0, yaw=2.5)
    for f in (CBias(library=CBiasLibrary("double")), BiasEkf()):
        out = _run(f, gyro, acc, yaw=2.5)
        yaw = np.array([quat.to_euler(q)[2] for q in out["q"]])
        assert out["levelling"].all() and np.abs(yaw - 2.5).max() < 1e-12


@pytest.mark.parametrize("precision", ["float", "double"])
def test_the_spreads_measure_the_noise(precision):
    """White noise of σ per axis: lp(|Δa|²/6) and lp(|Δ²ω|²/18) converge to σ². |Δa|² = 2σ² χ²₃ has a
    relative variance of 2/3, neighbouring differences share a sample (their squares correlate by 1/4:
    ×1.5), and the one-pole low-pass (τ = 1 s) averages 2τ/Δt = 400 of them: a relative σ of
    √(2/3 · 1.5 / 400) = 5 %. The second differences' squares correlate by 4/9 and 1/36 at lags 1 and 2
    (×1.94): 5.7 %. The bounds are 3σ: 15 % and 17 % (measured 0.7 % and 5.3 %)."""
    sa, sg = 1.5, 0.02
    gyro, acc, _ = _still(2000, seed=5, accel_sigma=sa, gyro_sigma=sg)
    out = _run(CBias(library=CBiasLibrary(precision)), gyro, acc)
    assert abs(out["spread"][-1] / sa ** 2 - 1) < 0.15
    assert abs(out["gyro_spread"][-1] / sg ** 2 - 1) < 0.17
    r = _run(BiasEkf(), gyro, acc)
    gaps = [abs(out[k][-1] / r[k][-1] - 1) for k in ("spread", "gyro_spread")]
    n = len(gyro)
    print(f"\nspreads, {precision} C vs pyref after {n} steps: relative {gaps[0]:.1e}, {gaps[1]:.1e}")
    assert max(gaps) <= SPREAD_BOUND[precision]


def test_the_spread_weakens_the_gravity_update():
    """R_a = (accel_sigma² + spread)(1 + …): the accel innovation's S, in the C's record, holds it."""
    gyro, acc, _ = _still(600, seed=6, accel_sigma=1.5, gyro_sigma=0.0)
    f = CBias(library=CBiasLibrary("double"))
    _run(f, gyro, acc)
    spread_before = float(f.f.spread2)  # what the next update's R_a used
    P = f.P
    assert f.predict(gyro[-1], DT) == 0 and f.update_accel(acc[-1]) == 0
    S = np.array(f.get_accel_innovation()[3:9])
    H_PHt = (G ** 2) * np.array([P[1, 1], P[0, 0]])  # world axes x, y: H_θ = g [e_z]×
    r_a = np.mean([S[0], S[3]]) - np.mean(H_PHt)
    assert r_a > spread_before and abs(r_a / (0.2 ** 2 + spread_before) - 1) < 0.05


def test_level_time_zero_levels_on_the_one_sample():
    gyro, acc, _ = _still(10, seed=7, accel_sigma=0.01, gyro_sigma=0.0)
    for f in (CBias(BiasEkfSettings(level_time=0.0), library=CBiasLibrary("double")),
              BiasEkf(BiasEkfSettings(level_time=0.0))):
        assert not _run(f, gyro, acc)["levelling"].any()
