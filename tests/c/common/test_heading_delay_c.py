"""The C delayed headings (firmware_c/common/hf_heading_delay.c) against pyref/reference/heading_delay.py: the
compensated yaw and sigma of headings at random ages, float and double; the errors (age beyond the history, a
history not yet filled, a capture before it) leave the history bit for bit; the yaw increment is the
prediction's only, the updates between capture and now do not enter; strict builds at any capacity."""
import ctypes
import math
import subprocess

import numpy as np
import pytest

from hoverfuse.firmware_c import manifest
from hoverfuse.firmware_c.heading_delay_binding import CHeadingDelay
from hoverfuse.pyref.reference.bias_ekf import BiasEkf, BiasEkfSettings
from hoverfuse.pyref.reference.heading_delay import HeadingDelay, wrap
from support.tools import require_tools

STRICT = ["-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Wconversion", "-Wdouble-promotion", "-Wshadow", "-Wundef",
          "-Wmissing-prototypes", "-Werror", "-ffp-contract=off"]
UNIT = {"float": 2.0 ** -24, "double": 2.0 ** -53}  # unit roundoff
RANGE = 5  # HF_ERR_RANGE


def _sequence(rng, n=400, dtype=np.float32):
    """n predictions of a fast turn (up to 2 rad/s at 200 Hz, dt jittered), yaws in (-pi, pi] rounded to the
    C's precision so both sides start from the same numbers."""
    dt = (0.005 * rng.uniform(0.5, 1.5, n)).astype(dtype).astype(float)
    rate = 2.0 * np.sin(np.cumsum(dt) * 3.0) + rng.normal(0, 0.3, n)
    after = np.array([wrap(v) for v in np.cumsum(rate * dt)])
    before = np.array([wrap(v) for v in after - rate * dt + rng.normal(0, 1e-3, n)])  # updates moved it
    t_us = (np.cumsum(dt) * 1e6).astype(np.int64) + 2 ** 32 - 300_000  # the clock wraps inside the run
    return dt, before.astype(dtype).astype(float), after.astype(dtype).astype(float), t_us


@pytest.mark.parametrize("precision", ["float", "double"])
def test_c_compensation_matches_pyref_at_random_ages(precision):
    """C vs pyref on the same pushes: every 7th prediction a heading at a random age (0..70, some beyond the
    64 held): the same statuses, yaw and sigma within the derived rounding bound."""
    rng = np.random.default_rng(23)
    dtype = np.float32 if precision == "float" else np.float64
    dt, before, after, t_us = _sequence(rng, dtype=dtype)
    c, ref = CHeadingDelay(1.7e-4, precision), HeadingDelay(1.7e-4)
    u, worst, checked = UNIT[precision], 0.0, 0
    for k in range(len(dt)):
        assert int(c.push(t_us[k], dt[k], before[k], after[k])) == int(ref.push(t_us[k], dt[k], before[k], after[k]))
        if k % 7:
            continue
        age, yaw, sigma = int(rng.integers(0, 71)), float(dtype(rng.uniform(-3.2, 3.2))), float(dtype(0.01))
        (sc, yc, gc), (sr, yr, gr) = c.compensate(age, yaw, sigma), ref.compensate(age, yaw, sigma)
        assert int(sc) == int(sr) and (sc == 0) == (age <= min(k + 1, 64))
        if sc != 0:
            continue
        # recursive summation of `age` increments, each |.| <= pi after its wrap, partial sums <= age*pi:
        # each increment (1 subtraction, 2 wraps: ~3 roundings of <= 2pi) and each addition (<= age*pi)
        # rounds once, then 2 more wraps and an addition; all in units of u
        bound = u * (age * (3 * 2 * math.pi + age * math.pi) + 4 * 2 * math.pi)
        gap = abs(wrap(yc - yr))
        assert gap <= bound, (age, gap, bound)
        assert abs(gc - gr) <= 8 * u * gr  # a sum of <= 64 dt (relative 64 u, on a term ~1e-5 of sigma^2), a sqrt
        worst, checked = max(worst, gap / max(bound, 1e-300)), checked + 1
    assert checked > 40 and (worst > 0 or precision == "double")  # the float side did round: the check looks


def test_age_from_capture_time_matches_pyref_across_the_clock_wrap():
    """hf_heading_delay_age vs pyref for captures between, on and before the held predictions' times (the
    µs clock wraps past 2^32 inside the sequence)."""
    rng = np.random.default_rng(5)
    dt, before, after, t_us = _sequence(rng, n=150)
    c, ref = CHeadingDelay(1e-3), HeadingDelay(1e-3)
    for k in range(len(dt)):
        c.push(t_us[k], dt[k], before[k], after[k]), ref.push(t_us[k], dt[k], before[k], after[k])
    for t in [*t_us[80:150:3], *(t_us[90:150:5] - 1), t_us[-1] + 5000, t_us[85] - 1, t_us[86]]:
        (sc, ac), (sr, ar) = c.age(int(t)), ref.age(int(t))
        assert (int(sc), ac) == (int(sr), ar), t
    assert c.age(int(t_us[-1]))[1] == 0 and c.age(int(t_us[-11]))[1] == 10  # on a prediction's end
    assert int(c.age(int(t_us[85]) - 1)[0]) == RANGE  # 150 pushed, 64 held: the 86th is the oldest


