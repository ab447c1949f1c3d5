"""The bias-aware model's kernels (model/bias_ekf.py) where they write out what CasADi could derive: the
heading update's tangent row of H, against CasADi's Jacobian of the normalized heading (the kernel's former
form), against finite differences of the heading angle under world-frame rotations, and in the kernel's S."""
import math

import casadi as ca
import numpy as np
import pytest

from hoverfuse.model import bias_ekf
from hoverfuse.model.measurement import h_heading_full
from hoverfuse.model.quaternion import multiply


def _yaw(q):
    c = q[0] ** 2 + q[1] ** 2 - q[2] ** 2 - q[3] ** 2
    s = 2 * (q[0] * q[3] + q[1] * q[2])
    return math.atan2(s, c)


def _rotate_world(q, dtheta):
    """exp(δθ) ⊗ q."""
    a = float(np.linalg.norm(dtheta))
    e = np.r_[math.cos(a / 2), math.sin(a / 2) * dtheta / a]
    return np.array([e[0] * q[0] - e[1] * q[1] - e[2] * q[2] - e[3] * q[3],
                     e[0] * q[1] + e[1] * q[0] + e[2] * q[3] - e[3] * q[2],
                     e[0] * q[2] - e[1] * q[3] + e[2] * q[0] + e[3] * q[1],
                     e[0] * q[3] + e[1] * q[2] - e[2] * q[1] + e[3] * q[0]])


@pytest.mark.parametrize("model", ["g", "ga"])
def test_written_out_heading_row_is_the_derivative_of_the_heading(model):
    """dψ/dδθ = [−x₂c/ρ², −x₂s/ρ², 1] (docs/bias_filter.md) at random attitudes."""
    q, d = ca.SX.sym("q", 4), ca.SX.sym("d", 3)
    h = h_heading_full(q)
    t = ca.vertcat(-h[1], h[0])
    derived = ca.Function("row", [q], [ca.substitute(
        ca.jacobian(ca.mtimes(t.T, h_heading_full(q + 0.5 * multiply(ca.vertcat(0, d), q))), d), d, ca.SX.zeros(3))])
    n = bias_ekf.MODELS[model]
    kernel = bias_ekf.heading_row_kernel(model)
    P = np.eye(n)[np.triu_indices(n)]  # P = I: the kernel's S_tt is ‖H‖² + r
    rng = np.random.default_rng(11)
    for _ in range(20):
        qv = rng.normal(size=4)
        qv /= np.linalg.norm(qv)
        c = qv[0] ** 2 + qv[1] ** 2 - qv[2] ** 2 - qv[3] ** 2
        s = 2 * (qv[0] * qv[3] + qv[1] * qv[2])
        x2 = 2 * (qv[1] * qv[3] - qv[0] * qv[2])
        rho2 = c * c + s * s
        written = np.array([-x2 * c / rho2, -x2 * s / rho2, 1.0])
        assert np.allclose(np.asarray(derived(qv)).ravel(), written, rtol=0, atol=1e-12)
        eps = 1e-6
        numeric = [(_yaw(_rotate_world(qv, eps * e)) - _yaw(_rotate_world(qv, -eps * e))) / (2 * eps)
                   for e in np.eye(3)]
        assert np.allclose(numeric, written, rtol=0, atol=1e-7 * max(1.0, np.abs(written).max()))
        S = np.asarray(kernel(x=np.r_[qv, np.zeros(9), P], z=[1.0, 0.0], heading_var=0.01)["S"]).ravel()
        assert math.isclose(S[0], written @ written + 0.01, rel_tol=1e-12)
