"""The bias-aware filter (issue 11) as whole-step symbolic kernels; docs/bias_filter.md derives them.

State vector x (the runtime's HfBiasState, one array so a kernel takes it as one pointer):
    q (4) | b_g (3, rad/s) | v (3, m/s², the gravity pre-filter, body frame) | b_a (3, m/s²) | P (upper)
P is the covariance of the error state x̃ = [δθ, δb_g(, δb_a)], q_true = exp(δθ) ⊗ q with δθ a world-frame
rotation vector, stored as its upper triangle row by row: n = 6 (model "g": b_a stays 0 and is carried
through) or n = 9 (model "ga").

- predict: ω = ω_m − b_g; δq = normalize([1 − |ω|²Δt²/12, ωΔt/2]) (angle exact to O(|ω|Δt)⁵, no
  trigonometry); q⁻ = normalize(q ⊗ δq); v⁻ = R(δq)ᵀ v; P⁻ = F P Fᵀ + Q with
  F = [[I, −R(q)Δt, 0], [0, a_g I, 0], [0, 0, a_a I]], a = 1 − Δt c, c = σ_rw²/(2σ_b0²) (Gauss–Markov
  biases whose stationary σ is the prior σ_b0), Q = diag(σω² Δt² I, σ_rw,g² Δt I, σ_rw,a² Δt I).
- accel: v⁺ = v + α (a − b_a − v), α = Δt/(τ + Δt); z = v⁺ + b_a, h = R(q)ᵀ g e_z + b_a,
  H = [g R(q)ᵀ [e_z]×, 0, I]; R = σa² (1 + (‖v⁺‖ − g)²/σ_dyn²) I (a sustained acceleration the pre-filter
  did not average out weakens it); d² = ‖a − b_a − v⁺‖² is an output for the runtime's dynamic flag.
  Computed in world axes for model g, in body axes for ga (accel_kernel). A Schmidt consider update of the
  gyro bias about the world vertical (w = [0, R(q)ᵀ e_z, 0]): no correction along w, P⁺ the Joseph form of
  that gain (one rank-one term).
- heading: z = [cos ψ, sin ψ], h = [c, s]/‖(c, s)‖, H = ∂h(q + ½ [0, δθ] ⊗ q)/∂δθ. Computed along and
  across h (heading_measurement), one informative component (heading_row_kernel, then row_kernel
  and inject_kernel).
- zero rate (at rest): z = ω_m, h = b_g, H = [0, I, 0], one component at a time (row_kernel on the
  runtime's gathered column of P, then inject_kernel).
Every update is the sequential Eq. 34–36 of ``ekf.ekf_update_sequential`` in the error coordinates, then
q⁺ = normalize(q + ½ [0, δθ] ⊗ q), b⁺ = b + δb.
"""
import casadi as ca

from .ekf import _function, ekf_update_sequential, innovation_covariance, n_upper, symmetric_from_upper, upper
from .measurement import yaw_components
from .quaternion import from_half_angles, multiply, normalize, rotation_scaled

MODELS = {"g": 6, "ga": 9}
STATE = 13  # q, b_g, v, b_a ahead of P in x


def _parts(x, n):
    return x[0:4], x[4:7], x[7:10], x[10:13], symmetric_from_upper(x[STATE:STATE + n_upper(n)], n)


def _pack(q, bg, v, ba, P):
    return ca.vertcat(q, bg, v, ba, upper(P))


def _skew(v):
    return ca.vertcat(ca.horzcat(0, -v[2], v[1]), ca.horzcat(v[2], 0, -v[0]), ca.horzcat(-v[1], v[0], 0))


def increment(w, dt):
    """The body-frame increment [1 − φ²/3, φu] (φu = ωΔt/2), unnormalized, and its squared norm."""
    h = 0.5 * dt * w
    hh = ca.sumsqr(h)
    p0 = 1 - hh / 3
    return ca.vertcat(p0, h), p0 * p0 + hh