def _bytes(c):
    return bytes(ctypes.string_at(ctypes.addressof(c.h), ctypes.sizeof(c.h)))


def test_errors_leave_the_history_unchanged():
    """Age beyond what is held (not yet filled; beyond the capacity), a capture before the history, bad
    arguments: an HfStatus error and the struct bit for bit as before."""
    c = CHeadingDelay(1e-3)
    for k in range(10):
        assert c.push(1000 * (k + 1), 0.005, 0.0, 0.01 * k) == 0
    cases = [(c.compensate, (11, 0.1, 0.01), RANGE), (c.compensate, (10, math.nan, 0.01), 3),
             (c.compensate, (3, 0.1, 0.0), 1), (c.age, (999,), RANGE)]
    for fn, args, want in cases:
        before = _bytes(c)
        assert int(fn(*args)[0]) == want and _bytes(c) == before, args
    before = _bytes(c)
    assert c.push(12_000, 0.0, 0.0, 0.1) == 4 and c.push(12_000, 0.005, math.inf, 0.1) == 3 and _bytes(c) == before
    assert c.compensate(10, 0.1, 0.01)[0] == 0  # all ten held are usable
    for k in range(100):
        c.push(20_000 + 1000 * k, 0.005, 0.0, 0.0)
    assert c.count == 64 and c.compensate(64, 0.1, 0.01)[0] == 0 and c.compensate(65, 0.1, 0.01)[0] == RANGE


def test_updates_between_capture_and_now_do_not_enter():
    """A bias-aware filter (pyref) turning at 1 rad/s, a heading update every 4th prediction: the compensated
    yaw is the capture-time heading plus the predictions' own yaw increments, which differs from the naive
    psi_est_now - psi_est_then by the updates' moves (here ~1e-2 rad, so a history of estimates would fail)."""
    s = BiasEkfSettings(accel_bias=False, heading_sigma=0.01)
    f = BiasEkf(s)
    assert f.init(np.array([0.0, 0.0, 9.81]), 0.0) == 0
    c = CHeadingDelay(s.gyro_noise_density, "double")
    gyro, yaws, increments = np.array([0.0, 0.0, 1.0]), [], []
    for k in range(40):
        yaw0 = _yaw(f)
        assert f.predict(gyro, 0.005) == 0
        yaw1 = _yaw(f)
        c.push(5000 * (k + 1), 0.005, yaw0, yaw1)
        increments.append(wrap(yaw1 - yaw0))
        if k % 4 == 3:
            f.update_heading(yaw1 + 0.05, 0.01)  # a heading 0.05 rad off pulls the estimate
        yaws.append(_yaw(f))
    age = 30
    status, yaw_now, _ = c.compensate(age, 0.2, 0.01)
    assert status == 0
    assert abs(wrap(yaw_now - (0.2 + sum(increments[-age:])))) < 1e-12  # double rounding of 30 terms
    naive = wrap(0.2 + yaws[-1] - yaws[-1 - age])
    assert abs(wrap(naive - yaw_now)) > 5e-3  # the updates moved the estimate by this much


def _yaw(f):
    w, x, y, z = f.q
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


@pytest.mark.parametrize("precision", ["float", "double"])
@pytest.mark.parametrize("capacity", [1, 8, 64, 1000])
def test_strict_build_at_any_capacity(precision, capacity, tmp_path):
    require_tools("gcc")
    flags = [*STRICT, *manifest.include_flags("common", precision), f"-DHF_HEADING_DELAY_CAPACITY={capacity}"]
    flags += ["-DHF_DOUBLE"] if precision == "double" else []
    result = subprocess.run(["gcc", *flags, "-c", str(manifest.HERE / "common" / "hf_heading_delay.c"), "-o",
                             str(tmp_path / "hd.o")], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr


def test_a_small_capacity_refuses_what_it_cannot_hold():
    c = CHeadingDelay(1e-3, capacity=8)
    for k in range(20):
        c.push(1000 * k, 0.005, 0.0, 0.02)
    assert c.count == 8 and c.compensate(8, 0.0, 0.01)[0] == 0 and c.compensate(9, 0.0, 0.01)[0] == RANGE
    assert abs(c.compensate(8, 0.0, 0.01)[1] - 0.16) < 1e-6  # 8 increments of 0.02 (float)
