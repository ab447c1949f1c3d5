"""The generated bias-aware C filter against the independent numpy reference, step by step: 21,388 steps
of a simulated hover (gyro and accel biases with their walks, noise) with two still phases (rest
detection and zero-rate updates) and a heading every 10th sample, on every state: q, b_g, b_a, the
gravity pre-filter v and the covariance P.

Bounds (docs/bias_filter.md, "Float against double"):
- double: condition · √N · ε · scale (tests/support/rounding.py), scale 1 for q, b_g (rad/s) and P relative to
  √(P_ii P_jj), g for b_a and v (made of accelerometer readings); the conditions (DOUBLE_CONDITION) are
  round numbers 4-7x the measured ones, per model: measured q 2.1e-15 / 1.2e-14, b_g 1.8e-15 / 1.7e-15,
  b_a 0 (not a state) / 6.9e-13, v 6.6e-13 / 3.6e-13, P 3.2e-14 / 2.6e-13 (b_g / b_g+b_a), i.e. conditions
  0.065 / 0.37, 0.055 / 0.052, - / 2.2, 2.1 / 1.1, 1.0 / 8.0;
- float (about 2-3x the 6.0e-6, 1.4e-6, 1.4e-4, 3.5e-4, 7.2e-4 measured when derived; with the levelling
  window and the measured spread 5.9e-6, 1.4e-6, 3.0e-5, 2.6e-5, 4.4e-4; now 5.1e-6, 1.5e-6, 2.0e-5, 2.1e-5,
  4.0e-4, docs/bias_filter.md): q 1e-5, b_g 5e-6 rad/s, b_a 1.5e-4 m/s² and v 1.5e-4 m/s² (7x the measured:
  3e-4 and 1e-3 had become 15x and 48x), P 5e-3 relative (2.5x the 2.0e-3 since b_a is learnt only where
  observable: the unlearnt axes' columns are restored from differences of nearly equal P entries, whose
  tilt–b_a correlations approach ±1; b_g model: b_a 0, not a state, and P 5e-4, 7x its 7.1e-5, where 2e-3
  was 28x). Float keeps q, b and v to
  ~6e-8 relative per step; the accelerometer pulls the tilt back every sample, but the yaw and the vertical
  bias only return through the heading updates and b_a only as the yaw turns, so their rounding
  random-walks over those time constants (hundreds to thousands of steps: ~6e-8·√2000 ≈ 3e-6 rad); P's
  entries are differences of nearly equal products, a few hundred float roundings after an update.
"""
import math

import numpy as np
import pytest

from hoverfuse.firmware_c.bias_binding import CBias, CBiasLibrary, state_vector
from hoverfuse.pyref.reference import quaternion as quat
from hoverfuse.pyref.reference.bias_ekf import BiasEkf, BiasEkfSettings
from hoverfuse.pyref.sim.simulator import ImuNoise, imu_timestamps, synthesize_imu
from hoverfuse.pyref.sim.trajectory import make_trajectory
from support.rounding import double_walk, in_eps

N = 21388
DT = 0.005
STILL = ((0, 800), (12000, 13000))  # samples: 4 s at the start, 5 s in the middle
G = 9.81
# double: condition · √N · ε · scale per state and model (docstring: the measured conditions and gaps)
DOUBLE_CONDITION = {False: dict(q=0.3, bg=0.3, ba=0.0, v=10.0, P=5.0),  # b_g: b_a is not a state, 0 = 0
                    True: dict(q=2.0, bg=0.3, ba=10.0, v=5.0, P=50.0)}  # b_g + b_a
SCALE = dict(q=1.0, bg=1.0, ba=G, v=G, P=1.0)
FLOAT_BOUNDS = {False: dict(q=1e-5, bg=5e-6, ba=0.0, v=1.5e-4, P=5e-4),  # b_a not a state; P 7.1e-5 measured
                True: dict(q=1e-5, bg=5e-6, ba=1.5e-4, v=1.5e-4, P=5e-3)}
# the recorded innovations (y, S, NIS relative to 1 + their size) over 1500 steps of double, scale g (y is a
# difference of accelerometer-sized vectors): measured 7.0e-13 / 4.0e-13 (b_g / b_g+b_a), conditions 8.3 / 4.8
INNOVATION_CONDITION = {False: 50.0, True: 30.0}


def bounds(precision, accel_bias):
    if precision == "float":
        return FLOAT_BOUNDS[accel_bias]
    return {k: double_walk(N, SCALE[k], c) for k, c in DOUBLE_CONDITION[accel_bias].items()}


@pytest.fixture(scope="module")
def inputs():
    rng = np.random.default_rng(11)
    t_ns = imu_timestamps(N * DT, 1 / DT)
    noise = ImuNoise(gyro_bias_sigma=0.01, gyro_bias_z=(0.01, 0.015))
    sim = synthesize_imu(make_trajectory("hover", N * DT, rng), t_ns, rng, noise)
    gyro, acc = sim.gyro.copy(), sim.accel.copy()
    for a, b in STILL:  # the body stops at the attitude it had at a
        g_body = quat.to_rotation_matrix(sim.q[a]).T @ np.array([0, 0, 9.81])
        gyro[a:b] = sim.gyro_bias[a:b] + rng.normal(0, 2.4e-3, (b - a, 3))
        acc[a:b] = g_body + sim.accel_bias[a:b] + rng.normal(0, 0.03, (b - a, 3))
    yaw = np.full(N, np.nan)
    yaw[::10] = quat.wrap_angle(quat.to_euler(sim.q[::10])[2] + rng.normal(0, 0.01, len(yaw[::10])))
    return gyro, acc, yaw


