"""`make example-run` on a fresh copy of firmware_c (no build/): it builds hf_example and runs it on the
checked-in examples/hover.csv. That CSV is compared with the steps its header names, repeated here
(simulate, run, demo.example_input), and the example's estimates with that sequence's ground truth."""
import subprocess

import numpy as np
import pytest

from hoverfuse.firmware_c.binding import HERE as FIRMWARE
from hoverfuse.pyref.app.demo import example_input
from hoverfuse.pyref.app.fusion import RunConfig, run
from hoverfuse.pyref.datasets import asl
from hoverfuse.pyref.evaluation import metrics as mt
from hoverfuse.pyref.sim.simulator import simulate

CHECKED_IN = FIRMWARE / "examples" / "hover.csv"


def rows(text: str) -> np.ndarray:
    """The numbers of the non-comment lines; an empty cell (no yaw) as NaN."""
    return np.array([[float(c) if c else np.nan for c in line.split(",")]
                     for line in text.splitlines() if line and not line.startswith("#")])


@pytest.fixture(scope="module")
def hover(tmp_path_factory):
    """The steps hover.csv's header names: the 2 s hover, its paper-model run, the example's input."""
    folder = tmp_path_factory.mktemp("hover")
    seq = simulate(folder / "seq", duration=2.0, seed=0)
    run(seq, folder / "run", RunConfig(model="paper", visual_mode="paper", progress=False))
    example_input(seq, folder / "run", folder / "hover.csv")
    return seq, folder / "hover.csv"


def test_the_checked_in_csv_is_what_its_header_says(hover):
    """The IMU columns to the printed digits (%.9g); the visual yaw on the same samples, to 1e-6 rad (the
    frames are rendered by OpenCV, whose last bits may move between versions)."""
    _, made = hover
    ours, again = rows(CHECKED_IN.read_text()), rows(made.read_text())
    assert ours.shape == again.shape == (400, 8)
    np.testing.assert_array_equal(ours[:, 0], again[:, 0])
    np.testing.assert_allclose(ours[:, 1:7], again[:, 1:7], rtol=1e-8, atol=1e-12)
    np.testing.assert_array_equal(np.isnan(ours[:, 7]), np.isnan(again[:, 7]))
    assert np.count_nonzero(~np.isnan(ours[:, 7])) == 39  # every frame but the first
    np.testing.assert_allclose(ours[:, 7], again[:, 7], atol=1e-6, equal_nan=True)


def test_make_example_run_works_on_a_fresh_copy(hover, fresh_firmware):
    seq, work = hover[0], fresh_firmware
    r = subprocess.run(["make", "-C", str(work), "example-run"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    out = r.stdout.splitlines()
    start = out.index("#timestamp [ns],q0,q1,q2,q3,roll [rad],pitch [rad],yaw [rad],status")
    est = rows("\n".join(line for line in out[start + 1:] if not line.startswith("make")))  # make: Leaving ...
    s = asl.read_sequence(seq)
    np.testing.assert_array_equal(est[:, 0], s.imu.t_ns)  # one estimate per sample
    assert est[:, 8].max() == 0  # every filter call succeeded
    q_gt, _ = mt.interpolate_groundtruth(s.groundtruth.t_ns, s.groundtruth.q, s.imu.t_ns)
    err = np.unwrap(est[:, 5:8], axis=0) - np.unwrap(mt.euler_from_quat(q_gt), axis=0)
    err[:, 2] -= err[0, 2]  # the yaw starts at 0, the truth's somewhere else: its change is compared
    worst = np.abs(err).max(axis=0)  # roll, pitch, yaw change; measured 0.005, 0.009, 0.002 rad
    assert np.all(worst < 0.02), worst