def _cross(a, b):
    return ca.vertcat(a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def rotate_back(p, pp, v):
    """R(p)ᵀ v for a quaternion p = (w, u) of squared norm pp, without R: v + (2/pp)(u × (u × v) − w u × v)
    (the rotation by the conjugate; 30 operations instead of R's 31 and the product's 15)."""
    u = p[1:4]
    uv = _cross(u, v)
    return v + (2 / pp) * (_cross(u, uv) - p[0] * uv)


def _inject(x, n, delta, P_new):
    q, bg, v, ba, _ = _parts(x, n)
    dq = multiply(ca.vertcat(0, 0.5 * delta[0:3]), q)
    ba_new = ba + delta[6:9] if n == 9 else ba
    return _pack(normalize(q + dq), bg + delta[3:6], v, ba_new, P_new)


def vertical_gyro_bias(q, n):
    """The error-state direction [0, R(q)ᵀ e_z, 0] (unit for a unit q): the gyro bias about the world
    vertical, which gravity cannot see, so the gravity update considers it instead of estimating it."""
    w = ca.SX.zeros(n, 1)
    w[3:6] = rotation_scaled(q)[2, :].T
    return w


def update_sequential_factored(P, y, H, r, consider=None):
    """``ekf.ekf_update_sequential`` with each component's reduction c cᵀ/s written m mᵀ, m = c/√s (and
    δ = Σ m μ, μ = ν/√s): the same δ, P⁺, S and NIS in exact arithmetic, but P⁺ = P − Σ m_i m_iᵀ needs the
    m's alone (n values a component) where the gain form needs both c and the gain c/s, so the kernel keeps
    them in registers (the accel update of the 9-state model: 54 values against 27)."""
    m_rows, n = H.shape
    delta, Pi = ca.SX.zeros(n, 1), P
    inv_s, nu, cross = [], [], {}
    nis = kept = 0
    for i in range(m_rows):
        c = ca.mtimes(Pi, H[i, :].T)
        for j in range(i, m_rows):
            cross[(j, i)] = ca.mtimes(H[j, :], c)
        root = 1 / ca.sqrt(cross[(i, i)] + r)
        inv_s.append(root * root)
        m = c * root
        nu.append(y[i] - sum(cross[(i, j)] * inv_s[j] * nu[j] for j in range(i)))
        mu = nu[i] * root
        if consider is not None:
            kept = kept + ca.mtimes(consider.T, m) ** 2
        delta = delta + m * mu
        nis = nis + mu * mu
        Pi = symmetric_from_upper(upper(Pi - ca.mtimes(m, m.T)), n)
    if consider is not None:
        delta = delta - consider * ca.mtimes(consider.T, delta)
        Pi = symmetric_from_upper(upper(Pi + ca.mtimes(kept * consider, consider.T)), n)
    return delta, Pi, innovation_covariance(cross, inv_s, r, m_rows), nis


def _update(name, x, n, y, H, r, inputs, extra=(), v_new=None, consider=None):
    P = _parts(x, n)[4]
    # the factored form where the gain form's 2n values a component would spill (n = 9; for n = 6 it costs)
    sequential = update_sequential_factored if n == 9 else ekf_update_sequential
    delta, P_new, S, nis = sequential(P, y, H, r, consider)
    x_new = _inject(x, n, delta, P_new)
    if v_new is not None:
        x_new = ca.vertcat(x_new[0:7], v_new, x_new[10:])
    return _function(name, [("x", x)] + inputs,
                     [("x_out", x_new), ("innovation", y), ("S", upper(S)), ("nis", nis)] + list(extra))


def init_kernel(model):
    n = MODELS[model]
    half, acc, var = ca.SX.sym("half_cs", 6), ca.SX.sym("acc", 3), ca.SX.sym("var", 4)
    q = from_half_angles(*[half[i] for i in range(6)])
    diag = [var[0], var[0], var[1]] + [var[2]] * 3 + ([var[3]] * 3 if n == 9 else [])
    x = _pack(q, ca.SX.zeros(3), acc, ca.SX.zeros(3), ca.diag(ca.vertcat(*diag)))
    return _function(f"bias_init_{model}", [("half_cs", half), ("acc", acc), ("var", var)], [("x_out", x)])


def predict_kernel(model):
    n = MODELS[model]
    x, w_m, dt = ca.SX.sym("x", STATE + n_upper(n)), ca.SX.sym("gyro", 3), ca.SX.sym("dt")
    gyro_var, noise = ca.SX.sym("gyro_var"), ca.SX.sym("noise", 4)  # σ_rw,g², c_g, σ_rw,a², c_a
    q, bg, v, ba, P = _parts(x, n)
    dq, dqq = increment(w_m - bg, dt)  # normalized with q⁻: normalize(q ⊗ dq) is the same for any scale of dq
    q_out = normalize(multiply(q, dq))
    v_out = rotate_back(dq, dqq, v)
    R = rotation_scaled(q)  # q is unit
    a_g, a_a = 1 - dt * noise[1], 1 - dt * noise[3]
    # F P Fᵀ by blocks, F = [[I, −RΔt, 0], [0, a_g I, 0], [0, 0, a_a I]]: with N = P_θb − Δt R P_bb,
    # P_θθ⁺ = P_θθ − Δt (R P_θbᵀ + N Rᵀ), P_θb⁺ = a_g N, P_bb⁺ = a_g² P_bb (+ the b_a blocks alike)
    A, B, C = P[0:3, 0:3], P[0:3, 3:6], P[3:6, 3:6]
    N = B - dt * ca.mtimes(R, C)
    A_out = A - dt * (ca.mtimes(R, B.T) + ca.mtimes(N, R.T)) + gyro_var * dt * dt * ca.SX.eye(3)
    blocks = [[A_out, a_g * N], [None, a_g * a_g * C + noise[0] * dt * ca.SX.eye(3)]]
    if n == 9:
        D, E, G = P[0:3, 6:9], P[3:6, 6:9], P[6:9, 6:9]
        blocks[0].append(a_a * (D - dt * ca.mtimes(R, E)))
        blocks[1].append(a_g * a_a * E)
        blocks.append([None, None, a_a * a_a * G + noise[2] * dt * ca.SX.eye(3)])
    P_out = ca.SX.zeros(n, n)
    for i, row in enumerate(blocks):
        for j, blk in enumerate(row):
            if blk is not None:
                P_out[3 * i:3 * i + 3, 3 * j:3 * j + 3] = blk
    P_out = P_out + ca.triu(P_out, False).T  # only the upper triangle is stored
    return _function(f"bias_predict_{model}", [("x", x), ("gyro", w_m), ("dt", dt), ("gyro_var", gyro_var),
                                               ("noise", noise)],
                     [("x_out", _pack(q_out, bg, v_out, ba, P_out))])


def accel_kernel(model):
    """The gravity update, for the gyro-bias model in world axes: with R = σ² I isotropic, rotating y and H by
    R(q) changes neither K y nor P⁺ nor the NIS, and there H_θ = g [e_z]× has one entry per row (the
    vertical row none), so the sequential update costs a fraction of the body-frame one. With b_a the
    world-frame H_ba = R is dense and the body frame is cheaper (H_ba = I). The innovation and S are in the
    axes of the update: world for model g, body for ga."""
    n = MODELS[model]
    x, acc, par = ca.SX.sym("x", STATE + n_upper(n)), ca.SX.sym("acc", 3), ca.SX.sym("par", 4)
    accel_var, alpha, g, inv_dyn_var = par[0], par[1], par[2], par[3]  # σa², Δt/(τ+Δt), g, 1/σ_dyn²
    q, _, v, ba, _ = _parts(x, n)
    a_c = acc - ba
    v_new = v + alpha * (a_c - v)
    dyn2 = ca.sumsqr(a_c - v_new)
    R = rotation_scaled(q)  # q is unit
    H = ca.SX.zeros(3, n)
    if n == 9:  # body axes: H = [g Rᵀ [e_z]×, 0, I] has 3 entries a row, world axes [g [e_z]×, 0, R] 4, 4, 3
        y = v_new - g * R[2, :].T  # z − h: the b_a in z = v + b_a and h cancel
        for i in range(3):
            H[i, 0], H[i, 1], H[i, 6 + i] = g * R[1, i], -g * R[0, i], 1
    else:  # world axes: H_θ = g [e_z]× has one entry a row (the vertical row none)
        y = ca.mtimes(R, v_new) - ca.vertcat(0, 0, g)  # R (z − h)
        H[0, 1], H[1, 0] = -g, g  # R · g Rᵀ [e_z]× = g [e_z]×
    sustained = ca.norm_2(v_new) - g  # what the pre-filter did not average out
    return _update(f"bias_accel_{model}", x, n, y, H, accel_var * (1 + sustained * sustained * inv_dyn_var),
                   [("acc", acc), ("par", par)], extra=[("dyn2", dyn2)], v_new=v_new,
                   consider=vertical_gyro_bias(q, n))


def heading_measurement(model, x, z):
    """y and H of the heading update along and across the predicted [cos ψ, sin ψ] = h: R = σ² I is isotropic, so this
    rotation of y and H changes neither the update nor the NIS; the radial row of H is 0 (h·(I − hhᵀ) = 0),
    leaving one informative component. The innovation and S are in these (tangent, radial) axes.

    The tangent row is ∂ψ/∂δθ, written out: with x = R(q) e_x (c = x₀, s = x₁, ψ = atan2(s, c)) and
    δx = δθ × x, δψ = (c δs − s δc)/ρ² = δθ_z − (x₂/ρ²)(c δθ_x + s δθ_y), ρ² = c² + s² (CasADi's Jacobian
    of the normalized h is the same row in 1.5× the operations)."""
    n = MODELS[model]
    q = x[0:4]
    c, s = yaw_components(q)
    x2 = rotation_scaled(q)[2, 0]
    rho2 = c * c + s * s
    h = ca.vertcat(c, s) / ca.sqrt(rho2)
    t = ca.vertcat(-h[1], h[0])
    tilt = x2 / rho2
    H = ca.SX.zeros(2, n)
    H[0, 0], H[0, 1], H[0, 2] = -tilt * c, -tilt * s, 1
    y = ca.vertcat(ca.mtimes(t.T, z - h), ca.mtimes(h.T, z - h))
    return y, H


def heading_row_kernel(model):
    """The heading update's one informative component for row_kernel (then inject_kernel): c = P H₀ᵀ, H₀ c and
    ν = y₀ of the tangent row, and the update's innovation, S and NIS (ekf_update_sequential's: the radial
    row of H is 0, so it moves nothing and adds y₁²/r to the NIS)."""
    n = MODELS[model]
    x, z, heading_var = ca.SX.sym("x", STATE + n_upper(n)), ca.SX.sym("z", 2), ca.SX.sym("heading_var")
    y, H = heading_measurement(model, x, z)
    P = _parts(x, n)[4]
    c = ca.mtimes(P, H[0, :].T)
    _, _, S, nis = ekf_update_sequential(P, y, H, heading_var)
    return _function(f"bias_heading_row_{model}", [("x", x), ("z", z), ("heading_var", heading_var)],
                     [("c", c), ("ck", ca.mtimes(H[0, :], c)), ("nu", y[0]), ("innovation", y), ("S", upper(S)),
                      ("nis", nis)])


def row_kernel(model):
    """One scalar component of a sequential update (``ekf_update_sequential``) whose c = P H_iᵀ and H_i c the
    caller has: s = H_i c + r, gain = c/s, P⁺ = P − gain cᵀ, δ⁺ = δ + gain ν. The zero-rate update runs it per
    component (H_i = e_k, k = 3 + i: c is column k of the current P, which the runtime gathers from the
    upper triangle, and ν = y_i − δ_k, the part of y_i the earlier components explained, Σ_{j<i} (H_i c_j / s_j)
    ν_j, being δ_k), the heading update once (heading_row_kernel)."""
    n = MODELS[model]
    P, c, ck = ca.SX.sym("P", n_upper(n)), ca.SX.sym("c", n), ca.SX.sym("ck")
    r, nu, delta = ca.SX.sym("r"), ca.SX.sym("nu"), ca.SX.sym("delta", n)
    gain = c * (1 / (ck + r))
    P_new = upper(symmetric_from_upper(P, n) - ca.mtimes(gain, c.T))
    return _function(f"bias_row_{model}", [("P", P), ("c", c), ("ck", ck), ("r", r), ("nu", nu), ("delta", delta)],
                     [("P_out", P_new), ("delta_out", delta + gain * nu)])


def inject_kernel(model):
    """A correction δ (row_kernel's sum) applied: q⁺ = normalize(q + ½ [0, δθ] ⊗ q), b⁺ = b + δb (the first
    STATE words of x; P is the rows' result)."""
    n = MODELS[model]
    x, delta = ca.SX.sym("x", STATE + n_upper(n)), ca.SX.sym("delta", n)
    return _function(f"bias_inject_{model}", [("x", x), ("delta", delta)],
                     [("x_out", _inject(x, n, delta, _parts(x, n)[4])[0:STATE])])


def pivots_kernel(model):
    """The LDLᵀ pivots of P, straight-line, for the runtime's health test of every step's result (the
    variance of error i not explained by errors 0..i−1; all positive iff P is positive definite)."""
    n = MODELS[model]
    x = ca.SX.sym("x", STATE + n_upper(n))
    A = [[None] * n for _ in range(n)]
    P = _parts(x, n)[4]
    for i in range(n):
        for j in range(i, n):
            A[i][j] = P[i, j]
    d = []
    for k in range(n):
        d.append(A[k][k])
        for i in range(k + 1, n):
            l_ki = A[k][i] / A[k][k]
            for j in range(i, n):
                A[i][j] = A[i][j] - l_ki * A[k][j]
    return _function(f"bias_pivots_{model}", [("x", x)], [("pivots", ca.vertcat(*d))])


def bias_kernels(model="g"):
    """The kernels of one model: init, predict, rate_row, inject, accel, heading, pivots. At rest the runtime
    runs the zero-rate update (rate_row per component, then inject) before predict, into scratch buffers of
    its struct (one whole zero-rate kernel was 1,054 B of text for the gyro-bias model, 1,930 B with b_a)."""
    if model not in MODELS:
        raise ValueError(f"model must be one of {sorted(MODELS)}")
    return [init_kernel(model), predict_kernel(model), row_kernel(model), inject_kernel(model),
            accel_kernel(model), heading_row_kernel(model), pivots_kernel(model)]
