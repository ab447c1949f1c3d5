"""The condition scenarios end to end: what each run writes against the plain run of the same seed (the
ground truth byte-identical, the IMU differing by exactly the vibration of the set RMS), and the flags
that set each condition on any scenario."""
from __future__ import annotations

import numpy as np
import yaml

from hoverfuse.pyref.app import cli
from hoverfuse.pyref.datasets import asl
from hoverfuse.pyref.sim import simulator

SMALL = {"width": 188, "height": 120}
GT = "mav0/state_groundtruth_estimate0/data.csv"


def _files(root):
    return {p.relative_to(root): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_vibration_is_the_hover_plus_vibration(tmp_path):
    """vibration against hover (same seed): same ground truth, biases and frames; the IMU differs by
    the vibration, whose per-axis RMS is the default 2 m/s² and 0.03 rad/s."""
    a = simulator.simulate(tmp_path / "v", duration=4.0, seed=1, scenario="vibration", **SMALL)
    b = simulator.simulate(tmp_path / "h", duration=4.0, seed=1, scenario="hover", **SMALL)
    fa, fb = _files(a), _files(b)
    differ = {str(k) for k in fa if fa[k] != fb[k]}
    assert differ == {"mav0/imu0/data.csv", "simulation.yaml"}
    ia, ib = asl.read_sequence(a).imu, asl.read_sequence(b).imu
    np.testing.assert_allclose(np.sqrt(np.mean((ia.accel - ib.accel) ** 2, axis=0)), 2.0, rtol=0.12)
    np.testing.assert_allclose(np.sqrt(np.mean((ia.gyro - ib.gyro) ** 2, axis=0)), 0.03, rtol=0.12)
    assert yaml.safe_load((a / "simulation.yaml").read_text())["vibration"]["accel_rms"] == 2.0


def test_flight_conditions_leave_the_ground_truth_alone(tmp_path):
    """flight with its conditions against flight with all of them off: byte-identical ground truth and
    true biases; the frames and the IMU differ."""
    on = simulator.simulate(tmp_path / "on", duration=1.5, seed=2, scenario="flight", **SMALL)
    off = simulator.simulate(tmp_path / "off", duration=1.5, seed=2, scenario="flight", vibration=0.0,
                             exposure_ms=0.0, rolling_shutter_ms=0.0, **SMALL)
    fa, fb = _files(on), _files(off)
    same = {str(k) for k in fa if fa[k] == fb[k]}
    assert {GT, "truth/imu_biases.csv"} <= same and "mav0/imu0/data.csv" not in same
    assert not any(str(k).endswith(".png") for k in same)
    meta = yaml.safe_load((on / "simulation.yaml").read_text())
    assert meta["exposure_ms"] == 8.0 and meta["images"]["rolling_shutter_ms"] == 24.0
    assert meta["images"]["max_subframes"] == 9 and meta["climbs"][0]["height_change"] == 2.4


def test_flags_set_each_condition_on_any_scenario(tmp_path):
    out = tmp_path / "seq"
    assert cli.main(["simulate", str(out), "--duration", "1", "--scenario", "spin", "--width", "188",
                     "--height", "120", "--vibration", "1.0", "--rolling-shutter-ms", "10",
                     "--exposure-ms", "4"]) == 0
    meta = yaml.safe_load((out / "simulation.yaml").read_text())
    assert meta["vibration"]["accel_rms"] == 1.0 and meta["vibration"]["gyro_rms"] == 0.015
    assert meta["images"]["rolling_shutter_ms"] == 10.0 and meta["exposure_ms"] == 4.0
    plain = simulator.simulate(tmp_path / "plain", duration=1.0, scenario="spin", **SMALL)
    assert "rolling_shutter_ms" not in yaml.safe_load((plain / "simulation.yaml").read_text())["images"]
    assert (out / GT).read_bytes() == (plain / GT).read_bytes()
