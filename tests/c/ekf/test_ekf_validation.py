"""Every C entry point rejects bad input with its status code and leaves the state bit-identical."""
import ctypes
import math

import numpy as np
import pytest

from hoverfuse.firmware_c.binding import SETTINGS_FIELDS, CEkf
from support.rounding import double_walk

OK, ERR_ARG, NOT_INIT, NONFINITE, ERR_DT, ERR_RANGE, ZERO_ACCEL, NUMERIC, SKIPPED, REJECTED = range(10)
LEVEL = [0.0, 0.0, 9.81]
# test_heading_with_its_own_sigma, C against pyref after init, predict and two updates: float measured 2.3e-8,
# bound 2e-7 (9x, 3 float ulps of 1; 1e-6 was 43x); double measured 3.5e-18 (one last bit of a small
# component), bound √4·ε (tests/support/rounding.py, condition 1: a rounding a call; 1e-13 was 3e4x)
HEADING_SIGMA_TOL = {"float": 2e-7, "double": double_walk(4)}


@pytest.fixture(params=["float", "double"])
def lib(request, clib_float, clib_double):
    return clib_float if request.param == "float" else clib_double


def started(lib, **settings):
    ekf = CEkf(library=lib, **settings)
    assert ekf.init([0.3, -0.2, 9.7], 0.4) == OK
    assert ekf.predict([0.01, 0.02, 0.03], 0.005) == OK
    assert ekf.update_accel([0.3, -0.2, 9.7]) == OK
    return ekf


# Each field's rule as hf_ekf.h documents it: sigmas, gravity and the limits > 0, densities and gates >= 0.
MUST_BE_POSITIVE = {"accel_sigma", "heading_sigma", "gravity", "initial_tilt_sigma", "initial_yaw_sigma",
                    "dt_max", "gyro_max", "accel_max"}


@pytest.mark.parametrize("field", SETTINGS_FIELDS)
def test_each_setting_is_checked_by_its_own_rule(lib, field):
    def accepted(value):
        s = lib.settings(**{"gyro_sigma": 0.01, field: value})  # process noise even with no density
        return lib.lib.hf_ekf_settings_check(ctypes.byref(s)) == OK
    assert accepted(1.0)
    assert accepted(0.0) == (field not in MUST_BE_POSITIVE)
    assert not accepted(-1e-3) and not accepted(math.nan) and not accepted(math.inf)


def test_settings_are_checked(lib):
    for bad in ({"accel_sigma": 0.0}, {"heading_sigma": -1.0}, {"dt_max": math.nan},
                {"gyro_sigma": 0.0, "gyro_noise_density": 0.0}, {"accel_norm_gate": -0.1}):
        with pytest.raises(ValueError):
            CEkf(library=lib, **bad)
    assert lib.lib.hf_ekf_setup(None, None) == ERR_ARG
    assert lib.lib.hf_ekf_settings_check(None) == ERR_ARG


def test_calls_before_init_are_refused(lib):
    ekf = CEkf(library=lib)
    before = ekf.state_bytes()
    assert ekf.predict([0, 0, 0], 0.005) == NOT_INIT
    assert ekf.update_accel(LEVEL) == NOT_INIT
    assert ekf.update_heading(0.0) == NOT_INIT
    assert not ekf.initialized and ekf.state_bytes() == before


def test_init_from_gravity(lib):
    ekf = CEkf(library=lib)
    roll, pitch, yaw = 0.1, -0.2, 2.5
    g = 9.81
    acc = [-g * math.sin(pitch), g * math.cos(pitch) * math.sin(roll), g * math.cos(pitch) * math.cos(roll)]
    assert ekf.init(acc, yaw) == OK and ekf.initialized
    np.testing.assert_allclose(ekf.euler, [roll, pitch, yaw], atol=2e-6)
    q = ekf.q  # σt = σψ: isotropic across attitudes, the small norm variance along q
    np.testing.assert_allclose(ekf.P, 0.25 * 0.05 ** 2 * (np.eye(4) - np.outer(q, q)) + 1e-6 * np.outer(q, q),
                               atol=1e-9)


@pytest.mark.parametrize("acc, yaw, status", [
    ([math.nan, 0, 9.8], 0.0, NONFINITE), ([0, math.inf, 9.8], 0.0, NONFINITE), (LEVEL, math.nan, NONFINITE),
    ([0, 0, 1e6], 0.0, ERR_RANGE), ([0, 0, 0], 0.0, ZERO_ACCEL),
])
def test_init_rejections(lib, acc, yaw, status):
    ekf = started(lib)
    before = ekf.state_bytes()
    assert ekf.init(acc, yaw) == status
    assert ekf.state_bytes() == before


