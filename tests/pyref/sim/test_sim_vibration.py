"""The propeller vibration against independent computations: the recorded spectrum's lines at the
aliases worked out by hand, their power against A²/2, the broadband share, the per-axis RMS against the
setting, and the rotor line against √thrust."""
from __future__ import annotations

import numpy as np
import pytest

from hoverfuse.pyref.sim import simulator, trajectory, vibration
from hoverfuse.pyref.sim.vibration import Vibration

RATE = 200.0


def _constant_accel(a_z):
    return lambda t: np.column_stack([np.zeros_like(t), np.zeros_like(t), np.full_like(t, a_z)])


def _line_powers(v, freqs, half_width=0.5):
    """Mean-square power of v (N,) within ±half_width Hz of each frequency (one-sided periodogram)."""
    n = len(v)
    spec = np.abs(np.fft.rfft(v)) ** 2 / n**2
    spec[1:] *= 2.0  # one-sided: Σ spec = mean(v²) (Parseval, up to the Nyquist bin)
    f = np.fft.rfftfreq(n, 1.0 / RATE)
    masks = [np.abs(f - fl) <= half_width for fl in freqs]
    return [float(spec[m].sum()) for m in masks], float(spec[~np.any(masks, axis=0)].sum())


@pytest.mark.parametrize("hover_hz, a_z, expected", [
    (97.0, 0.0, (97.0, 6.0, 91.0)),  # 97, 194 → 200−194, 291 → 291−200
    # thrust 9.81+3: f = 90·√(12.81/9.81) = 102.84486 Hz → 200 − f; 2f = 205.68971 → 2f − 200;
    # 3f = 308.53457 → 400 − 3f
    (90.0, 3.0, (200.0 - 102.84486, 205.68971 - 200.0, 400.0 - 308.53457)),
])
def test_recorded_lines_sit_at_the_predicted_aliases(hover_hz, a_z, expected):
    """Spectrum of the recorded vibration (constant thrust, no wander) against the hand-computed aliases,
    each line's power against A_h²/2 with A_h from the harmonic shares, the rest against the broadband σ²."""
    vib = Vibration(accel_rms=2.0, gyro_rms=0.03, hover_hz=hover_hz, wander_hz=0.0)
    t = np.arange(int(200 * RATE)) / RATE  # long: the broadband in a line's bin is ≤ 1.5 % of it (1σ)
    accel, gyro = vibration.synthesize(vib, _constant_accel(a_z), t, np.random.default_rng(1))
    np.testing.assert_allclose(np.sort(vibration.alias_hz(
        vibration.rotor_hz(vib, np.array([[0, 0, a_z]]), np.zeros(1), 0.0)[0] * np.arange(1, 4), RATE)),
        np.sort(expected), atol=1e-4)
    w = np.array([1.0, 0.5, 0.25])
    for v, rms in ((accel, 2.0), (gyro, 0.03)):
        line_power = 0.8 * rms**2 * w / w.sum()  # A_h²/2: 80 % of the variance in the lines
        for j in range(3):
            got, rest = _line_powers(v[:, j], expected)
            np.testing.assert_allclose(got, line_power, rtol=0.05)
            assert rest == pytest.approx(0.2 * rms**2, rel=0.1)  # broadband: 20 % of the variance


def test_recorded_rms_matches_the_setting_on_a_hover():
    """Per-axis RMS of the vibration recorded along the hover (thrust and speed wander) against the setting,
    and the measured accel minus the run without vibration equals that vibration."""
    duration = 30.0
    traj = trajectory.make_trajectory("hover", duration, np.random.default_rng(0))
    t_ns = simulator.imu_timestamps(duration, RATE)
    vib = Vibration().scaled(1.5)
    plain = simulator.synthesize_imu(traj, t_ns, np.random.default_rng(3))
    shaken = simulator.synthesize_imu(traj, t_ns, np.random.default_rng(3), vibration=vib,
                                      vibration_rng=np.random.default_rng(4))
    np.testing.assert_allclose(np.sqrt(np.mean(shaken.vibration_accel**2, axis=0)), 1.5, rtol=0.05)
    np.testing.assert_allclose(np.sqrt(np.mean(shaken.vibration_gyro**2, axis=0)), 0.0225, rtol=0.05)
    np.testing.assert_allclose(shaken.accel - plain.accel, shaken.vibration_accel, atol=1e-12)
    np.testing.assert_allclose(shaken.gyro - plain.gyro, shaken.vibration_gyro, atol=1e-12)
    assert np.array_equal(shaken.q, plain.q) and np.array_equal(shaken.gyro_bias, plain.gyro_bias)
    assert np.abs(shaken.vibration_accel[0]).max() > 0.1  # the first sample already vibrates


def test_rotor_line_follows_square_root_of_thrust_inside_its_band():
    vib = Vibration(wander_hz=0.0)
    a = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 2.0], [3.0, 0.0, 0.0], [0.0, 0.0, -4.5], [0.0, 0.0, 9.0]])
    thrust = np.sqrt(a[:, 0] ** 2 + (a[:, 2] + 9.81) ** 2)
    expected = np.clip(88.0 * np.sqrt(thrust / 9.81), 70.0, 120.0)
    np.testing.assert_allclose(vibration.rotor_hz(vib, a, np.zeros(5), 0.0), expected, rtol=1e-12)
    assert expected[3] == 70.0 and expected[4] == 120.0  # the clip acts at both ends
