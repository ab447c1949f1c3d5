"""Gating in C and in pyref: the same status at every call and the same state, on a hover with injected
dynamic accelerations (skipped by the norm gate or rejected by the innovation gate) and heading outliers."""
import numpy as np
import pytest

from hoverfuse.firmware_c.binding import CEkf
from hoverfuse.pyref.reference.ekf import Ekf, EkfSettings
from support.compare import assert_relative, relative_gaps
from support.ekf_runs import (FLOAT_COV_TOL, FLOAT_TOL, GATED, double_cov_tol, double_tol, gated_sequence,
                              sigma_of)
from support.rounding import in_eps

OK, SKIPPED, REJECTED = 0, 8, 9


def run_calls(f, gyro, acc, dt, yaw, acc0, yaw0):
    """Every call's status, and q, P and Σ after every sample."""
    statuses = [int(f.init(acc0, yaw0))]
    q, P, S = np.empty((len(dt), 4)), np.empty((len(dt), 4, 4)), np.empty((len(dt), 3, 3))
    for k in range(len(dt)):
        statuses.append(int(f.predict(gyro[k], float(dt[k]))))
        statuses.append(int(f.update_accel(acc[k])))
        if not np.isnan(yaw[k]):
            statuses.append(int(f.update_heading(float(yaw[k]))))
        q[k], P[k], S[k] = f.q, f.P, sigma_of(f)
    return np.array(statuses), q, P, S


@pytest.fixture(scope="module")
def runs(clib_float, clib_double):
    seq = gated_sequence()
    settings = EkfSettings(**GATED)
    ref = run_calls(Ekf(settings), *seq)
    dbl = run_calls(CEkf(settings, library=clib_double), *seq)
    flt = run_calls(CEkf(settings, library=clib_float), *seq)
    return seq, ref, dbl, flt


def test_the_sequence_exercises_every_gate(runs):
    _, (st, _, _, _), _, _ = runs
    counts = {s: int(np.sum(st == s)) for s in (OK, SKIPPED, REJECTED)}
    assert counts[SKIPPED] >= 100 and counts[REJECTED] >= 20, counts
    assert set(st) == {OK, SKIPPED, REJECTED}


@pytest.mark.parametrize("which", ["double", "float"])
def test_c_and_pyref_agree_on_every_status_and_state(runs, which):
    """q absolutely; P and Σ relative to each step's size (tests/support/compare.py; tolerances:
    tests/support/ekf_runs.py)."""
    _, (st_ref, q_ref, P_ref, S_ref), dbl, flt = runs
    st, q, P, S = dbl if which == "double" else flt
    n = len(q_ref)
    tol, cov_tol = ((double_tol(n, "gated"), double_cov_tol(n, "gated")) if which == "double"
                    else (FLOAT_TOL, FLOAT_COV_TOL["gated"]))
    np.testing.assert_array_equal(st, st_ref)
    dq, gP, gS = np.abs(q - q_ref).max(), relative_gaps(P, P_ref).max(), relative_gaps(S, S_ref).max()
    cond = (lambda g: f" ({in_eps(g, n):.2g} √n·ε)") if which == "double" else (lambda g: "")
    print(f"\ngated {which} C vs pyref, {n} steps: max|dq| {dq:.1e}{cond(dq)}, relative dP {gP:.1e}{cond(gP)}, "
          f"dΣ {gS:.1e}{cond(gS)}")
    assert dq <= tol
    assert_relative(P, P_ref, cov_tol, f"{which} P")
    assert_relative(S, S_ref, cov_tol, f"{which} Σ")


def test_counters_match_pyref(clib_double):
    gyro, acc, dt, yaw, acc0, yaw0 = gated_sequence(1500, seed=4)
    settings = EkfSettings(**GATED)
    ref, c = Ekf(settings), CEkf(settings, library=clib_double)
    run_calls(ref, gyro, acc, dt, yaw, acc0, yaw0)
    run_calls(c, gyro, acc, dt, yaw, acc0, yaw0)
    assert c.counters == (ref.n_accel_skipped_dynamic, ref.n_accel_rejected_gate, ref.n_heading_rejected_gate)
    assert min(c.counters) > 0


def test_batch_equals_single_calls(clib_float):
    """hf_ekf_run_batch is the same calls in a C loop: identical bits, first non-OK status per sample."""
    seq = gated_sequence(1000, seed=2)
    gyro, acc, dt, yaw, acc0, yaw0 = seq
    settings = EkfSettings(**GATED)
    one, batch = CEkf(settings, library=clib_float), CEkf(settings, library=clib_float)
    assert batch.init(acc0, yaw0) == OK
    q_b, st_b, P_b = batch.run_batch(gyro, acc, dt, yaw, with_P=True)
    assert one.init(acc0, yaw0) == OK
    for k in range(len(dt)):
        s = [one.predict(gyro[k], float(dt[k])), one.update_accel(acc[k])]
        if not np.isnan(yaw[k]):
            s.append(one.update_heading(float(yaw[k])))
        assert st_b[k] == next((x for x in s if x != OK), OK)
        np.testing.assert_array_equal(q_b[k], one.q.astype(np.float32))
    assert batch.state_bytes() == one.state_bytes()
    assert np.any(st_b == SKIPPED) and np.any(st_b == REJECTED)
