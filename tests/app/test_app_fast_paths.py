"""The fast paths of `hoverfuse run` change nothing: the C steppers (paper and bias-aware filters) against
the filter's own method calls (the per-call loop the pipeline used before), threaded decoding against one
thread."""
import filecmp

import pytest

from hoverfuse.pyref.app import c_steppers, track
from hoverfuse.pyref.app.fusion import RunConfig, run
from hoverfuse.pyref.sim.simulator import simulate
from support.sequences import corrupt

OUTPUTS = ("fused.tum", "imu_only.tum", "estimates.csv", "estimates_imu_only.csv", "visual_yaw.csv")
# gates that fire on this flight, so skipped and gated updates are compared too (the bias filters have no
# accelerometer-norm gate, and their pre-filtered accelerometer needs tighter χ² gates to be refused)
GATES = {"paper": dict(accel_norm_gate=0.007, accel_innovation_gate=0.8, heading_innovation_gate=0.2),
         "bias": dict(accel_innovation_gate=0.05, heading_innovation_gate=0.02),
         "bias-accel": dict(accel_innovation_gate=0.005, heading_innovation_gate=0.02)}
# each model in both builds; paper visual mode: heading updates with the settings' σ (visual_walk 0: not the
# bias models' random-walk σ, which goes through update_heading_sigma as improved mode does), improved: with
# each frame's own σ (update_heading_sigma) and the attitude read back for levelling
CASES = [(model, precision, mode, gates) for model in ("paper", "bias", "bias-accel")
         for precision, mode, gates in (("float", "paper", True), ("double", "improved", False))]


@pytest.fixture(scope="module")
def bad_seq(tmp_path_factory):
    """A short hover with a missing and a black frame, NaN IMU rows and a 0.3 s IMU gap."""
    root = tmp_path_factory.mktemp("speed")
    seq = simulate(root / "hover", duration=6.0, seed=21)
    corrupt(seq, root / "bad")
    return root / "bad"


def same_outputs(a, b):
    return [name for name in OUTPUTS if not filecmp.cmp(a / name, b / name, shallow=False)]


@pytest.mark.parametrize("model,precision,mode,gates", CASES)
def test_c_stepper_is_identical_to_the_per_call_loop(bad_seq, tmp_path, monkeypatch, model, precision, mode, gates):
    # the fast paths of the C bindings (CStepper for CEkf, CBiasStepper for BiasFilter on CBias) against
    # the filter's own method calls, the reference path
    config = RunConfig(model=model, precision=precision, visual_mode=mode, progress=False, visual_walk=0.0,
                       filter_overrides=GATES[model] if gates else {})
    made, make = [], track.make_stepper
    monkeypatch.setattr(track, "make_stepper", lambda *args: made.append(make(*args)) or made[-1])
    fast = run(bad_seq, tmp_path / "fast", config)
    expected = c_steppers.CStepper if model == "paper" else c_steppers.CBiasStepper
    assert [type(s) for s in made] == [expected, expected]  # both tracks took the fast path
    monkeypatch.setattr(track, "make_stepper", track.CallStepper)  # every call by the filter's methods
    slow = run(bad_seq, tmp_path / "calls", config)
    assert same_outputs(tmp_path / "fast", tmp_path / "calls") == []
    assert fast["rejected_calls"] == slow["rejected_calls"]
    assert fast["heading_updates"] == slow["heading_updates"]
    if gates:  # the comparison covered gated and skipped updates, not only clean ones
        accel = {"SKIPPED_DYNAMIC", "REJECTED_GATE"} if model == "paper" else {"REJECTED_GATE"}
        assert fast["rejected_calls"]["fused"]["accel"].keys() >= accel
        assert "REJECTED_GATE" in fast["rejected_calls"]["fused"]["heading"]
    assert fast["rejected_calls"]["fused"]["predict"] == {"ERR_NONFINITE": 3}
    assert fast["imu_gaps_bridged"] == 1


def test_threaded_decoding_changes_nothing(bad_seq, tmp_path):
    one = run(bad_seq, tmp_path / "one", RunConfig(decode_threads=1, progress=False))
    four = run(bad_seq, tmp_path / "four", RunConfig(decode_threads=4, progress=False))
    assert same_outputs(tmp_path / "one", tmp_path / "four") == []
    assert one["frames"] == four["frames"]
