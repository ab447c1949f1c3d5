"""hoverfuse simulate states its rolling shutter in cam0/sensor.yaml as a calibrated camera would: Kalibr's
line_delay, the renderer's own line time (readout / height) exactly, against the readout simulation.yaml
records; a global shutter states none. The rolling-shutter sensor.yaml is the global-shutter one with that
one line added, and every other file the field could touch (the IMU, the ground truth, the truth) is the
same bytes as without it."""
from __future__ import annotations

import yaml

from hoverfuse.pyref.app import cli
from hoverfuse.pyref.datasets import asl
from hoverfuse.pyref.sim import simulator

SMALL = dict(width=188, height=120)
CAM_YAML = "mav0/cam0/sensor.yaml"


def test_the_flight_states_the_renderers_line_delay(tmp_path):
    out = simulator.simulate(tmp_path / "rs", duration=0.3, seed=2, scenario="flight", **SMALL)
    meta = yaml.safe_load((out / "simulation.yaml").read_text())
    cam = asl.read_camera(out / "mav0" / "cam0")
    fx = simulator.ImageEffects(rolling_shutter_s=meta["images"]["rolling_shutter_ms"] * 1e-3)
    assert cam.line_delay == simulator.line_delay(fx, cam.camera) == 0.024 / 120  # the renderer's line time
    assert abs(cam.readout_s - 0.024) <= 1e-17  # 120 x 2e-4: one rounding of 24 ms (ulp 3.5e-18)


def test_a_global_shutter_states_none_and_the_field_is_one_added_line(tmp_path):
    rs = tmp_path / "rs"
    assert cli.main(["simulate", str(rs), "--duration", "0.3", "--seed", "2", "--scenario", "spin",
                     "--width", "188", "--height", "120", "--rolling-shutter-ms", "10"]) == 0
    gs = simulator.simulate(tmp_path / "gs", duration=0.3, seed=2, scenario="spin", **SMALL)
    assert asl.read_camera(gs / "mav0" / "cam0").line_delay is None
    a, b = (gs / CAM_YAML).read_text(), (rs / CAM_YAML).read_text()
    assert b.startswith(a) and b[len(a):] == f"line_delay: {0.010 / 120!r}\n"
    for f in ("mav0/imu0/data.csv", "mav0/imu0/sensor.yaml", "mav0/state_groundtruth_estimate0/data.csv",
              "truth/imu_biases.csv"):
        assert (gs / f).read_bytes() == (rs / f).read_bytes(), f
