"""The process model: gyro rates integrated through the quaternion kinematics (Section 4.1)."""
import casadi as ca

from .quaternion import multiply, tangent_basis

# Below this θ² = (|ω|Δt/2)² the exact transition uses its Taylor series: sin(θ)/θ is 0/0 at θ = 0,
# and the series is exact to double precision there (next term θ⁶/5040 < 1e-30).
_SERIES_BELOW = 1e-10


def increment_linear(w, dt):
    """[1, ½ Δt ω]: F = I + ½ Ω(ω) Δt (Eq. 21 / Eq. 24) is right multiplication by it, first order in |ω|Δt."""
    return ca.vertcat(1, 0.5 * dt * w)


def increment_exact(w, dt):
    """[cos θ, sin(θ)/|ω| ω], θ = |ω|Δt/2, the increment of Eq. 20, written in θ² so it is smooth at ω = 0."""
    theta2 = ca.sumsqr(w) * dt * dt / 4
    theta = ca.sqrt(ca.fmax(theta2, _SERIES_BELOW))
    small = theta2 < _SERIES_BELOW
    cos_t = ca.if_else(small, 1 - theta2 / 2 + theta2 * theta2 / 24, ca.cos(theta))
    sinc_t = ca.if_else(small, 1 - theta2 / 6 + theta2 * theta2 / 120, ca.sin(theta) / theta)
    return ca.vertcat(cos_t, (0.5 * dt * sinc_t) * w)


TRANSITIONS = {"linear": increment_linear, "exact": increment_exact}


def predict_state(q, w, dt, transition="linear"):
    """q⁻ = F(ω, Δt) q (Eq. 32). Ω(ω) q = q ⊗ [0, ω], so F is right multiplication by the increment δ."""
    return multiply(q, TRANSITIONS[transition](w, dt))


def noise_jacobian(q, w, dt, transition="linear"):
    """G = ∂(F(ω) q)/∂ω (4×3): how a rate error moves the predicted q."""
    return ca.jacobian(predict_state(q, w, dt, transition), w)


def process_noise(q, w, dt, gyro_var, transition="linear"):
    """Q = G Σω Gᵀ with G = ∂(F(ω) q)/∂ω and Σω = σω² I₃ (4×4).

    The paper only names Q_k; this is the gyro's white noise pushed through the kinematics. σω² is the
    per-sample variance of the rate; for a noise density n (rad/s/√Hz, EuRoC convention) it is n²/Δt.
    """
    G = noise_jacobian(q, w, dt, transition)
    return gyro_var * ca.mtimes(G, G.T)


def tangent_process_noise(q, q_out, w, dt, gyro_var, transition="linear"):
    """E(q_out)ᵀ Q E(q_out) (3×3): Q in the world-frame error coordinates at the unit q_out.

    For the linear F, G = ½ Δt Ξ(q) and Ξ Ξᵀ = ‖q‖² I − q qᵀ ([q Ξ(q)] is left multiplication by q,
    orthogonal rows of norm ‖q‖), so with u = E(q_out)ᵀ q and E(q_out)ᵀ E(q_out) = I it is
    σω² (Δt/2)² (‖q‖² I − u uᵀ): a dozen products instead of two matrix products.
    """
    E = tangent_basis(q_out)
    if transition == "linear":
        u = ca.mtimes(E.T, q)
        h = 0.5 * dt
        return (gyro_var * h * h) * (ca.sumsqr(q) * ca.SX.eye(3) - ca.mtimes(u, u.T))
    B = ca.mtimes(E.T, noise_jacobian(q, w, dt, transition))
    return gyro_var * ca.mtimes(B, B.T)
