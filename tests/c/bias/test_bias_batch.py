"""hf_bias_run_batch's fused step against the separate calls.

The batch corrects the prediction before any health test and tests only the state it adopts (one LDL^T
pivot test a sample instead of two); when that fails it runs the sample again as hf_bias_predict and
hf_bias_update_accel, each with its own test. Proven here: the batch gives the two calls' statuses, states
and struct bit for bit (rest phases, headings, gates, hostile samples, a prediction that overflows), and
a non-finite word of a prediction always reaches the same word of its accel update, which the health test
then refuses (so skipping the test of the prediction cannot let a non-finite state through).
"""
import ctypes

import numpy as np
import pytest
from support.bias_sequences import hover_with_rest

from hoverfuse.firmware_c.bias_binding import CBias, CBiasLibrary
from hoverfuse.pyref.reference.bias_ekf import BiasEkfSettings

# the spread off and no levelling window, so that the gate refuses the tilted phase (the spread widens R_a
# there, by design) and every sample goes through the fused step
GATES = dict(accel_innovation_gate=16.27, heading_innovation_gate=13.82, spread_tau=1e30, level_time=0.0)


def _sequence(n, seed):
    """A hover with a still phase, headings every 10th, hostile samples and gated accelerations."""
    gyro, acc, dt, yaw = hover_with_rest(n, seed, slice(100, 500))
    gyro[600] = [np.nan, 0, 0]
    gyro[610] = [40.0, 0, 0]
    dt[620] = 0.0
    dt[630] = 1.0
    acc[640] = 0.0
    acc[650] = [1e30, 0.0, 9.8]
    acc[660] = [np.inf, 0.0, 9.8]
    yaw[670] = np.inf
    yaw[680] = 1e6
    acc[700:705] = [8.0, 0.0, 9.8]  # dynamic: flagged
    acc[800:1100] = [6.0, 0.0, 7.76]  # |a| = g tilted by 0.66 rad for 1.5 s: the gate refuses it
    return gyro, acc, dt, yaw


def _two_calls(f, gyro, acc, dt, yaw):
    """The batch's contract written with the separate calls: predict, accel, heading, first non-OK status."""
    status, states = [], []
    for k in range(len(gyro)):
        st = [f.predict(gyro[k], dt[k]), f.update_accel(acc[k])]
        if not np.isnan(yaw[k]):
            st.append(f.update_heading(yaw[k]))
        status.append(next((s for s in st if s != 0), 0))
        states.append(np.frombuffer(bytes(f.f.state), dtype=f.L.dtype).copy())
    return np.array(status), np.array(states)


def _public(f):
    """The struct up to its scratch (the scratch is where the kernels write before the health test)."""
    return f.raw()[:type(f.f).scratch.offset]


@pytest.mark.parametrize("precision", ["float", "double"])
@pytest.mark.parametrize("accel_bias", [False, True], ids=["gyro-bias", "gyro-accel-bias"])
def test_batch_equals_the_separate_calls_bit_for_bit(accel_bias, precision):
    gyro, acc, dt, yaw = _sequence(1200, seed=11)
    lib = CBiasLibrary(precision)
    batch, calls = (CBias(BiasEkfSettings(accel_bias=accel_bias, **GATES), library=lib) for _ in range(2))
    first = (gyro[:50], acc[:50], dt[:50], yaw[:50])  # before init: every sample is refused
    _, status0, _ = batch.run_batch(*first, with_state=True)
    assert np.array_equal(status0, _two_calls(calls, *first)[0]) and set(status0) == {2}  # not initialized
    assert batch.init(acc[0], 0.0) == calls.init(acc[0], 0.0) == 0
    _, status, states = batch.run_batch(gyro, acc, dt, yaw, with_state=True)
    status_ref, states_ref = _two_calls(calls, gyro, acc, dt, yaw)
    assert np.array_equal(status, status_ref)
    assert set(status) >= {0, 3, 4, 5, 6, 9}  # OK, non-finite, dt, range, zero acc, the gate
    assert np.array_equal(states.view(np.uint8), states_ref.view(np.uint8))
    assert _public(batch) == _public(calls)
    assert batch.counters["rest_updates"] > 0 and batch.counters["accel_rejected"] > 0
    assert batch.counters["dynamic"] > 0


@pytest.mark.parametrize("accel_bias", [False, True], ids=["gyro-bias", "gyro-accel-bias"])
def test_batch_equals_the_separate_calls_with_the_defaults(accel_bias):
    """The defaults' levelling window (the separate calls inside the batch) and the spread (in both paths):
    the batch is still the separate calls bit for bit."""
    gyro, acc, dt, yaw = _sequence(1200, seed=12)
    lib = CBiasLibrary("float")
    batch, calls = (CBias(BiasEkfSettings(accel_bias=accel_bias), library=lib) for _ in range(2))
    assert batch.init(acc[0], 0.0) == calls.init(acc[0], 0.0) == 0
    _, status, states = batch.run_batch(gyro, acc, dt, yaw, with_state=True)
    status_ref, states_ref = _two_calls(calls, gyro, acc, dt, yaw)
    assert np.array_equal(status, status_ref) and np.array_equal(states.view(np.uint8), states_ref.view(np.uint8))
    assert _public(batch) == _public(calls) and batch.f.spread2 > 0 and batch.get_levelling() == 0