@pytest.mark.parametrize("gyro, dt, status", [
    ([math.nan, 0, 0], 0.005, NONFINITE), ([0, -math.inf, 0], 0.005, NONFINITE), ([0, 0, 0], math.nan, NONFINITE),
    ([0, 0, 0], 0.0, ERR_DT), ([0, 0, 0], -0.005, ERR_DT), ([0, 0, 0], 0.5, ERR_DT), ([0, 0, 0], math.inf, NONFINITE),
    ([0, 0, 40.0], 0.005, ERR_RANGE), ([-1e30, 0, 0], 0.005, ERR_RANGE),
])
def test_predict_rejections(lib, gyro, dt, status):
    ekf = started(lib)
    before = ekf.state_bytes()
    assert ekf.predict(gyro, dt) == status
    assert ekf.state_bytes() == before


@pytest.mark.parametrize("acc, status", [
    ([math.nan, 0, 9.8], NONFINITE), ([0, 0, -math.inf], NONFINITE), ([200.0, 0, 0], ERR_RANGE),
    ([0.0, 0.0, 0.0], ZERO_ACCEL),
])
def test_update_accel_rejections(lib, acc, status):
    ekf = started(lib)
    before = ekf.state_bytes()
    assert ekf.update_accel(acc) == status
    assert ekf.state_bytes() == before


def test_update_heading_rejects_nonfinite(lib):
    ekf = started(lib)
    before = ekf.state_bytes()
    for yaw in (math.nan, math.inf, -math.inf):
        assert ekf.update_heading(yaw) == NONFINITE
    assert ekf.state_bytes() == before


def test_null_pointers_are_refused(lib):
    ekf = started(lib)
    before = ekf.state_bytes()
    ptr = ctypes.byref(ekf._ekf)
    assert lib.lib.hf_ekf_init(ptr, None, 0.0) == ERR_ARG
    assert lib.lib.hf_ekf_predict(ptr, None, 0.005) == ERR_ARG
    assert lib.lib.hf_ekf_update_accel(ptr, None) == ERR_ARG
    assert lib.lib.hf_ekf_update_heading(None, 0.0) == ERR_ARG
    assert ekf.state_bytes() == before


def test_getters_refuse_null_and_fill_their_outputs(lib):
    ekf = started(lib)
    ptr = ctypes.byref(ekf._ekf)
    out = (lib.real * 16)()
    for name in ("hf_ekf_get_quaternion", "hf_ekf_get_covariance", "hf_ekf_get_error_covariance", "hf_ekf_get_euler"):
        getter = getattr(lib.lib, name)
        assert getter(None, out) == ERR_ARG and getter(ptr, None) == ERR_ARG, name
        assert getter(ptr, out) == OK, name
    for name in ("hf_ekf_get_accel_innovation", "hf_ekf_get_heading_innovation"):
        assert getattr(lib.lib, name)(None, out, out, out) == ERR_ARG
        assert getattr(lib.lib, name)(ptr, None, None, None) == OK  # every output is optional
    assert lib.lib.hf_ekf_get_counters(None, None, None, None) == ERR_ARG
    assert lib.lib.hf_ekf_get_counters(ptr, None, None, None) == OK
    flags = ctypes.c_uint32(7)
    assert lib.lib.hf_ekf_get_flags(None, ctypes.byref(flags)) == ERR_ARG and flags.value == 7  # left untouched
    assert lib.lib.hf_ekf_get_flags(ptr, None) == ERR_ARG
    assert lib.lib.hf_ekf_get_flags(ptr, ctypes.byref(flags)) == OK and flags.value == ekf.flags
    # The quaternion getter copies the stored q.
    np.testing.assert_array_equal(ekf.q, np.asarray(ekf._ekf.x[:4], dtype=np.float64))


def test_overflowing_step_is_refused_and_state_stays_finite(lib):
    """With the range checks opened wide, a huge rate overflows F q: the step must not be committed."""
    big = 1e38 if lib.precision == "float" else 1e300
    ekf = started(lib, gyro_max=big, dt_max=big)
    before = ekf.state_bytes()
    assert ekf.predict([big, big, big], big) == NUMERIC
    assert ekf.state_bytes() == before
    assert np.all(np.isfinite(ekf.q)) and np.all(np.isfinite(ekf.P))


