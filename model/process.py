"""The process model: gyro rates integrated through the quaternion kinematics (Section 4.1)."""
import casadi as ca

from .quaternion import omega

# Below this θ² = (|ω|Δt/2)² the exact transition uses its Taylor series: sin(θ)/θ is 0/0 at θ = 0,
# and the series is exact to double precision there (next term θ⁶/5040 < 1e-30).
_SERIES_BELOW = 1e-10


def transition_linear(w, dt):
    """F = I + ½ Ω(ω) Δt (Eq. 21 / Eq. 24): first order in |ω|Δt, the paper's choice."""
    return ca.SX.eye(4) + 0.5 * dt * omega(w)


def transition_exact(w, dt):
    """F = cos(θ) I + sin(θ)/|ω| Ω(ω), θ = |ω|Δt/2 (Eq. 20), written in θ² so it is smooth at ω = 0."""
    theta2 = ca.sumsqr(w) * dt * dt / 4
    theta = ca.sqrt(ca.fmax(theta2, _SERIES_BELOW))
    small = theta2 < _SERIES_BELOW
    cos_t = ca.if_else(small, 1 - theta2 / 2 + theta2 * theta2 / 24, ca.cos(theta))
    sinc_t = ca.if_else(small, 1 - theta2 / 6 + theta2 * theta2 / 120, ca.sin(theta) / theta)
    return cos_t * ca.SX.eye(4) + (0.5 * dt * sinc_t) * omega(w)


TRANSITIONS = {"linear": transition_linear, "exact": transition_exact}


def predict_state(q, w, dt, transition="linear"):
    """q⁻ = F(ω, Δt) q (Eq. 32)."""
    return ca.mtimes(TRANSITIONS[transition](w, dt), q)


def process_noise(q, w, dt, gyro_var, transition="linear"):
    """Q = G Σω Gᵀ with G = ∂(F(ω) q)/∂ω and Σω = σω² I₃.

    The paper only names Q_k; this is the gyro's white noise pushed through the kinematics. σω² is the
    per-sample variance of the rate; for a noise density n (rad/s/√Hz, EuRoC convention) it is n²/Δt.
    For the linear F, G = ½ Δt Ξ(q), and since [q Ξ(q)] is the matrix of left multiplication by q
    (whose rows and columns are orthogonal with norm ‖q‖), Ξ Ξᵀ = ‖q‖² I − q qᵀ: 10 products instead
    of the 30 of G Gᵀ, identical for every q.
    """
    if transition == "linear":
        h = 0.5 * dt
        return (gyro_var * h * h) * (ca.sumsqr(q) * ca.SX.eye(4) - ca.mtimes(q, q.T))
    G = ca.jacobian(predict_state(q, w, dt, transition), w)
    return gyro_var * ca.mtimes(G, G.T)
