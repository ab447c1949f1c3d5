"""The files `hoverfuse run` writes (:func:`write_run`): fused.tum, imu_only.tum, estimates*.csv, visual_yaw.csv.

This module owns estimates.csv's columns, the bias models' included (EXTRA_COLUMNS: biases, σ and ρ of
the attitude error, rest flag), and how a covariance becomes its σ and ρ columns. The columns are an
interface: a new column goes after the existing ones, added here and in the record the track gives
:func:`write_estimates`.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from hoverfuse.pyref.datasets import tum
from hoverfuse.pyref.reference.ekf import Ekf, error_covariance

# (column names, key of the track's record), in file order; statuses come last
ESTIMATE_COLUMNS = (
    (("q0", "q1", "q2", "q3"), "q"),
    (("roll", "pitch", "yaw"), "euler"),
    (("P00", "P11", "P22", "P33"), "P_diag"),
    (("innov_ax", "innov_ay", "innov_az", "nis_a"), "innov_a"),
    (("innov_hc", "innov_hs", "nis_h"), "innov_h"),
)
STATUS_COLUMNS = ("status_predict", "status_accel", "status_heading")
# after the statuses: biases, σ of the rotation-vector error, rest flag, then the correlations ρ of that
# error (rho_xy, rho_xz, rho_yz: its full covariance D ρ D, for evaluate's NEES)
EXTRA_COLUMNS = ("bg_x", "bg_y", "bg_z", "ba_x", "ba_y", "ba_z", "sigma_x", "sigma_y", "sigma_z", "rest",
                 "rho_xy", "rho_xz", "rho_yz")
RHO_PAIRS = ((0, 0, 1), (1, 2, 2))  # (i, j) of rho_xy, rho_xz, rho_yz
TRAILING_COLUMNS = (EXTRA_COLUMNS, "extra")
ESTIMATE_HEADER = ",".join(["#timestamp [ns]", *(c for names, _ in ESTIMATE_COLUMNS for c in names), *STATUS_COLUMNS,
                            *TRAILING_COLUMNS[0]])


def sigma_rho(C) -> tuple[np.ndarray, np.ndarray]:
    """σ (…×3) and the correlations ρ_xy, ρ_xz, ρ_yz (…×3) of covariances C (…×3×3): C = D ρ D, D = diag(σ)."""
    sigma = np.sqrt(np.diagonal(C, axis1=-2, axis2=-1))
    i, j = RHO_PAIRS
    return sigma, C[..., i, j] / (sigma[..., i] * sigma[..., j])


def paper_sigma_rho(Sigma) -> tuple[np.ndarray, np.ndarray]:
    """σ and ρ of δ for the paper's filter from its Σ (…×3×3): δ_Σ is half the rotation vector (q + E δ_Σ
    turns q by 2δ_Σ), so δ = 2 δ_Σ: σ = 2 √Σ_ii, and ρ is Σ's (a scale leaves correlations unchanged)."""
    sigma, rho = sigma_rho(Sigma)
    return 2.0 * sigma, rho


def extra_columns(f) -> list[float]:
    """EXTRA_COLUMNS of a filter now: a bias model's own (its ``extra_columns()``), else the paper filter's:
    no biases (NaN), σ and ρ from its Σ (pyref's Ekf: from its q and P), rest 0."""
    own = getattr(f, "extra_columns", None)
    if own is not None:
        return own()
    nan3 = [math.nan] * 3
    sigma, rho = paper_sigma_rho(error_covariance(f.q, f.P) if isinstance(f, Ekf) else f.Sigma)
    return [*nan3, *nan3, *sigma, 0.0, *rho]


def write_run(out: Path, t_ns: np.ndarray, records: dict, frames=None) -> None:
    """A run's files in out: per track ("fused", "imu_only": (record, status)) its TUM trajectory and its
    estimates[_imu_only].csv; visual_yaw.csv from frames (t_ns, yaw, valid), or none without a camera
    (evaluate then drops that section)."""
    out.mkdir(parents=True, exist_ok=True)
    for name, (record, status) in records.items():
        write_trajectory(out / f"{name}.tum", t_ns, record["q"])
        suffix = "" if name == "fused" else "_imu_only"
        write_estimates(out / f"estimates{suffix}.csv", t_ns, record, status)
    if frames is not None:
        write_visual(out / "visual_yaw.csv", *frames)


def write_estimates(path: Path, t_ns: np.ndarray, record: dict[str, np.ndarray], status: np.ndarray) -> None:
    """One row per IMU sample: the time, the record's floats (%.10g) and the call statuses."""
    floats = np.hstack([record[key] for _, key in ESTIMATE_COLUMNS])
    trailing = record[TRAILING_COLUMNS[1]]
    row = ",".join(["%d"] + ["%.10g"] * floats.shape[1] + ["%d"] * status.shape[1]
                   + ["%.10g"] * trailing.shape[1]) + "\n"
    with open(path, "w") as fh:
        fh.write(ESTIMATE_HEADER + "\n")
        # one %-format per row ('%.10g' writes exactly what format(v, '.10g') does, nan included)
        fh.writelines(row % (t, *v, *s, *e) for t, v, s, e in zip(t_ns.tolist(), floats.tolist(), status.tolist(),
                                                                   trailing.tolist()))


def write_visual(path: Path, t_ns: np.ndarray, yaw: np.ndarray, valid: np.ndarray) -> None:
    with open(path, "w") as fh:
        fh.write("#timestamp [ns],yaw [rad],valid\n")
        for t, y, v in zip(t_ns, yaw, valid):
            fh.write(f"{int(t)},{y:.12g},{int(v)}\n")


def write_trajectory(path: Path, t_ns: np.ndarray, q: np.ndarray) -> None:
    """The TUM poses of the samples where the filter had a state (position 0: attitude only)."""
    ok = ~np.isnan(q[:, 0])
    tum.write_tum(path, t_ns[ok], q[ok])