def test_dynamic_acceleration_gate(lib):
    ekf = started(lib, accel_norm_gate=0.1)
    before = ekf.state_bytes()
    assert ekf.update_accel([0.0, 0.0, 1.2 * 9.81]) == SKIPPED
    assert ekf.counters == (1, 0, 0) and ekf.flags & 0x02
    assert ekf.state_bytes()[:-16] == before[:-16]  # only flags and counters changed
    assert ekf.update_accel([0.0, 0.0, 1.05 * 9.81]) == OK
    assert not ekf.flags & 0x02


def test_innovation_gate_rejects_an_outlier_but_records_it(lib):
    ekf = started(lib, heading_innovation_gate=9.21)  # χ²(2) at 99 %
    q, P = ekf.q, ekf.P
    assert ekf.update_heading(0.4 + 1.0) == REJECTED
    y, S, nis = ekf.heading_innovation
    assert nis > 9.21 and ekf.counters == (0, 0, 1) and ekf.flags & 0x08
    np.testing.assert_array_equal(ekf.q, q)
    np.testing.assert_array_equal(ekf.P, P)
    # the recorded NIS is yᵀ S⁻¹ y of the recorded innovation
    assert nis == pytest.approx(float(y @ np.linalg.solve(S, y)), rel=1e-4)
    assert ekf.update_heading(0.41) == OK and not ekf.flags & 0x08


def test_heading_with_its_own_sigma(lib):
    from hoverfuse.pyref.reference.ekf import Ekf

    ekf = started(lib)
    before = ekf.state_bytes()
    for sigma, status in ((math.nan, NONFINITE), (math.inf, NONFINITE), (0.0, ERR_RANGE), (-0.1, ERR_RANGE)):
        assert ekf.update_heading(0.5, sigma) == status
    assert ekf.state_bytes() == before
    # a smaller sigma pulls harder, exactly as the reference does with the same sigma
    ref = Ekf()
    ref.init([0.3, -0.2, 9.7], 0.4)
    ref.predict([0.01, 0.02, 0.03], 0.005)
    ref.update_accel([0.3, -0.2, 9.7])
    weak, strong = CEkf(library=lib), CEkf(library=lib)
    weak.restore(before)
    strong.restore(before)
    assert weak.update_heading(0.6, 0.5) == OK and strong.update_heading(0.6, 0.005) == OK
    assert ref.update_heading(0.6, 0.005) == OK
    assert abs(strong.euler[2] - 0.6) < 0.1 * abs(weak.euler[2] - 0.6)
    gap = np.abs(strong.q - ref.q).max()
    print(f"\nheading sigma, {lib.precision} C vs pyref after 4 calls: max|dq| {gap:.1e}")
    assert gap <= HEADING_SIGMA_TOL[lib.precision]
    for sigma, status in ((math.nan, NONFINITE), (0.0, ERR_RANGE)):
        assert ref.update_heading(0.5, sigma) == status


@pytest.mark.parametrize("roll", [0.0, 0.5, 0.8, 1.2])
def test_imu_only_hour_with_a_growing_yaw_variance_never_locks_up(clib_float, roll):
    """Without heading the yaw variance grows without bound; the float Σ must stay acceptable to the
    health test (no ERR_NUMERIC) at any attitude, here up to a yaw sigma of ~8.5 rad (a 4-state float P
    with the variance along q in it used to lock up near 0.3 rad)."""
    n = 720_000
    acc = np.array([0.0, 9.81 * math.sin(roll), 9.81 * math.cos(roll)])
    ekf = CEkf(library=clib_float, gyro_sigma=2.0, accel_sigma=0.1)
    assert ekf.init(acc, 0.3) == OK
    q, status = ekf.run_batch(np.zeros((n, 3)), np.tile(acc, (n, 1)), np.full(n, 0.005))[:2]
    assert np.count_nonzero(status) == 0
    P = ekf.P
    assert np.sqrt(4 * ekf.Sigma[2, 2]) > 8.0  # the yaw sigma really grew
    assert np.linalg.eigvalsh(ekf.Sigma).min() > 0 and np.linalg.eigvalsh(P).min() > 0
    np.testing.assert_allclose(ekf.euler[:2], [roll, 0.0], atol=1e-4)
