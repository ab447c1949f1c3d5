"""firmware_c/visual/hf_level.c (float) against pyref/vision/levelling.py (double): the tilt from a quaternion and from an
up vector, levelling and its inverse, the closed-form similarity and the robust fit."""
import ctypes
import math

import numpy as np
import pytest

from hoverfuse.firmware_c.visual_binding import library
from hoverfuse.pyref.reference import quaternion as quat
from hoverfuse.pyref.vision.levelling import (Similarity, fit_similarity, level, robust_fit, tilt_from_up,
                                               tilt_matrix, unlevel)
from support.rotations import rx, ry, rz

F = ctypes.POINTER(ctypes.c_float)


class Sim(ctypes.Structure):
    _fields_ = [("s", ctypes.c_float), ("beta", ctypes.c_float), ("t", ctypes.c_float * 2)]


class Fit(ctypes.Structure):
    _fields_ = [("sim", Sim), ("inliers", ctypes.c_uint8 * 16), ("n_inliers", ctypes.c_int), ("rms", ctypes.c_float),
                ("sigma_beta", ctypes.c_float)]


@pytest.fixture(scope="module")
def lib():
    lib = library().lib
    sig = {
        "hf_level_rotation": (ctypes.c_int, [F, F]),
        "hf_level_tilt_matrix": (None, [F, F, F]),
        "hf_level_tilt_from_up": (ctypes.c_int, [F, F]),
        "hf_level_mul": (None, [F, F, F]),
        "hf_level_point": (ctypes.c_int, [F, ctypes.c_float, ctypes.c_float, F]),
        "hf_level_unlevel_point": (ctypes.c_int, [F, F, F]),
        "hf_level_fit_similarity": (None, [F, F, ctypes.c_int, ctypes.c_void_p, ctypes.POINTER(Sim)]),
        "hf_level_robust_fit": (ctypes.c_int, [F, F, ctypes.c_int, ctypes.c_float, ctypes.c_int, ctypes.c_float,
                                               ctypes.POINTER(Fit)]),
    }
    for name, (res, args) in sig.items():
        getattr(lib, name).restype, getattr(lib, name).argtypes = res, args
    return lib


def f32(a):
    return np.ascontiguousarray(a, dtype=np.float32)


def ptr(a):
    return a.ctypes.data_as(F)


def c_tilt_of_quaternion(lib, q):
    R, T, psi = np.zeros(9, np.float32), np.zeros(9, np.float32), np.zeros(1, np.float32)
    qa = f32(q)
    assert lib.hf_level_rotation(ptr(qa), ptr(R)) == 0
    lib.hf_level_tilt_matrix(ptr(R), ptr(T), ptr(psi))
    return R.reshape(3, 3), T.reshape(3, 3), float(psi[0])


def test_tilt_from_the_attitude_quaternion_matches_pyref(lib):
    rng = np.random.default_rng(1)
    for _ in range(50):
        q = rng.normal(size=4) * rng.uniform(0.5, 2.0)  # any scale: both normalize first
        R = quat.to_rotation_matrix(q)
        Rc, Tc, psi = c_tilt_of_quaternion(lib, q)
        assert np.abs(Rc - R).max() < 1e-6
        assert np.abs(Tc - tilt_matrix(R)).max() < 2e-7 / math.hypot(R[0, 0], R[1, 0]) + 2e-6
        # float R to ~1e-7, so the heading to ~1e-7 / |(R00, R10)| (ill-defined near +-90 deg pitch)
        assert abs(psi - math.atan2(R[1, 0], R[0, 0])) < 2e-7 / math.hypot(R[0, 0], R[1, 0]) + 1e-6
    # T removes the heading: a body with yaw 0.7, roll 0.1, pitch -0.2 has T = Ry(pitch) Rx(roll)
    _, T, psi = c_tilt_of_quaternion(lib, quat.from_rotation_matrix(rz(0.7) @ ry(-0.2) @ rx(0.1)))
    assert np.abs(T - ry(-0.2) @ rx(0.1)).max() < 1e-6 and abs(psi - 0.7) < 1e-6
    bad = np.zeros(9, np.float32)
    for q in ([0.0, 0.0, 0.0, 0.0], [math.nan, 1.0, 0.0, 0.0], [math.inf, 0.0, 0.0, 0.0]):
        assert lib.hf_level_rotation(ptr(f32(q)), ptr(bad)) == -1 and not bad.any()


