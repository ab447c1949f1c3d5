"""The files `hoverfuse run` writes: fused.tum, imu_only.tum, estimates*.csv, visual_yaw.csv.

estimates.csv's columns are an interface (named by issues): a new column goes after the existing ones,
added in ESTIMATE_COLUMNS and in the record the track gives :func:`write_estimates`.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from hoverfuse.pyref.app import bias_model
from hoverfuse.pyref.datasets import tum

# (column names, key of the track's record), in file order; statuses come last
ESTIMATE_COLUMNS = (
    (("q0", "q1", "q2", "q3"), "q"),
    (("roll", "pitch", "yaw"), "euler"),
    (("P00", "P11", "P22", "P33"), "P_diag"),
    (("innov_ax", "innov_ay", "innov_az", "nis_a"), "innov_a"),
    (("innov_hc", "innov_hs", "nis_h"), "innov_h"),
)
STATUS_COLUMNS = ("status_predict", "status_accel", "status_heading")
# issue 11's columns, after the statuses: biases, σ of the rotation-vector error, rest flag, then the
# correlations ρ of that error (rho_xy, rho_xz, rho_yz: its full covariance D ρ D, for evaluate's NEES)
TRAILING_COLUMNS = (bias_model.EXTRA_COLUMNS, "extra")
ESTIMATE_HEADER = ",".join(["#timestamp [ns]", *(c for names, _ in ESTIMATE_COLUMNS for c in names), *STATUS_COLUMNS,
                            *TRAILING_COLUMNS[0]])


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
