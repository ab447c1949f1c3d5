"""Improved mode under a rolling shutter: KeyframeSettings.readout_frames moves each window's point to the
frame's middle-row time along the measured image motion (keyframe.py _unroll; docs/visual_yaw.md, "Rolling
shutter"). Compared with the simulator's ground truth at that time, on the flight scenario's first seconds
(24 ms readout, climbing and translating, keys switching every few frames)."""
import math
from dataclasses import replace

import numpy as np
import pytest

from hoverfuse.pyref.datasets import asl
from hoverfuse.pyref.evaluation import metrics as mt
from hoverfuse.pyref.sim.simulator import simulate
from hoverfuse.pyref.vision.keyframe import KeyframeSettings
from hoverfuse.pyref.vision.visual_yaw import VisualYaw, VisualYawSettings

READOUT_S = 0.024  # the flight scenario's readout, first row to last


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    seq = simulate(tmp_path_factory.mktemp("rs") / "flight", duration=6.0, seed=3, scenario="flight",
                   rolling_shutter_ms=READOUT_S * 1e3)
    s = asl.read_sequence(seq)
    q, _ = mt.interpolate_groundtruth(s.groundtruth.t_ns, s.groundtruth.q, s.cam.t_ns + int(READOUT_S / 2 * 1e9))
    return s, q, [asl.load_frame(s.cam, i) for i in range(len(s.cam.files))]


def yaw_errors(flight, readout_frames):
    """(|error| per valid frame against the truth at the middle row's time, key switches)."""
    s, q, frames = flight
    yaw = np.arctan2(2 * (q[:, 0] * q[:, 3] + q[:, 1] * q[:, 2]), q[:, 0] ** 2 + q[:, 1] ** 2 - q[:, 2] ** 2 - q[:, 3] ** 2)
    settings = VisualYawSettings(mode="improved")
    settings.keyframe = replace(settings.keyframe, readout_frames=readout_frames)
    vy = VisualYaw(s.cam.camera, settings, initial_yaw=float(yaw[0]))
    errors, switches = [], 0
    for i, f in enumerate(frames):
        m = vy.process(f, attitude=q[i])
        switches += m.keyframe_switched
        if m.valid:
            errors.append(abs(math.remainder(m.yaw - yaw[i], 2 * math.pi)))
    return np.array(errors), switches


def test_undoing_the_readout_removes_most_of_the_chain_error(flight):
    """Each key switch hands the chain the skew between the key's rows and the frame's: uncompensated the
    yaw reaches 0.019 rad in 6 s; compensated 0.0041 (measured), the level of a global shutter's flight."""
    interval = 0.05  # 20 Hz
    on, switches = yaw_errors(flight, READOUT_S / interval)
    off, _ = yaw_errors(flight, 0.0)
    assert switches >= 5 and len(on) == len(off) >= 100
    assert on.max() <= 0.008  # 2x the measured 0.0041
    assert off.max() >= 2.5 * on.max()  # measured 4.6x


@pytest.mark.parametrize("bad", [-0.1, 1.5, math.nan])
def test_a_readout_outside_a_frame_interval_is_refused(bad):
    with pytest.raises(ValueError, match="readout_frames"):
        KeyframeSettings(readout_frames=bad)
