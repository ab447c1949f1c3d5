"""The bias-aware C filter under hostile use: a sanitizer (ASan + UBSan) run of every entry point with
200,000 hostile calls and 4,000 corrupted saved states (tests/c/bias/hf_bias_stress.c), restored
states that must be refused, the save/restore and restart round trips, and float purity of its objects."""
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from hoverfuse.firmware_c.binding import STRICT_CFLAGS
from hoverfuse.firmware_c import manifest
from hoverfuse.firmware_c.bias_binding import HERE as FIRMWARE, CBias, CBiasLibrary
from hoverfuse.pyref.reference.bias_ekf import BiasEkf, BiasEkfSettings
from support.rounding import double_walk, in_eps
from support.sanitized import run_sanitized

NUMERIC = 7
G = 9.81
# the restart test, double C against pyref after STEPS steps and the restart: condition · √n · ε
# (tests/support/rounding.py; q absolute, P relative to max|P|, v in g). Measured conditions (b_g / b_g+b_a):
# q 0 / 0 (levelled afresh by the same operations; the bound 0.2 is 4 ε), P 0.049 / 1.1, v 0 / 1.8; the
# conditions 5 and 10 are 4.5x and 5.5x (np.allclose's default rtol of 1e-5 had let q, P and v be 1e-5 off)
STEPS = 400
RESTART_CONDITION = dict(q=0.2, P=5.0, v=10.0)
BOUND = float(np.float32(1e12))  # HF_BIAS_STATE_MAX of the float build
ABOVE_BOUND = float(np.nextafter(np.float32(1e12), np.float32(np.inf)))
DOUBLE_INSTRUCTIONS = re.compile(r"\b(cvtss2sd|cvtsd2ss|cvtsi2sd\w*|addsd|subsd|mulsd|divsd|sqrtsd|"
                                 r"ucomisd|comisd|maxsd|minsd)\b")


@pytest.mark.skipif(shutil.which("gcc") is None, reason="missing gcc")
@pytest.mark.parametrize("precision", ["float", "double"])
def test_sanitizers_clean_run_of_every_entry_point(tmp_path, precision):
    flags = [*STRICT_CFLAGS, *manifest.include_flags("bias", precision),
             *(["-DHF_DOUBLE"] if precision == "double" else [])]
    sources = [*manifest.sources("bias", precision), Path(__file__).parent / "hf_bias_stress.c"]
    out = run_sanitized(sources, tmp_path / "hf_bias_stress", flags)
    seen = [int(v) for v in re.search(r"statuses:((?: \d+){10})", out).group(1).split()]
    assert all(seen[s] > 0 for s in (0, 3, 4, 5, 7, 9)), seen  # OK, the errors, and the gate
    assert "0 failures" in out


def _warm(accel_bias=False, precision="float"):
    f = CBias(BiasEkfSettings(accel_bias=accel_bias), library=CBiasLibrary(precision))
    assert f.init([0.1, -0.2, 9.8], 0.3) == 0
    rng = np.random.default_rng(1)
    for _ in range(300):
        assert f.predict(np.array([0.01, -0.02, 0.1]) + rng.normal(0, 1e-3, 3), 0.005) == 0
        assert f.update_accel(np.array([0.1, -0.2, 9.8]) + rng.normal(0, 0.05, 3)) == 0
    return f