def test_tilt_from_up_matches_pyref(lib):
    rng = np.random.default_rng(2)
    ups = [rng.normal(size=3) + [0.0, 0.0, 2.0] for _ in range(30)] + [[0.0, 0.0, 1.0], [0.0, 0.0, 3.0]]
    for up in ups:
        T = np.zeros(9, np.float32)
        assert lib.hf_level_tilt_from_up(ptr(f32(up)), ptr(T)) == 0
        assert np.abs(T.reshape(3, 3) - tilt_from_up(up)).max() < 2e-6, up
    T = np.full(9, 7.0, np.float32)
    assert lib.hf_level_tilt_from_up(ptr(f32([0.0, 0.0, 0.0])), ptr(T)) == -1 and (T == 7.0).all()


def test_level_and_unlevel_match_pyref_and_invert_each_other(lib):
    rng = np.random.default_rng(3)
    R_BS = np.diag([1.0, -1.0, -1.0]) @ rx(0.05)
    T = ry(0.1) @ rx(-0.15)
    M = f32(T @ R_BS)
    xn = np.vstack([rng.uniform(-0.8, 0.8, (40, 2)), [[0.0, 12.0], [30.0, 0.0]]])  # the last two: above the horizon
    want = level(xn, R_BS, T)
    got, back = np.zeros((len(xn), 2), np.float32), np.zeros((len(xn), 2), np.float32)
    for i, (x, y) in enumerate(xn):
        ok = lib.hf_level_point(ptr(M), float(x), float(y), ptr(got[i:i + 1]))
        assert ok == int(np.isfinite(want[i]).all())
        if ok:
            assert lib.hf_level_unlevel_point(ptr(M), ptr(got[i:i + 1]), ptr(back[i:i + 1])) == 1
    fin = np.isfinite(want).all(axis=1)
    assert fin.sum() >= 40 and not fin.all() and np.isnan(got[~fin]).all()
    assert np.abs(got[fin] - want[fin]).max() < 1e-5
    assert np.abs(back[fin] - unlevel(want[fin], R_BS, T)).max() < 1e-5
    assert np.abs(back[fin] - xn[fin]).max() < 1e-5


def similar_points(rng, n, s, beta, t, noise, outliers=()):
    a = rng.uniform(-0.6, 0.6, (n, 2))
    b = Similarity(s, beta, np.asarray(t)).apply(a) + rng.normal(0.0, noise, (n, 2))
    for i in outliers:
        b[i] += rng.uniform(0.02, 0.05, 2) * rng.choice([-1, 1], 2)
    return a, b


def test_closed_form_similarity_matches_pyref(lib):
    rng = np.random.default_rng(4)
    for _ in range(20):
        a, b = similar_points(rng, 9, rng.uniform(0.9, 1.1), rng.uniform(-3, 3), rng.normal(0, 0.1, 2), 1e-3)
        want = fit_similarity(a, b)
        out = Sim()
        lib.hf_level_fit_similarity(ptr(f32(a)), ptr(f32(b)), len(a), None, ctypes.byref(out))
        assert abs(out.s - want.s) < 1e-5 and abs(out.beta - want.beta) < 1e-5
        assert np.abs(np.array(out.t[:]) - want.t).max() < 1e-5


def test_robust_fit_matches_pyref(lib):
    rng = np.random.default_rng(5)
    thr, floor = 1.0 / 458.0, 0.03 / 458.0
    for trial in range(40):
        n = int(rng.integers(3, 13))
        out_idx = rng.choice(n, size=int(rng.integers(0, max(1, n // 3))), replace=False)
        a, b = similar_points(rng, n, rng.uniform(0.95, 1.05), rng.uniform(-1, 1), rng.normal(0, 0.05, 2),
                              rng.uniform(1e-5, 6e-4), out_idx)
        a, b = f32(a).astype(float), f32(b).astype(float)  # the same inputs: only the arithmetic differs
        want = robust_fit(a, b, thr, 3, floor)
        fit = Fit()
        k = lib.hf_level_robust_fit(ptr(f32(a)), ptr(f32(b)), n, thr, 3, floor, ctypes.byref(fit))
        if want is None:
            assert k == 0, trial
            continue
        assert k == int(want.inliers.sum()) == fit.n_inliers, trial
        assert np.array_equal(np.array(fit.inliers[:n], bool), want.inliers), trial
        assert abs(fit.sim.beta - want.sim.beta) < 1e-5 and abs(fit.sim.s - want.sim.s) < 1e-5
        # residuals of ~1e-5 between float coordinates of ~0.6 carry ~3e-8 of rounding
        assert fit.rms == pytest.approx(want.rms, rel=1e-3, abs=3e-8)
        assert fit.sigma_beta == pytest.approx(want.sigma_beta, rel=1e-3, abs=1e-7)
    assert lib.hf_level_robust_fit(ptr(f32(np.zeros((2, 2)))), ptr(f32(np.zeros((2, 2)))), 2, thr, 3, floor,
                                   ctypes.byref(Fit())) == 0  # fewer points than min_inliers
