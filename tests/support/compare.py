"""Per-step relative comparison of covariance trajectories: |ΔP_k| <= tol · max|P_ref,k| at every step k.

An absolute bound means nothing once P has shrunk below it (P = 0 would pass), and a bound relative to the
whole run's largest entry lets the late, small steps go unchecked; so each step is scaled by its own size.
"""
import numpy as np


def relative_gaps(got, ref):
    """max_ij |got_k - ref_k| / max_ij |ref_k| for each step k (arrays of shape (n, ...))."""
    got, ref = np.asarray(got, dtype=np.float64), np.asarray(ref, dtype=np.float64)
    n = len(ref)
    scale = np.abs(ref.reshape(n, -1)).max(axis=1)
    assert np.all(scale > 0), "a reference covariance is zero"
    return np.abs((got - ref).reshape(n, -1)).max(axis=1) / scale


def assert_relative(got, ref, tol, what):
    gaps = relative_gaps(got, ref)
    k = int(np.argmax(gaps))
    assert gaps[k] <= tol, f"{what}: step {k} differs by {gaps[k]:.2e} of max|ref| (bound {tol:.0e})"
    return gaps
