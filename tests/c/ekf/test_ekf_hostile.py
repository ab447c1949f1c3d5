"""Hostile inputs: 100,000+ calls mixing valid samples with NaN, +-Inf, huge, denormal and zero values and
dt <= 0, in every argument. After every call the state is finite, |q| = 1, Σ (and so the paper's
P = E Σ Eᵀ + NORM_VAR q qᵀ) symmetric positive definite,
and a refused call left the state bit-identical. Also a sanitizer (ASan + UBSan) run of every entry point.

Hypothesis draws the parameters of each sequence (seed, how often and which values are bad, settings with
the range checks on or opened wide, gates on or off); numpy expands them into 500 calls, run through ctypes,
so 200 examples give up to 100,000 calls in seconds. Which statuses a draw reaches depends on the hypothesis
version, so each status (0-9) is also produced by a constructed call, in float and double.
"""
import ctypes
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from support.tools import require_tools
from support.sanitized import run_sanitized
from hoverfuse.firmware_c import manifest
from hoverfuse.firmware_c.binding import HERE as FIRMWARE, STRICT_CFLAGS, CEkf

OK, ERR_ARG, ERR_NOT_INITIALIZED, ERR_NONFINITE, ERR_DT, ERR_RANGE, ERR_ZERO_ACCEL, ERR_NUMERIC = range(8)
SKIPPED, REJECTED = 8, 9
NUMERIC = ERR_NUMERIC
CALLS = 500
SPECIAL = np.array([np.nan, np.inf, -np.inf, 0.0, -0.0, 1e-40, -1e-40, 1e-45, 1e30, -1e30, 3.4e38, -3.4e38])
WORDS_Q = slice(13, 17)   # HfEkf layout in 32-bit words: 13 settings, q, Σ, innovations, flags, counters
WORDS_SIGMA = slice(17, 23)
BYTES_STATE = slice(4 * 13, 4 * 23)
N_WORDS = 43
IU = np.triu_indices(3)


def _values(rng, n, scale, p_bad):
    v = scale * rng.uniform(-1.0, 1.0, n)
    bad = rng.random(n) < p_bad
    v[bad] = rng.choice(SPECIAL, int(bad.sum()))
    return v


def _unpack(S6):
    S = np.zeros(S6.shape[:-1] + (3, 3))
    S[..., IU[0], IU[1]] = S6
    S[..., IU[1], IU[0]] = S6
    return S


def _check_sequence(lib, seed, p_bad, wide, gated, max_rate):
    rng = np.random.default_rng(seed)
    overrides = dict(gyro_max=3e38, accel_max=3e38, dt_max=1e30) if wide else {}
    if gated:
        overrides.update(accel_norm_gate=0.2, accel_innovation_gate=16.3, heading_innovation_gate=13.8)
    ekf = CEkf(library=lib, **overrides)
    fn = lib.lib
    ptr = ekf._ptr
    vec3 = (ctypes.c_float * 3)()
    ekf.init([0.1, -0.2, 9.8], 0.3)
    ops = rng.choice(4, CALLS, p=[0.45, 0.4, 0.12, 0.03])
    a = _values(rng, CALLS * 3, 1.0, p_bad).reshape(CALLS, 3)
    gyro = a * max_rate
    acc = a * 3.0 + np.array([0.0, 0.0, 9.81]) * (rng.random((CALLS, 1)) < 0.9)
    acc[rng.random(CALLS) < 0.05] *= 50.0   # near accel_max (160) and beyond
    dt = np.where(rng.random(CALLS) < p_bad, rng.choice(SPECIAL, CALLS), rng.uniform(-0.01, 0.12, CALLS))
    yaw = _values(rng, CALLS, 20.0, p_bad)
    states = np.empty((CALLS, N_WORDS), dtype=np.uint32)
    status = np.empty(CALLS, dtype=int)
    before = ekf.state_bytes()
    for k in range(CALLS):
        op = ops[k]
        if op == 0:
            vec3[:] = gyro[k]
            s = fn.hf_ekf_predict(ptr, vec3, dt[k])
        elif op == 1:
            vec3[:] = acc[k]
            s = fn.hf_ekf_update_accel(ptr, vec3)
        elif op == 2:
            s = fn.hf_ekf_update_heading(ptr, yaw[k])
        else:
            vec3[:] = acc[k]
            s = fn.hf_ekf_init(ptr, vec3, yaw[k])
        after = ekf.state_bytes()
        if ERR_ARG <= s <= NUMERIC:
            assert after == before, f"call {k} (op {op}) returned {s} but changed the state"
        elif s in (SKIPPED, REJECTED):
            assert after[BYTES_STATE] == before[BYTES_STATE], f"call {k}: a gated update changed q or Σ"
        status[k] = s
        states[k] = np.frombuffer(after, dtype=np.uint32)
        before = after
    q = states[:, WORDS_Q].view(np.float32).astype(np.float64)
    S6 = states[:, WORDS_SIGMA].view(np.float32).astype(np.float64)
    assert np.all(np.isfinite(q)) and np.all(np.isfinite(S6))
    assert np.abs(np.linalg.norm(q, axis=1) - 1.0).max() <= 1e-6
    # Σ is stored as its upper triangle, so symmetric by construction; positive definite:
    np.linalg.cholesky(_unpack(S6))
    return status


