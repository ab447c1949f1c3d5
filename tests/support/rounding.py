"""The rounding model behind the double-precision cross-checks (C built with -DHF_DOUBLE against pyref).

Both sides evaluate the same algebra in IEEE double, in a different order (the generated kernels against
numpy), so each step leaves the two states a few ε apart relative to each quantity's size. Where the filter
pulls a state back (the tilt, through every accelerometer update) the differences do not add up; where it
does not (the yaw, the biases, the slow gravity pre-filter) they random-walk. After n steps the gap is then
at most

    condition · √n · ε · scale

with ε = 2.2e-16, scale the size of the quantity (1 for a unit quaternion or a relative covariance, g for
what is made of accelerometer readings) and condition the number of ε a step adds, times the filter's
amplification of them. Each test states its condition, chosen as a round number from the gap it measures
and prints, so that the bound is 4-7x that gap (docs/measurements.md, "The double cross-checks"); a gap of
zero or one rounding gets a few ε. A wrong formula or constant moves the states by far more: a constant of
the C off by 1e-9 relative fails them, unless its term is itself below ε of what it is added to.
"""
import math

import numpy as np

EPS = float(np.finfo(np.float64).eps)


def double_walk(n_steps: int, scale: float = 1.0, condition: float = 1.0) -> float:
    """condition · √n_steps · ε · scale: the bound on a double C-against-pyref gap after n_steps."""
    return condition * math.sqrt(n_steps) * EPS * scale


def in_eps(gap: float, n_steps: int, scale: float = 1.0) -> float:
    """A measured gap in units of √n·ε·scale: the condition it shows (printed beside the bound)."""
    return gap / double_walk(n_steps, scale)
