"""hoverfuse simulate --cam-time-offset S against the same simulation without it: the same frames byte for
byte, stamped exactly S earlier (t_cam = t_imu - S), every other file of mav0/ identical (cam0/sensor.yaml
included: the run must not be told the offset), and the truth S in truth/ and simulation.yaml only."""
from __future__ import annotations

import numpy as np
import pytest
import yaml

from hoverfuse.pyref.app import cli
from hoverfuse.pyref.datasets import asl
from hoverfuse.pyref.sim import simulator, truth

OFFSET_S = 0.0123


def _files(root):
    return {p.relative_to(root): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def pair(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("offset")
    kw = dict(duration=0.5, seed=4, scenario="fast-yaw", width=188, height=120)
    plain = simulator.simulate(tmp / "plain", **kw)
    assert cli.main(["simulate", str(tmp / "shifted"), "--duration", "0.5", "--seed", "4", "--scenario", "fast-yaw",
                     "--width", "188", "--height", "120", "--cam-time-offset", str(OFFSET_S)]) == 0
    return plain, tmp / "shifted"


def test_frames_are_the_same_images_stamped_the_offset_earlier(pair):
    plain, shifted = pair
    a, b = asl.read_camera(plain / "mav0" / "cam0"), asl.read_camera(shifted / "mav0" / "cam0")
    assert len(a.t_ns) == len(b.t_ns) == 10
    assert np.array_equal(b.t_ns, a.t_ns - 12_300_000)  # 12.3 ms in whole ns
    for fa, fb, t in zip(a.files, b.files, b.t_ns.tolist()):
        assert fb.name == f"{t}.png"  # named by the stamp, as every simulated frame
        assert fa.read_bytes() == fb.read_bytes()


def test_everything_else_in_mav0_is_identical_and_states_no_offset(pair):
    plain, shifted = pair
    fa, fb = _files(plain / "mav0"), _files(shifted / "mav0")
    rest = [k for k in fa if k.parts[0] != "cam0" or k.name == "sensor.yaml"]  # all but the stamps and frames
    assert len(rest) == 5  # imu0 csv+yaml, ground truth csv+yaml, cam0/sensor.yaml
    for k in rest:
        assert fa[k] == fb[k], k
    assert b"timeshift" not in fb[asl.Path("cam0/sensor.yaml")]
    assert asl.read_camera(shifted / "mav0" / "cam0").timeshift_cam_imu is None


def test_the_truth_is_recorded_beside_mav0(pair):
    plain, shifted = pair
    assert truth.read_time_offset(shifted) == OFFSET_S
    assert yaml.safe_load((shifted / "simulation.yaml").read_text())["cam_time_offset_s"] == pytest.approx(OFFSET_S, abs=1e-15)
    assert truth.read_time_offset(plain) is None  # 0: the files of a run without the option
    assert "cam_time_offset_s" not in yaml.safe_load((plain / "simulation.yaml").read_text())


def test_a_non_finite_offset_is_refused(tmp_path):
    with pytest.raises(ValueError, match="finite"):
        simulator.simulate(tmp_path / "x", duration=0.1, cam_time_offset=float("nan"))
