"""`hoverfuse run --visual-backend c|python` and estimators.make_visual: the C visual yaw by default, recorded
in summary.json, giving pyref's visual yaw within the cross-check's bounds."""
import json

import numpy as np
import pytest

from hoverfuse.firmware_c.visual_binding import CVisualYaw
from hoverfuse.pyref.app.cli import main as cli
from hoverfuse.pyref.app.fusion import RunConfig
from hoverfuse.pyref.app.estimators import backend_used, make_visual
from hoverfuse.pyref.sim.simulator import simulate
from hoverfuse.pyref.vision.visual_yaw import VisualYaw


@pytest.fixture(scope="module")
def seq(tmp_path_factory):
    return simulate(tmp_path_factory.mktemp("vb") / "hover", duration=4.0, seed=12)


def test_c_is_the_default_and_agrees_with_python(seq, tmp_path):
    runs = {}
    for name, extra in (("default", []), ("python", ["--visual-backend", "python"])):
        out = tmp_path / name
        assert cli(["run", str(seq), "--out", str(out), "--no-progress", *extra]) == 0
        runs[name] = (json.loads((out / "summary.json").read_text()),
                      np.loadtxt(out / "visual_yaw.csv", delimiter=",", skiprows=1))
    assert runs["default"][0]["visual_backend"] == "c" and runs["default"][0]["config"]["visual_backend"] == "c"
    assert runs["python"][0]["visual_backend"] == "python"
    c, py = runs["default"][1], runs["python"][1]
    # all but two: improved mode's first keyframe waits a frame for the filter's tilt (fusion.LEVEL_TILT_SIGMA)
    assert np.array_equal(c[:, 2], py[:, 2]) and c[:, 2].sum() == len(c) - 2
    ok = c[:, 2] == 1
    assert np.abs(c[ok, 1] - py[ok, 1]).max() < 1e-3


def test_make_visual_builds_the_backend_each_mode_runs_on():
    from hoverfuse.pyref.sim.simulator import camera_model
    cam = camera_model()
    assert isinstance(make_visual(cam, "paper", backend="c"), CVisualYaw)
    assert isinstance(make_visual(cam, "paper", backend="python"), VisualYaw)
    assert isinstance(make_visual(cam, "improved", backend="c"), CVisualYaw)  # hf_keyframe.c
    assert backend_used("c", "improved") == "c" and backend_used("c", "plane") == "python"
    with pytest.raises(ValueError):
        RunConfig(visual_backend="rust").validate()