@pytest.mark.parametrize("accel_bias", [False, True])
def test_a_restored_hostile_state_is_refused(accel_bias):
    f = _warm(accel_bias)
    good = f.get_state()
    n = f.n
    iu = np.triu_indices(n)
    k_diag = {i: int(np.flatnonzero((iu[0] == i) & (iu[1] == i))[0]) for i in range(n)}
    k_01 = int(np.flatnonzero((iu[0] == 0) & (iu[1] == 1))[0])
    corruptions = {
        "NaN in q": lambda s: s.q.__setitem__(0, float("nan")),
        "q not unit": lambda s: s.q.__setitem__(0, s.q[0] * 1.01),
        "Inf bias": lambda s: s.gyro_bias.__setitem__(2, float("inf")),
        "bias beyond gyro_max": lambda s: s.gyro_bias.__setitem__(0, 1e6),
        "pre-filter beyond accel_max": lambda s: s.gravity_lp.__setitem__(2, 1e9),
        "negative variance": lambda s: s.P.__setitem__(k_diag[4], -1e-6),
        "indefinite P": lambda s: s.P.__setitem__(k_01, 2.0 * np.sqrt(s.P[k_diag[0]] * s.P[k_diag[1]])),
        "NaN covariance": lambda s: s.P.__setitem__(k_diag[n - 1], float("nan")),
        # beyond HF_BIAS_STATE_MAX (1e12): positive definite, but a prediction of 3e38 overflows
        "attitude variance 3e38": lambda s: s.P.__setitem__(k_diag[0], 3e38),
        "attitude variance 2e12": lambda s: s.P.__setitem__(k_diag[2], 2e12),
        "variance just above the bound": lambda s: s.P.__setitem__(k_diag[1], ABOVE_BOUND),
        "bias variance 2e12": lambda s: s.P.__setitem__(k_diag[3], 2e12),
        "covariance 2e12": lambda s: s.P.__setitem__(k_01, 2e12),
        "bias 2e12": lambda s: s.gyro_bias.__setitem__(1, -2e12),
    }
    if not accel_bias:
        corruptions["accel bias in the gyro-bias model"] = lambda s: s.accel_bias.__setitem__(0, 0.1)
        corruptions["P beyond the model's 21 entries"] = lambda s: s.P.__setitem__(30, 1e-3)
    for name, corrupt in corruptions.items():
        bad = f.get_state()
        corrupt(bad)
        before = f.raw()
        assert f.set_state(bad) == NUMERIC, name
        assert f.raw() == before, name
    assert f.set_state(good) == 0


@pytest.mark.parametrize("accel_bias", [False, True])
def test_a_restored_state_within_the_bound_is_adopted_and_runs(accel_bias):
    """HF_BIAS_STATE_MAX is inclusive (a variance at 1e12 is adopted), and a filter restored with an unknown
    attitude (variances 1e6 rad^2, the biases' at their priors) predicts, and its accel updates level it.
    (Not its headings in float: P - c c^T/s of a yaw variance above ~4e4 rad^2 rounds to 0, so the health
    test refuses each of them; a running filter would need thousands of hours of hovering without a heading.)"""
    f = _warm(accel_bias)
    iu = np.triu_indices(f.n)
    diag = np.flatnonzero(iu[0] == iu[1])
    at_bound = f.get_state()
    at_bound.P[diag[0]] = BOUND
    assert f.set_state(at_bound) == 0 and f.f.state.P[diag[0]] == BOUND
    unknown = f.get_state()
    for i in range(3):  # the attitude block: its variances, no correlations
        for k in np.flatnonzero((iu[0] == i) | (iu[1] == i)):
            unknown.P[k] = 1e6 if iu[0][k] == iu[1][k] else 0.0
    assert f.set_state(unknown) == 0
    rng = np.random.default_rng(4)
    predictions, updates = [], []
    for _ in range(200):
        predictions.append(f.predict(np.array([0.01, -0.02, 0.1]) + rng.normal(0, 1e-3, 3), 0.005))
        updates.append(f.update_accel(np.array([0.1, -0.2, 9.8]) + rng.normal(0, 0.05, 3)))
    assert predictions == [0] * 200 and updates[-100:] == [0] * 100, updates
    assert np.all(f.sigma()[:2] < 0.05)  # levelled


@pytest.mark.parametrize("precision", ["float", "double"])
@pytest.mark.parametrize("accel_bias", [False, True])
def test_no_step_of_a_state_at_the_bound_overflows(accel_bias, precision):
    """hf_bias.h's HF_BIAS_STATE_MAX argument, on the worst state set_state adopts: every variance at the
    bound, the biases and pre-filter at the sensor ranges, a prediction at -gyro_max and dt_max, an accel
    update at accel_max, a heading: every word the kernels write is finite (adopted or not)."""
    f = CBias(BiasEkfSettings(accel_bias=accel_bias), library=CBiasLibrary(precision))
    s = f.f.settings
    assert f.init([0.1, -0.2, 9.8], 0.3) == 0
    st = f.get_state()
    iu = np.triu_indices(f.n)
    for k in range(len(iu[0])):
        st.P[k] = BOUND if iu[0][k] == iu[1][k] else 0.0
    st.gyro_bias[:] = [s.gyro_max, -s.gyro_max, s.gyro_max]
    st.gravity_lp[:] = [s.accel_max, -s.accel_max, s.accel_max]
    if accel_bias:
        st.accel_bias[:] = [s.accel_max, -s.accel_max, s.accel_max]
    assert f.set_state(st) == 0
    steps = (lambda: f.predict([-s.gyro_max, s.gyro_max, -s.gyro_max], s.dt_max),
             lambda: f.update_accel([s.accel_max, -s.accel_max, s.accel_max]), lambda: f.update_heading(3.0))
    for step in steps:
        assert f.set_state(st) == 0
        step()
        scratch = np.frombuffer(bytes(f.f.scratch), dtype=f.L.dtype)
        assert np.all(np.isfinite(scratch))


