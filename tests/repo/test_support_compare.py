"""The per-step relative covariance comparison (tests/support/compare.py) sees what an absolute bound missed."""
import numpy as np
import pytest

from support.compare import assert_relative, relative_gaps


def _shrinking_covariances():
    """A run whose P shrinks from 1e-2 to 1e-8, as a filter's does once it has converged."""
    rng = np.random.default_rng(3)
    A = rng.normal(size=(50, 3, 3))
    return (A @ A.transpose(0, 2, 1) + np.eye(3)) * np.logspace(-2, -8, 50)[:, None, None]


def test_zero_and_late_errors_fail_where_an_absolute_1e_5_passed():
    ref = _shrinking_covariances()
    zero = np.zeros_like(ref)
    late = ref.copy()
    late[-1] *= 1.01  # 1 % off on the last, smallest step
    assert np.abs(zero[35:] - ref[35:]).max() < 1e-5  # an absolute 1e-5 passes both from step 35 on
    assert relative_gaps(zero, ref).min() == pytest.approx(1.0)
    with pytest.raises(AssertionError, match="step 49"):
        assert_relative(late, ref, 1e-3, "P")
    assert_relative(ref * (1 + 1e-12), ref, 1e-10, "P")
