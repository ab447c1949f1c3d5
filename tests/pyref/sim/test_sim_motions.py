"""The real-flight motions against independent computations: heights, turn rates (finite differences of
the yaw), inclinations (from the rotation matrices), the analytic derivatives of the climbs against
finite differences, and a start while moving."""
from __future__ import annotations

import numpy as np
import pytest

from hoverfuse.pyref.reference import quaternion as quat
from hoverfuse.pyref.sim import simulator, trajectory

T = np.arange(0.0, 60.0, 0.005)


def _traj(scenario, duration=60.0, seed=0):
    return trajectory.make_trajectory(scenario, duration, np.random.default_rng(seed))


@pytest.mark.parametrize("scenario, z_range, max_rate, tilt_deg", [
    ("flight", (0.6, 3.0), (1.15, 1.25), 11.0),
    ("aggressive", (0.5, 4.0), (1.95, 2.05), 15.0),
])
@pytest.mark.parametrize("seed", [0, 2])  # tuning seeds only (docs/simulator.md)
def test_heights_turns_and_tilts(scenario, z_range, max_rate, tilt_deg, seed):
    traj = _traj(scenario, seed=seed)
    z = traj.position(T)[:, 2]
    assert abs(z.min() - z_range[0]) < 0.06 and abs(z.max() - z_range[1]) < 0.06
    yaw_rate = np.diff(traj.yaw(T)) / np.diff(T)
    assert max_rate[0] < np.abs(yaw_rate).max() < max_rate[1]
    R = quat.to_rotation_matrix(traj.quaternion(T))
    tilt = np.degrees(np.arccos(np.clip(R[:, 2, 2], -1.0, 1.0)))  # angle of body z from world z
    assert tilt.max() == pytest.approx(tilt_deg, abs=0.01)
    if scenario == "aggressive":
        assert np.sum(np.abs(yaw_rate) >= 1.5) * 0.005 > 5.0  # over 5 s of turns at ≥ 1.5 rad/s


@pytest.mark.parametrize("scenario", ["flight", "aggressive"])
def test_climbs_have_analytic_derivatives(scenario):
    traj, h = _traj(scenario), 1e-4
    pos, vel = traj.position(T), traj.velocity(T)
    fd_v = (traj.position(T + h) - traj.position(T - h)) / (2 * h)
    fd_a = (traj.position(T + h) - 2 * pos + traj.position(T - h)) / h**2
    assert np.abs(vel - fd_v).max() < 1e-6 and np.abs(traj.acceleration(T) - fd_a).max() < 1e-4
    assert np.ptp(vel[:, 2]) > 0.4  # the climbs move: peak climb rate 1.875 · Δz / length


def test_aggressive_starts_while_moving():
    traj = _traj("aggressive", duration=6.0)
    t_ns = simulator.imu_timestamps(6.0, 200.0)
    sim = simulator.synthesize_imu(traj, t_ns, np.random.default_rng(1))
    assert abs(sim.omega[0, 2]) > 0.8 and sim.velocity[0, 2] > 0.2  # turning and climbing at sample 0
    assert 0.5 < sim.position[0, 2] < 0.8


def test_the_climb_is_a_quintic_step():
    c = trajectory.Climb(2.0, 6.0, 3.0)
    u = np.array([0.0, 0.25, 0.5, 0.75, 1.0])
    t = 2.0 + 4.0 * u
    np.testing.assert_allclose(c.value(t), 3.0 * (10 * u**3 - 15 * u**4 + 6 * u**5), atol=1e-15)
    assert c.rate(4.0) == pytest.approx(1.875 * 3.0 / 4.0) and c.value(10.0) == 3.0 and c.rate(-1.0) == 0.0


def test_the_vibration_scenario_flies_the_hover():
    t = np.arange(0.0, 20.0, 0.01)
    a, b = _traj("vibration", 20.0), _traj("hover", 20.0)
    assert np.array_equal(a.position(t), b.position(t)) and np.array_equal(a.quaternion(t), b.quaternion(t))