@settings(max_examples=200, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(seed=st.integers(0, 2 ** 32 - 1), p_bad=st.sampled_from([0.0, 0.01, 0.05, 0.2, 0.5]),
       wide=st.booleans(), gated=st.booleans(), max_rate=st.sampled_from([0.5, 5.0, 40.0]))
def test_hostile_sequences_keep_the_filter_healthy(clib_float, seed, p_bad, wide, gated, max_rate):
    """The property on top of the constructed cases below: whatever the draw, the state stays healthy.
    Which statuses a draw hits depends on the hypothesis version, so no test counts them."""
    _check_sequence(clib_float, seed, p_bad, wide, gated, max_rate)


# Every status, each from a call built to produce it: (name, settings overrides, call, expected status).
# A call is f(ekf, big), with big a value whose square overflows the build's precision; "big" in the
# settings stands for it too, and {"init": False} leaves the filter uninitialized.
HUGE = dict(gyro_max=1e30, accel_max=1e30, dt_max=1e30)
GATES = dict(accel_norm_gate=0.2, accel_innovation_gate=16.27, heading_innovation_gate=13.82)
CASES = [
    ("ok: predict", {}, lambda e, big: e.predict([0.1, -0.2, 0.3], 0.005), OK),
    ("ok: accel update", {}, lambda e, big: e.update_accel([0.2, -0.1, 9.7]), OK),
    ("ok: heading update", {}, lambda e, big: e.update_heading(0.35), OK),
    ("arg: NULL gyro", {}, lambda e, big: e.c.lib.hf_ekf_predict(e._ptr, None, 0.005), ERR_ARG),
    ("arg: NULL filter", {}, lambda e, big: e.c.lib.hf_ekf_update_heading(None, 0.1), ERR_ARG),
    ("not initialized", {"init": False}, lambda e, big: e.predict([0.0, 0.0, 0.0], 0.005), ERR_NOT_INITIALIZED),
    ("nonfinite: NaN gyro", {}, lambda e, big: e.predict([np.nan, 0.0, 0.0], 0.005), ERR_NONFINITE),
    ("nonfinite: Inf dt", {}, lambda e, big: e.predict([0.0, 0.0, 0.0], np.inf), ERR_NONFINITE),
    ("nonfinite: -Inf accel", {}, lambda e, big: e.update_accel([0.0, -np.inf, 9.8]), ERR_NONFINITE),
    ("nonfinite: NaN yaw", {}, lambda e, big: e.update_heading(np.nan), ERR_NONFINITE),
    ("nonfinite: NaN init", {}, lambda e, big: e.init([0.0, np.nan, 9.8], 0.0), ERR_NONFINITE),
    ("dt: zero", {}, lambda e, big: e.predict([0.0, 0.0, 0.0], 0.0), ERR_DT),
    ("dt: negative", {}, lambda e, big: e.predict([0.0, 0.0, 0.0], -0.005), ERR_DT),
    ("dt: above dt_max", {}, lambda e, big: e.predict([0.0, 0.0, 0.0], 0.2), ERR_DT),
    ("range: gyro", {}, lambda e, big: e.predict([0.0, 36.0, 0.0], 0.005), ERR_RANGE),
    ("range: accel", {}, lambda e, big: e.update_accel([0.0, 0.0, 170.0]), ERR_RANGE),
    ("range: heading sigma", {}, lambda e, big: e.update_heading(0.1, sigma=0.0), ERR_RANGE),
    ("zero accel: update", {}, lambda e, big: e.update_accel([0.0, 0.0, 0.0]), ERR_ZERO_ACCEL),
    ("zero accel: signed zeros", {}, lambda e, big: e.update_accel([-0.0, 0.0, -0.0]), ERR_ZERO_ACCEL),
    ("zero accel: init", {}, lambda e, big: e.init([0.0, 0.0, 0.0], 0.0), ERR_ZERO_ACCEL),
    # the process noise sigma^2 dt^2 overflows: Σ would be infinite
    ("numeric: predict overflows", dict(HUGE, gyro_sigma="big"), lambda e, big: e.predict([0.0, 0.0, 0.0], 1.0),
     ERR_NUMERIC),
    # sigma^2 overflows: the innovation covariance S is infinite (Σ itself would survive)
    ("numeric: heading S overflows", {}, lambda e, big: e.update_heading(0.1, sigma=big), ERR_NUMERIC),
    ("skipped: |a| = 1.5 g", GATES, lambda e, big: e.update_accel([0.0, 0.0, 14.7]), SKIPPED),
    ("rejected: accel gate", GATES, lambda e, big: e.update_accel([5.0, 0.0, 8.4]), REJECTED),
    ("rejected: heading gate", GATES, lambda e, big: e.update_heading(2.0), REJECTED),
]
BIG = {"float": 1e20, "double": 1e200}  # finite, but the square is not


@pytest.mark.parametrize("precision", ["float", "double"])
@pytest.mark.parametrize("name, overrides, call, expected", CASES, ids=[c[0] for c in CASES])
def test_every_status_from_a_constructed_call(clib_float, clib_double, precision, name, overrides, call,
                                              expected):
    """Each status is produced on purpose, and the state is left as hf_ekf.h promises: bit-identical
    after an error, q and Σ unchanged after a gated update, changed after an OK step."""
    lib = clib_double if precision == "double" else clib_float
    big = BIG[precision]
    settings = {k: big if v == "big" else v for k, v in overrides.items() if k != "init"}
    ekf = CEkf(library=lib, **settings)
    if overrides.get("init", True):
        assert ekf.init([0.1, -0.2, 9.8], 0.3) == OK
    before = ekf.state_bytes()
    status = call(ekf, big)
    after = ekf.state_bytes()
    assert status == expected, f"{name}: status {status}, expected {expected}"
    state = _state_bytes(precision)
    if ERR_ARG <= status <= ERR_NUMERIC:
        assert after == before
    elif status in (SKIPPED, REJECTED):
        assert after[state] == before[state] and after != before  # flags and counters did change
    else:
        assert after[state] != before[state]


def _state_bytes(precision):
    """Bytes of q and Σ inside HfEkf: 13 settings, then q (4) and Σ (6), in the build's real."""
    size = 4 if precision == "float" else 8
    return slice(size * 13, size * 23)


def test_double_build_survives_the_same(clib_double):
    for seed in range(20):
        ekf = CEkf(library=clib_double, gyro_max=1e300, accel_max=1e300, dt_max=1e300)
        ekf.init([0, 0, 9.8], 0.0)
        rng = np.random.default_rng(seed)
        for k in range(500):
            w = _values(rng, 3, 40.0, 0.2)
            a = _values(rng, 3, 100.0, 0.2)
            ekf.predict(w, float(rng.choice([0.005, 0.1, 1e10, -1.0])))
            ekf.update_accel(a)
            ekf.update_heading(float(_values(rng, 1, 10.0, 0.2)[0]))
        assert np.all(np.isfinite(ekf.q)) and abs(np.linalg.norm(ekf.q) - 1) < 1e-12
        np.linalg.cholesky(ekf.Sigma)
        np.linalg.cholesky(ekf.P)


@pytest.mark.parametrize("precision", ["float", "double"])
def test_sanitizers_clean_run_of_every_entry_point(tmp_path, precision):
    """tests/c/ekf/hf_ekf_stress.c: NULLs, calls before init, getters, batch, 200,000 hostile calls."""
    require_tools("gcc")
    flags = [*STRICT_CFLAGS, *manifest.include_flags("ekf", precision),
             *(["-DHF_DOUBLE"] if precision == "double" else [])]
    sources = [*manifest.sources("ekf", precision), Path(__file__).parent / "hf_ekf_stress.c"]
    assert "0 failures" in run_sanitized(sources, tmp_path / "hf_ekf_stress", flags, timeout=120)