def test_save_restore_round_trip_continues_identically():
    """A restored state continues as the saved filter would; the accelerometer's spread is not part of the
    state (it is measured again within spread_tau), so the saved filter's is cleared for the comparison."""
    a = _warm()
    saved = a.get_state()
    b = CBias(BiasEkfSettings(), library=CBiasLibrary("float"))
    assert b.set_state(saved) == 0 and b.get_levelling() == 0  # at the next boot: no init, no window
    assert a.f.spread2 > 0 and a.f.gyro_spread2 > 0
    a.f.spread2 = a.f.gyro_spread2 = 0.0  # a restored filter's spreads start at 0
    a.f.accel_prev[:] = a.f.state.gravity_lp[:]  # and its previous accel sample is the saved pre-filter
    for f in (a, b):
        f.predict([0.02, 0.0, -0.05], 0.005)
        f.update_accel([0.0, 0.1, 9.81])
        f.update_heading(0.2)
    assert np.array_equal(a.q, b.q) and np.array_equal(a.bg, b.bg) and np.array_equal(a.P, b.P)


@pytest.mark.parametrize("accel_bias", [False, True])
def test_restart_keeps_the_biases_as_the_reference_does(accel_bias):
    s = BiasEkfSettings(accel_bias=accel_bias)
    c = CBias(s, library=CBiasLibrary("double"))
    r = BiasEkf(s)
    rng = np.random.default_rng(2)
    for f in (c, r):
        assert f.init([0.1, -0.2, 9.8], 0.3) == 0
    for _ in range(STEPS):
        w, a = np.array([0.01, -0.02, 0.1]) + rng.normal(0, 1e-3, 3), np.array([0.1, -0.2, 9.8]) + rng.normal(0, 0.05, 3)
        for f in (c, r):
            f.predict(w, 0.005)
            f.update_accel(a)
    bg = c.bg.copy()
    assert np.abs(bg).max() > 1e-4  # something was learnt
    assert c.restart([0.0, 0.0, 9.81], 1.0) == 0 and r.init([0.0, 0.0, 9.81], 1.0, keep_biases=True) == 0
    assert np.array_equal(c.bg, bg)
    gaps = {"q": np.abs(c.q - r.q).max(), "P": np.abs(c.P - r.P).max() / np.abs(r.P).max(),
            "v": np.abs(c.v - r.v).max() / G}
    print(f"\nrestart after {STEPS} steps, double C vs pyref: "
          + ", ".join(f"{k} {g:.1e} ({in_eps(g, STEPS):.2g} √n·ε)" for k, g in gaps.items()))
    for k, g in gaps.items():
        assert g <= double_walk(STEPS, 1.0, RESTART_CONDITION[k]), (k, g)
    assert c.counters["rest_updates"] == 0
    assert np.all(c.P[0:3, 3:] == 0)


@pytest.mark.skipif(shutil.which("gcc") is None or shutil.which("objdump") is None, reason="missing binutils")
@pytest.mark.parametrize("opt", ["-O0", "-O2", "-Os"])
def test_float_objects_have_no_double_math(tmp_path, opt):
    for src in (FIRMWARE / "bias" / "hf_bias.c", FIRMWARE / "bias" / "generated" / "float" / "hf_bias_kernels.c"):
        obj = tmp_path / (src.stem + ".o")
        subprocess.run(["gcc", "-std=c99", *STRICT_CFLAGS, "-ffp-contract=off", opt, *manifest.include_flags("bias"),
                        "-c", str(src), "-o", str(obj)], check=True, capture_output=True, text=True)
        undefined = subprocess.run(["nm", "-u", str(obj)], capture_output=True, text=True, check=True).stdout.split()
        assert not {"sqrt", "sin", "cos", "atan2", "fabs"} & set(undefined), undefined
        asm = subprocess.run(["objdump", "-d", str(obj)], capture_output=True, text=True, check=True).stdout
        assert not DOUBLE_INSTRUCTIONS.search(asm), DOUBLE_INSTRUCTIONS.search(asm).group(0)
