"""`hoverfuse run --m4f-realtime`: improved mode as a 20 Hz, 168 MHz M4F runs it (pyref/vision/keyframe.py
M4F_REALTIME: at most 2 windows measured again, a switch's key made on the next frame), so a recording can be
replayed with what the flight controller would compute. The tracker gets the configuration in both backends;
paper mode ignores it; a short simulated aggressive run with it makes its keys on frames of their own (each a
`first_frame` that gives no heading) and differs from the default run; the summary records it."""
from __future__ import annotations

import json

import pytest

from hoverfuse.pyref.app import cli, estimators
from hoverfuse.pyref.sim import simulator
from hoverfuse.pyref.vision.keyframe import M4F_REALTIME, KeyframeSettings

# turns of up to 2.9 rad/s from the start (test_app_readout's sequence): keys switch within seconds
SIM = dict(duration=6.0, seed=3, scenario="aggressive", width=376, height=240)


@pytest.fixture(scope="module")
def seq(tmp_path_factory):
    return simulator.simulate(tmp_path_factory.mktemp("m4f") / "seq", **SIM)


def _tracker_settings(vy):
    """What the tracker itself runs with: pyref's KeyframeTracker settings, or the C's HfKeyframeSettings."""
    return vy._tracker.s if hasattr(vy, "_tracker") else vy._s


@pytest.mark.parametrize("backend", ["c", "python"])
def test_the_flag_hands_the_m4f_configuration_to_the_tracker(seq, backend):
    from hoverfuse.pyref.datasets import asl

    cam = asl.read_camera(seq / "mav0" / "cam0").camera
    library = KeyframeSettings()
    on = _tracker_settings(estimators.make_visual(cam, "improved", 0.0, backend, 0.48, m4f_realtime=True))
    off = _tracker_settings(estimators.make_visual(cam, "improved", 0.0, backend, 0.48))
    assert {k: getattr(on, k) for k in M4F_REALTIME} == M4F_REALTIME  # the C's 1 equals True
    assert {k: getattr(off, k) for k in M4F_REALTIME} == {k: getattr(library, k) for k in M4F_REALTIME}
    assert on.readout_frames == off.readout_frames == pytest.approx(0.48)  # the rest as without the flag
    assert M4F_REALTIME != {k: getattr(library, k) for k in M4F_REALTIME}  # else the test could not fail


def test_a_run_with_the_flag_keys_on_frames_of_their_own(seq, tmp_path):
    def run(name, *options):
        assert cli.main(["run", str(seq), "--out", str(tmp_path / name), "--no-progress", *options]) == 0
        return json.loads((tmp_path / name / "summary.json").read_text())

    default, m4f = run("default"), run("m4f", "--m4f-realtime")
    assert default["config"]["m4f_realtime"] is False and m4f["config"]["m4f_realtime"] is True
    # the default makes its later keys on measured frames: one first_frame; deferred keys are frames of their own
    assert default["frames"]["skipped"]["first_frame"] == 1
    extra = m4f["frames"]["skipped"]["first_frame"] - 1
    assert extra >= 3  # the later keys (measured 11)
    assert m4f["frames"]["valid_visual_yaw"] <= default["frames"]["valid_visual_yaw"] - 3  # measured 68 -> 57
    assert (tmp_path / "default" / "fused.tum").read_bytes() != (tmp_path / "m4f" / "fused.tum").read_bytes()
    paper = run("paper", "--visual-mode", "paper")
    paper_m4f = run("paper_m4f", "--visual-mode", "paper", "--m4f-realtime")
    assert (tmp_path / "paper" / "fused.tum").read_bytes() == (tmp_path / "paper_m4f" / "fused.tum").read_bytes()
    assert paper_m4f["frames"] == paper["frames"]
