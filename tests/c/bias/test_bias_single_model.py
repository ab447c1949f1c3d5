"""A build with one bias model compiled out (-DHF_BIAS_WITH_ACCEL_BIAS=0 or -DHF_BIAS_WITH_GYRO_BIAS=0, for a
flight controller's text budget) runs its model bit for bit as the full build, takes it as the default
(hf_bias_setup(f, NULL)), and refuses the other with HF_ERR_ARG."""
import ctypes

import numpy as np
import pytest

from hoverfuse.firmware_c.bias_binding import MODELS, CBias, CBiasLibrary

ONLY = {"g": "-DHF_BIAS_WITH_ACCEL_BIAS=0", "ga": "-DHF_BIAS_WITH_GYRO_BIAS=0"}


def _run(c: CBias, seed: int) -> np.ndarray:
    """Raw state words after a short tilted, turning sequence with a still phase and headings."""
    rng = np.random.default_rng(seed)
    n = 1200
    gyro = np.array([0.003, -0.002, 0.004]) + rng.normal(0, 2e-3, (n, 3))
    gyro[600:] += [0.05, -0.03, 0.3]
    acc = np.array([0.3, -0.2, 9.8]) + rng.normal(0, 0.05, (n, 3))
    yaw = np.where(np.arange(n) % 10 == 0, rng.normal(0, 0.01, n), np.nan)
    assert c.init(acc[0], 0.0) == 0
    _, status, _ = c.run_batch(gyro, acc, np.full(n, 0.005), yaw)
    assert set(status) <= {0, 3, 4, 5, 6}
    return np.frombuffer(c.raw(), dtype=np.uint8).copy()


@pytest.mark.parametrize("model", ["g", "ga"])
def test_a_single_model_build_runs_its_model_as_the_full_build(model):
    full, single = CBiasLibrary("float"), CBiasLibrary("float", extra_cflags=(ONLY[model],))
    assert single.default_settings.model == MODELS[model]
    f = single.Bias()
    assert single.lib.hf_bias_setup(ctypes.byref(f), None) == 0  # NULL: the build's own model
    other = single.Settings()
    ctypes.pointer(other)[0] = single.default_settings
    other.model = MODELS["ga" if model == "g" else "g"]
    assert single.lib.hf_bias_setup(ctypes.byref(f), ctypes.byref(other)) == 1  # HF_ERR_ARG
    accel_bias = model == "ga"
    a = _run(CBias(library=full, accel_bias=accel_bias), seed=5)
    b = _run(CBias(library=single, accel_bias=accel_bias), seed=5)
    assert np.array_equal(a, b)