def settings(accel_bias):
    return BiasEkfSettings(accel_bias=accel_bias, gyro_noise_density=1.7e-4, heading_sigma=0.01)


@pytest.fixture(scope="module", params=[False, True], ids=["gyro-bias", "gyro-accel-bias"])
def reference(request, inputs):
    gyro, acc, yaw = inputs
    r = BiasEkf(settings(request.param))
    assert r.init(acc[0], 0.0) == 0
    n = r.settings.n
    out = {"q": np.empty((N, 4)), "bg": np.empty((N, 3)), "ba": np.zeros((N, 3)), "v": np.empty((N, 3)),
           "P": np.empty((N, n, n)), "status": np.zeros(N, dtype=int), "rest": np.zeros(N, dtype=bool)}
    for k in range(N):
        st = [r.predict(gyro[k], DT), r.update_accel(acc[k])]
        if not math.isnan(yaw[k]):
            st.append(r.update_heading(yaw[k]))
        out["status"][k] = next((s for s in st if s != 0), 0)
        out["q"][k], out["bg"][k], out["v"][k], out["P"][k], out["rest"][k] = r.q, r.bg, r.v, r.P, r.rest
        if r.ba is not None:
            out["ba"][k] = r.ba
    out["counters"] = (r.n_rest_updates, r.n_dynamic)
    return request.param, out


@pytest.mark.parametrize("precision", ["double", "float"])
def test_c_matches_pyref_step_by_step(inputs, reference, precision, capsys):
    accel_bias, ref = reference
    gyro, acc, yaw = inputs
    c = CBias(settings(accel_bias), library=CBiasLibrary(precision))
    assert c.init(acc[0], 0.0) == 0
    _, status, states = c.run_batch(gyro, acc, np.full(N, DT), yaw, with_state=True)
    assert np.array_equal(status, ref["status"]) and set(status) == {0}
    assert ref["rest"][400:800].all() and ref["rest"][12500:13000].all() and not ref["rest"][2000:11000].any()
    assert (c.counters["rest_updates"], c.counters["dynamic"]) == ref["counters"]
    q, bg, v, ba, P = state_vector(states, c.n)
    scale = np.sqrt(np.einsum("kii,kjj->kij", ref["P"], ref["P"]))
    err = {"q": np.abs(q - ref["q"]).max(), "bg": np.abs(bg - ref["bg"]).max(), "ba": np.abs(ba - ref["ba"]).max(),
           "v": np.abs(v - ref["v"]).max(), "P": (np.abs(P - ref["P"]) / scale).max()}
    with capsys.disabled():
        print(f"\n{'b_g+b_a' if accel_bias else 'b_g'} {precision} C vs pyref, {N} steps: "
              + ", ".join(f"max|d{k}| {e:.1e}" + (f" ({in_eps(e, N, SCALE[k]):.2g} √N·ε·scale)"
                                                  if precision == "double" else "") for k, e in err.items()))
    bound = bounds(precision, accel_bias)
    for k, e in err.items():
        assert e <= bound[k], (k, e, bound[k])


def test_c_defaults_are_the_reference_defaults():
    lib = CBiasLibrary("double")
    ref = BiasEkfSettings()
    from hoverfuse.firmware_c.bias_binding import SETTINGS_FIELDS
    assert lib.default_settings.model == 0 and ref.accel_bias is False
    for name in SETTINGS_FIELDS:
        assert getattr(lib.default_settings, name) == getattr(ref, name), name


def _upper(S):
    return S[np.triu_indices(len(S))]


def _recorded(d):
    """A recorded innovation (HfBias's accel or heading words: y, S upper, nis) as a list."""
    return list(d)


@pytest.mark.parametrize("accel_bias", [False, True], ids=["gyro-bias", "gyro-accel-bias"])
def test_recorded_innovations_match_pyref(inputs, accel_bias):
    """The innovations, S and NIS the C records (estimates.csv's innov_* columns) are pyref's, in the same
    axes, per sample over a still phase and headings (double: the same arithmetic up to rounding)."""
    gyro, acc, yaw = inputs
    r, c = BiasEkf(settings(accel_bias)), CBias(settings(accel_bias), library=CBiasLibrary("double"))
    assert r.init(acc[0], 0.0) == 0 and c.init(acc[0], 0.0) == 0
    worst = 0.0
    for k in range(1500):  # the first still phase ends at 800
        assert r.predict(gyro[k], DT) == c.predict(gyro[k], DT) == 0
        assert r.update_accel(acc[k]) == c.update_accel(acc[k]) == 0
        assert r.levelling == bool(c.get_levelling()) == (k < 199)  # 1 s: the init sample and 199 more
        records = [] if r.levelling or k < 200 else [(r.last_accel_innovation, _recorded(c.f.accel))]
        if not math.isnan(yaw[k]):
            assert r.update_heading(yaw[k]) == c.update_heading(yaw[k]) == 0
            records.append((r.last_heading_innovation, _recorded(c.f.heading)))
        for (y, S, nis), d in records:
            ref = np.concatenate([y, _upper(S), [nis]])
            worst = max(worst, float(np.abs(np.asarray(d) - ref).max() / (1.0 + np.abs(ref).max())))
    print(f"\nrecorded innovations, double C vs pyref, 1500 steps: {worst:.1e} "
          f"({in_eps(worst, 1500, G):.2g} √n·ε·g)")
    assert worst <= double_walk(1500, G, INNOVATION_CONDITION[accel_bias]), worst
