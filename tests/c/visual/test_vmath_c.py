"""The visual module's own float exp, log and round (firmware_c/visual/hf_vmath.c) against numpy in double."""
import ctypes

import numpy as np
import pytest

from hoverfuse.firmware_c.visual_binding import library


@pytest.fixture(scope="module")
def vm():
    lib = library().lib
    for name in ("hf_vmath_expf", "hf_vmath_logf", "hf_vmath_rintf"):
        getattr(lib, name).restype, getattr(lib, name).argtypes = ctypes.c_float, [ctypes.c_float]
    return lib


def ulps(got, ref):
    """Error in units of the float32 spacing at the reference value."""
    ref32 = np.float32(ref)
    return abs(float(got) - float(ref)) / float(np.spacing(np.abs(ref32)))


def test_log_within_2_ulp(vm):
    rng = np.random.default_rng(0)
    xs = np.concatenate([10.0 ** rng.uniform(-40, 38, 20000), rng.uniform(0.5, 2.0, 20000),
                         [1.0, 2.0, 0.5, np.float32(1e-12), 1.17549435e-38, 1e-45]]).astype(np.float32)
    worst = max(ulps(vm.hf_vmath_logf(float(x)), np.log(np.float64(x))) for x in xs)
    assert worst <= 2.0, worst
    assert vm.hf_vmath_logf(1.0) == 0.0 and np.isneginf(vm.hf_vmath_logf(0.0)) and np.isnan(vm.hf_vmath_logf(-1.0))
    assert np.isinf(vm.hf_vmath_logf(float("inf"))) and np.isnan(vm.hf_vmath_logf(float("nan")))


def test_exp_within_2_ulp(vm):
    rng = np.random.default_rng(1)
    xs = np.concatenate([rng.uniform(-87, 88, 20000), rng.uniform(-1, 1, 20000), [0.0, -86.9, 87.9]])
    xs = xs.astype(np.float32)
    worst = max(ulps(vm.hf_vmath_expf(float(x)), np.exp(np.float64(x))) for x in xs)
    assert worst <= 2.0, worst
    assert vm.hf_vmath_expf(0.0) == 1.0 and vm.hf_vmath_expf(-100.0) == 0.0 and np.isinf(vm.hf_vmath_expf(100.0))


def test_round_half_to_even_as_numpy(vm):
    xs = np.array([0.5, 1.5, 2.5, -0.5, -1.5, -2.5, 0.49999997, 3.2, -3.7, 1e6 + 0.5, 4194303.5], np.float32)
    assert [vm.hf_vmath_rintf(float(x)) for x in xs] == np.rint(xs).tolist()
