"""The simulator's truth/ folder: the true biases per IMU sample, equal to what was added to the samples."""
import numpy as np
import pytest

from hoverfuse.pyref.datasets import asl
from hoverfuse.pyref.sim import simulator, truth


def test_truth_biases_are_the_simulated_ones(tmp_path):
    out = simulator.simulate(tmp_path / "s", duration=2.0, seed=3)
    seq = asl.read_sequence(out)
    b = truth.read_biases(out)
    assert np.array_equal(b.t_ns, seq.imu.t_ns)
    # the same biases as the ground truth's b_w / b_a columns, to the CSV's round trip
    assert np.allclose(b.gyro, seq.groundtruth.gyro_bias, rtol=0, atol=1e-12)
    assert np.allclose(b.accel, seq.groundtruth.accel_bias, rtol=0, atol=1e-12)
    # and they walk: not a constant written 400 times
    assert np.ptp(b.gyro, axis=0).min() > 0 and np.ptp(b.accel, axis=0).min() > 0
    assert (out / "truth" / "imu_biases.csv").read_text().splitlines()[0] == truth.HEADER


def test_real_data_has_no_truth_and_bad_files_name_the_line(tmp_path):
    assert truth.read_biases(tmp_path) is None
    truth.write_biases(tmp_path, [1, 2], np.zeros((2, 3)), np.ones((2, 3)))
    b = truth.read_biases(tmp_path)
    assert np.array_equal(b.t_ns, [1, 2]) and np.all(b.accel == 1)
    path = tmp_path / "truth" / "imu_biases.csv"
    path.write_text(path.read_text() + "3,0,0\n")
    with pytest.raises(ValueError, match="line 4: expected 7 columns"):
        truth.read_biases(tmp_path)
