"""The visual yaw chain's anchor: the filter's yaw error when the chain started, removed from each heading
as the gyro bias becomes known, and its remaining variance added to the fused yaw's σ in estimates.csv.

The visual yaw is relative: its chain starts at the filter's yaw on the frame it starts on (the initial-yaw
contract, docs/firmware.md). Every heading is therefore off by the filter's yaw error at that moment, the
anchor offset c, and no heading alone can tell. Fused as absolute, the filter's yaw σ shrinks to the
visual's while c stays: 3-6 mrad against a σ of 1.5 mrad in a vibrating hover whose first keyframe waits
1.6 s for the tilt. The derivation: docs/bias_filter.md, "The visual chain's anchor".

Between init (where the initial yaw defines the world frame) and the anchor, Δt later, the yaw error grew by
the vertical gyro bias the filter did not know, c = Δt u·(b_g − b̂_a) + w, with u the world vertical in the
body frame, b̂_a the filter's bias then and w the gyro's white noise (variance n_g² Δt). Once the headings
have taught the filter b_g, the offset is known: each later heading is fused as z − Δt u·(b̂ − b̂_a), and
what stays of c has the variance V = Δt² uᵀ P_bg u + n_g² Δt, which shrinks as b_g is learnt. The paper's
4-state filter has no bias state: nothing is removed and V is the growth of its yaw variance to the anchor;
nor is it when the body turned before the chain started (STILL_TURN): the offset is then not the bias's alone.
V is independent of the errors the filter's own covariance describes after the anchor (approximately: the
bias error is shared), so the reported covariance is the filter's plus V on the world z; the filter's P is
unchanged.
"""
from __future__ import annotations

import math

import numpy as np

from hoverfuse.pyref.app import outputs
from hoverfuse.pyref.reference import quaternion as quat

SIGMA_Z, RHO_XZ, RHO_YZ = (outputs.EXTRA_COLUMNS.index(c) for c in ("sigma_z", "rho_xz", "rho_yz"))


# the offset is removed once its variance left is this fraction of its variance at the start (σ / 10)
KNOWN = 0.01
# rad: removed only if the yaw turned less than this before the chain started. The offset is then the bias's;
# in a turn the tilt and b̂'s own errors, times Δt, are not (the aggressive scenario's start, turning at
# 1 rad/s: removing it took seed 0's fused yaw max from 0.035 to 0.070 rad)
STILL_TURN = 0.1


def _world_z_variance(f) -> float:
    return outputs.extra_columns(f)[SIGMA_Z] ** 2


class YawAnchor:
    """One run's anchor: :meth:`at_init` when the fused filter starts, :meth:`start` when the visual chain
    does, :meth:`heading` for every heading the filter is given, :meth:`widen` on its estimates.csv columns."""

    def __init__(self, gyro_noise_density: float):
        self.gyro_noise = gyro_noise_density
        self.init_var, self.init_yaw = math.nan, 0.0
        self.t_init_ns = None
        self.dt = 0.0          # s from init to the chain's start
        self.u = None          # the body frame's world vertical then (bias models)
        self.b_anchor = 0.0    # u·b̂ then
        self.growth = 0.0      # the filter's world-z variance grown until then
        self.offset = None     # the offset removed, once known (bias models)
        self.notes = []        # (sample, V) at each heading

    def at_init(self, f, t_ns: int) -> None:
        self.init_var, self.t_init_ns, self.init_yaw = _world_z_variance(f), t_ns, float(f.euler[2])

    def start(self, f, t_ns: int) -> None:
        """The chain starts now, at the fused filter's yaw (f None or not initialized: the initial yaw)."""
        if f is None or self.t_init_ns is None:
            return  # c = 0: the initial yaw is the world's
        self.dt = max(0.0, (t_ns - self.t_init_ns) * 1e-9)
        self.growth = max(0.0, _world_z_variance(f) - self.init_var)
        bias = getattr(getattr(f, "impl", None), "bg", None)
        turned = abs(math.remainder(float(f.euler[2]) - self.init_yaw, 2 * math.pi))
        if bias is not None and turned <= STILL_TURN:
            self.u = quat.to_rotation_matrix(f.q)[2, :]  # Rᵀ e_z
            self.b_anchor = float(self.u @ np.asarray(bias))

    def heading(self, f, k: int, yaw: float) -> float:
        """The heading `yaw` fused at sample k, with the anchor offset removed once it is known."""
        if self.u is not None and self.offset is None:
            P_bg = np.asarray(f.impl.P)[3:6, 3:6]
            left = self.dt ** 2 * float(self.u @ P_bg @ self.u) + self.gyro_noise ** 2 * self.dt
            if left <= KNOWN * self.growth:  # fixed from now on: a moving offset would feed b̂ back into z
                self.offset = self.dt * (float(self.u @ np.asarray(f.impl.bg)) - self.b_anchor)
                self.growth = left
        self.notes.append((k, self.growth))
        return yaw - (self.offset or 0.0)

    def widen(self, extra: np.ndarray) -> float:
        """Add each row's V (the last heading's at or before it) to the world-z variance of the rows from the
        first heading on, in place; ρ_xz, ρ_yz rescaled so the cross-covariances stay. Returns the first V's
        σ (0 without a heading)."""
        if not self.notes:
            return 0.0
        ks = np.array([k for k, _ in self.notes])
        vs = np.array([v for _, v in self.notes])
        rows = np.arange(ks[0], len(extra))
        var = vs[np.searchsorted(ks, rows, side="right") - 1]
        sigma = extra[rows, SIGMA_Z]
        widened = np.sqrt(sigma * sigma + var)
        for col in (RHO_XZ, RHO_YZ):
            extra[rows, col] *= sigma / widened  # ρ σ_i σ_z stays
        extra[rows, SIGMA_Z] = widened
        return math.sqrt(vs[0])