@pytest.mark.parametrize("accel_bias", [False, True], ids=["gyro-bias", "gyro-accel-bias"])
def test_a_prediction_that_overflows_is_never_adopted(accel_bias):
    """A state at the edge of float (P's attitude block near 1e38) passes the health test; its prediction
    overflows. The batch must then do exactly what the two calls do (refuse it). hf_bias_set_state refuses
    such a state (beyond HF_BIAS_STATE_MAX), so it is written into the struct directly."""
    lib = CBiasLibrary("float")
    batch, calls = (CBias(BiasEkfSettings(accel_bias=accel_bias, level_time=0.0), library=lib) for _ in range(2))
    for f in (batch, calls):
        assert f.init([0.0, 0.0, 9.81], 0.0) == 0
    st = batch.get_state()
    n = batch.n
    for i, k in enumerate(np.cumsum([0] + [n - i for i in range(n - 1)])[:3]):  # P's first three diagonal
        st.P[k] = 3e38
    for f in (batch, calls):
        before = f.raw()
        assert f.set_state(st) == 7 and f.raw() == before  # HF_ERR_NUMERIC, nothing changed
        f.f.state = st
    gyro, acc, dt, yaw = (np.array([[0.3, -0.2, 0.5]] * 3), np.array([[0.1, 0.2, 9.8]] * 3),
                          np.full(3, 0.005), np.full(3, np.nan))
    _, status, states = batch.run_batch(gyro, acc, dt, yaw, with_state=True)
    status_ref, states_ref = _two_calls(calls, gyro, acc, dt, yaw)
    assert np.array_equal(status, status_ref) and status[0] == 7  # HF_ERR_NUMERIC
    assert np.array_equal(states.view(np.uint8), states_ref.view(np.uint8))
    assert _public(batch) == _public(calls)
    assert np.all(np.isfinite(states))


def _kernel(lib, accel_bias):
    fn = getattr(lib.lib, "hfk_bias_accel_" + ("ga" if accel_bias else "g"))
    R = ctypes.POINTER(lib.real)
    fn.argtypes = [R, R, R, R, R, R]
    fn.restype = None
    return fn


@pytest.mark.parametrize("precision", ["float", "double"])
@pytest.mark.parametrize("accel_bias", [False, True], ids=["gyro-bias", "gyro-accel-bias"])
def test_a_non_finite_prediction_reaches_its_accel_update(accel_bias, precision):
    """Each word of the state (q, b_g, v, b_a, P) enters its own updated value as a summand (q + ..., b + K y,
    v + g (a - v), P - K S K^T), so one NaN or Inf in a prediction leaves that word of the update non-finite:
    q fails the norm test, b_g, v and b_a the finite sum, P the last pivot (every entry of P enters it)."""
    lib = CBiasLibrary(precision)
    f = CBias(BiasEkfSettings(accel_bias=accel_bias), library=lib)
    assert f.init([0.3, -0.2, 9.8], 0.4) == 0
    rng = np.random.default_rng(3)
    for _ in range(200):  # correlated P, non-zero biases
        f.predict(np.array([0.02, -0.01, 0.3]) + rng.normal(0, 1e-2, 3), 0.005)
        f.update_accel(np.array([0.3, -0.2, 9.8]) + rng.normal(0, 0.2, 3))
    n_x = 13 + f.n * (f.n + 1) // 2
    x = np.frombuffer(bytes(f.f.state), dtype=lib.dtype)[:n_x].copy()
    acc = np.array([0.5, -0.4, 9.7], dtype=lib.dtype)
    par = np.array([0.04, 0.005 / 3.005, 9.81, 1.0], dtype=lib.dtype)
    out, d, dyn2 = np.zeros(58, lib.dtype), np.zeros(10, lib.dtype), np.zeros(1, lib.dtype)
    kernel = _kernel(lib, accel_bias)
    R = ctypes.POINTER(lib.real)

    def update(state):
        kernel(*(a.ctypes.data_as(R) for a in (state, acc, par, out, d, dyn2)))
        return out[:n_x].copy()

    assert np.all(np.isfinite(update(x)))
    unused_ba = range(10, 13) if not accel_bias else ()
    for i in range(n_x):
        for bad in (np.nan, np.inf, -np.inf):
            y = x.copy()
            y[i] = bad
            result = update(y)
            # the gyro-bias model's b_a (0) corrects acc inside the kernel: it spoils the whole update
            assert not np.isfinite(result[i]) or (i in unused_ba and not np.isfinite(result).all()), (i, bad)
