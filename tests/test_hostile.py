"""Hostile inputs: 100,000+ calls mixing valid samples with NaN, +-Inf, huge, denormal and zero values and
dt <= 0, in every argument. After every call the state is finite, |q| = 1, Σ (and so the paper's
P = E Σ Eᵀ + NORM_VAR q qᵀ) symmetric positive definite,
and a refused call left the state bit-identical. Also a sanitizer (ASan + UBSan) run of every entry point.

Hypothesis draws the parameters of each sequence (seed, how often and which values are bad, settings with
the range checks on or opened wide, gates on or off); numpy expands them into 500 calls, run through ctypes,
so 200 examples give 100,000 calls in seconds.
"""
import ctypes
import shutil
import subprocess

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from hoverfuse.firmware_c.binding import HERE as FIRMWARE, STRICT_CFLAGS, CEkf

OK, ERR_ARG, NUMERIC, SKIPPED, REJECTED = 0, 1, 7, 8, 9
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
            s = fn.hf_predict(ptr, vec3, dt[k])
        elif op == 1:
            vec3[:] = acc[k]
            s = fn.hf_update_accel(ptr, vec3)
        elif op == 2:
            s = fn.hf_update_heading(ptr, yaw[k])
        else:
            vec3[:] = acc[k]
            s = fn.hf_init(ptr, vec3, yaw[k])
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


@pytest.fixture(scope="module")
def seen():
    return {"calls": 0, "statuses": set()}


@settings(max_examples=200, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(seed=st.integers(0, 2 ** 32 - 1), p_bad=st.sampled_from([0.0, 0.01, 0.05, 0.2, 0.5]),
       wide=st.booleans(), gated=st.booleans(), max_rate=st.sampled_from([0.5, 5.0, 40.0]))
def test_hostile_sequences_keep_the_filter_healthy(clib_float, seen, seed, p_bad, wide, gated, max_rate):
    status = _check_sequence(clib_float, seed, p_bad, wide, gated, max_rate)
    seen["calls"] += len(status)
    seen["statuses"] |= set(status.tolist())


def test_hostile_run_was_big_and_varied(seen):
    """Runs after the property test (file order): >= 100,000 calls hitting every kind of outcome."""
    assert seen["calls"] >= 100_000
    assert {OK, 3, 4, 5, 6, NUMERIC} <= seen["statuses"], seen["statuses"]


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


@pytest.mark.skipif(shutil.which("gcc") is None, reason="missing gcc")
@pytest.mark.parametrize("precision", ["float", "double"])
def test_sanitizers_clean_run_of_every_entry_point(tmp_path, precision):
    """firmware_c/examples/hf_stress.c: NULLs, calls before init, getters, batch, 200,000 hostile calls."""
    gen = FIRMWARE / "generated" / precision
    exe = tmp_path / "hf_stress"
    cmd = ["gcc", "-std=c99", *STRICT_CFLAGS, "-ffp-contract=off", "-O1", "-g", "-fno-omit-frame-pointer",
           "-fsanitize=address,undefined", "-fno-sanitize-recover=all", f"-I{FIRMWARE}", f"-I{gen}",
           *(["-DHF_DOUBLE"] if precision == "double" else []),
           str(FIRMWARE / "hf_ekf.c"), str(FIRMWARE / "hf_trig.c"), str(gen / "hf_kernels.c"), str(FIRMWARE / "examples" / "hf_stress.c"),
           "-lm", "-o", str(exe)]
    build = subprocess.run(cmd, capture_output=True, text=True)
    if build.returncode != 0 and "asan" in build.stderr.lower():
        pytest.skip("this gcc has no AddressSanitizer runtime")
    assert build.returncode == 0, build.stderr
    run = subprocess.run([str(exe)], capture_output=True, text=True, timeout=120,
                         env={"ASAN_OPTIONS": "detect_leaks=1:abort_on_error=0", "UBSAN_OPTIONS": "print_stacktrace=1"})
    assert run.returncode == 0, run.stdout + run.stderr
    assert "runtime error" not in run.stderr and "AddressSanitizer" not in run.stderr
    assert "0 failures" in run.stdout
