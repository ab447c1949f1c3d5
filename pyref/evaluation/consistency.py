"""Consistency and bias figures of a run (issue 11), for ``hoverfuse evaluate``.

- The error δ of each estimate, q_true = exp(δ) ⊗ q_est (a world-frame rotation vector, the exact log of
  q_true ⊗ q_est*), expressed in the estimate's own world frame (the initial-yaw alignment of the
  evaluation is undone), against the filter's covariance C of δ from estimates.csv: C = D ρ D with
  D = diag(sigma_x, sigma_y, sigma_z) and ρ's off-diagonals rho_xy, rho_xz, rho_yz. After a warm-up
  (10 s): the fraction of samples with |δ_i| ≤ 3σ_i per axis, the mean NEES δᵀ C⁻¹ δ (``mean_nees_full``;
  for a consistent filter its mean is about 3) and the mean diagonal NEES Σ_i (δ_i/σ_i)²
  (``mean_nees_diagonal``: ρ = I). An estimates.csv of before the rho columns gives only the diagonal one
  (``mean_nees_full`` None, ``nees`` "diagonal").
- The bias estimates (bg_*, ba_*) against the simulator's truth/imu_biases.csv where the sequence has it:
  RMSE and maximum error per axis after the warm-up.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from hoverfuse.pyref.app.outputs import RHO_PAIRS
from hoverfuse.pyref.evaluation import metrics as m
from hoverfuse.pyref.sim import truth

WARMUP_S = 10.0
FILES = {"imu_only": "estimates_imu_only.csv", "fused": "estimates.csv"}
SIGMA = ("sigma_x", "sigma_y", "sigma_z")
RHO = ("rho_xy", "rho_xz", "rho_yz")


def read_columns(path: Path) -> dict[str, np.ndarray]:
    header = path.read_text().split("\n", 1)[0].lstrip("#").split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    cols = {name.strip(): data[:, i] for i, name in enumerate(header)}
    cols["t_ns"] = np.loadtxt(path, delimiter=",", skiprows=1, usecols=0, dtype=np.int64, ndmin=1)
    return cols


def rotation_vector(d: np.ndarray) -> np.ndarray:
    """The rotation vectors of unit quaternions d (k×4), taken in the w ≥ 0 hemisphere (angle ≤ π)."""
    d = np.where(d[:, :1] < 0, -d, d)
    v = d[:, 1:4]
    n = np.linalg.norm(v, axis=1)
    scale = np.full(len(d), 2.0)  # the limit of angle/n at n = 0
    big = n > 0
    scale[big] = 2.0 * np.arctan2(n[big], d[big, 0]) / n[big]
    return v * scale[:, None]


def covariance(sigma: np.ndarray, rho: np.ndarray) -> np.ndarray:
    """C = D ρ D (k×3×3) from σ (k×3) and ρ_xy, ρ_xz, ρ_yz (k×3)."""
    R = np.tile(np.eye(3), (len(sigma), 1, 1))
    i, j = RHO_PAIRS
    R[:, i, j] = rho
    R[:, j, i] = rho
    return sigma[:, :, None] * R * sigma[:, None, :]


def world_errors(q_est, q_ref) -> np.ndarray:
    """δ with q_ref = exp(δ) ⊗ q_est in q_est's world frame: the estimate aligned to q_ref by its initial yaw
    offset Δψ (as the evaluation does), δ of the aligned one, turned back by R_z(−Δψ)."""
    q_al, dpsi = m.align_yaw(q_est, q_ref)
    delta = rotation_vector(m.quat_mul(q_ref, m.quat_conj(q_al)))
    c, sn = np.cos(dpsi), np.sin(dpsi)
    return np.column_stack([c * delta[:, 0] + sn * delta[:, 1], -sn * delta[:, 0] + c * delta[:, 1], delta[:, 2]])


def nees(delta: np.ndarray, sigma: np.ndarray, rho: np.ndarray | None) -> np.ndarray:
    """δᵀ C⁻¹ δ per sample, C = D ρ D (ρ = I when rho is None: the diagonal NEES)."""
    if rho is None:
        z = delta / sigma
        return np.sum(z * z, axis=1)
    return np.einsum("ki,ki->k", delta, np.linalg.solve(covariance(sigma, rho), delta[:, :, None])[:, :, 0])


def attitude_consistency(t_ns, q_est, sigma, t_gt, q_gt, rho=None, warmup_s: float = WARMUP_S) -> dict | None:
    """3σ coverage and mean NEES of δ after the warm-up; rho None: no correlations (the diagonal NEES only)."""
    ok = np.all(np.isfinite(q_est), axis=1) & np.all(np.isfinite(sigma), axis=1)
    ok &= np.all(sigma > 0, axis=1)
    if rho is not None:  # |ρ| = 1 (a float P rounded to a singular block) has no NEES: such rows are left out
        ok &= np.all(np.isfinite(rho), axis=1) & np.all(np.abs(rho) < 1, axis=1)
    q_ref, inside = m.interpolate_groundtruth(t_gt, q_gt, t_ns[ok])
    if len(q_ref) < 2:
        return None
    t, q, s = t_ns[ok][inside], m.quat_normalize(q_est[ok][inside]), sigma[ok][inside]
    delta = world_errors(q, q_ref)
    late = (t - t[0]) * 1e-9 >= warmup_s
    if not late.any():
        return None
    d, s = delta[late], s[late]
    r = None if rho is None else rho[ok][inside][late]
    return {"inside_3sigma": [float(v) for v in (np.abs(d) <= 3.0 * s).mean(axis=0)],
            "mean_nees_full": None if r is None else float(np.mean(nees(d, s, r))),
            "mean_nees_diagonal": float(np.mean(nees(d, s, None))),
            "nees": "diagonal" if r is None else "full", "samples": int(late.sum()), "warmup_s": warmup_s}


def bias_errors(cols, biases: truth.Biases, warmup_s: float = WARMUP_S) -> dict:
    idx = np.searchsorted(biases.t_ns, cols["t_ns"])
    idx = np.clip(idx, 0, len(biases.t_ns) - 1)
    same = biases.t_ns[idx] == cols["t_ns"]
    late = same & ((cols["t_ns"] - cols["t_ns"][0]) * 1e-9 >= warmup_s)
    out = {}
    for name, true, keys in (("gyro_bias", biases.gyro, ("bg_x", "bg_y", "bg_z")),
                             ("accel_bias", biases.accel, ("ba_x", "ba_y", "ba_z"))):
        est = np.column_stack([cols[k] for k in keys])
        e = est[late] - true[idx[late]]
        if len(e) == 0 or not np.all(np.isfinite(e)):
            out[name] = None  # not estimated (NaN columns) or no overlap
            continue
        out[name] = {"rmse": [float(v) for v in np.sqrt(np.mean(e * e, axis=0))],
                     "max_abs": [float(v) for v in np.abs(e).max(axis=0)], "final": [float(v) for v in e[-1]]}
    return out


def _truth(seq_dir):
    """truth/ of the sequence root, whether seq_dir is the root, its mav0/ or a ground-truth file in it."""
    p = Path(seq_dir)
    for root in (p, *p.parents[:3]):
        if (root / truth.FOLDER).is_dir():
            return truth.read_biases(root)
    return None


def evaluate(run_dir, seq_dir, t_gt, q_gt) -> dict:
    """{filter key: {"attitude": …, "bias": …}} for the estimate files of run_dir that have σ columns."""
    biases = _truth(seq_dir)
    report = {}
    for key, name in FILES.items():
        path = Path(run_dir) / name
        if not path.is_file():
            continue
        cols = read_columns(path)
        if not all(k in cols for k in SIGMA):
            continue
        q = np.column_stack([cols[f"q{i}"] for i in range(4)])
        sigma = np.column_stack([cols[k] for k in SIGMA])
        rho = np.column_stack([cols[k] for k in RHO]) if all(k in cols for k in RHO) else None  # older runs: none
        entry = {"attitude": attitude_consistency(cols["t_ns"], q, sigma, t_gt, q_gt, rho)}
        if biases is not None:
            entry["bias"] = bias_errors(cols, biases)
        report[key] = entry
    return report


def headline_nees(att: dict | None) -> tuple[float, bool]:
    """(the mean NEES to show, whether it is the full one): the full NEES, else (older runs) the diagonal."""
    if not att:
        return float("nan"), True
    full = att.get("mean_nees_full")
    return (full, True) if full is not None else (att["mean_nees_diagonal"], False)


def summary_line(key: str, att: dict | None) -> str:
    """One line of `hoverfuse evaluate`'s output: the 3σ coverage and the mean NEES (which one it is)."""
    if not att:
        return f"{key:9s} consistency: no samples after the {WARMUP_S:g} s warm-up"
    f3 = "/".join(f"{v:.3f}" for v in att["inside_3sigma"])
    nees, full = headline_nees(att)
    which = f"(diagonal {att['mean_nees_diagonal']:.2f})" if full else "(diagonal: no rho columns in the run)"
    return f"{key:9s} within 3σ x/y/z {f3}, mean NEES {nees:.2f} {which}"


def _fmt_rmse(x) -> str:
    return "—" if x is None else " / ".join(f"{v:.2g}" for v in x["rmse"])


def markdown(report: dict) -> list[str]:
    if not report:
        return []
    lines = ["## Consistency and biases", "",
             f"Fraction of samples with |δ_i| ≤ 3σ_i after {WARMUP_S:g} s, mean NEES δᵀC⁻¹δ with the filter's "
             "C = D ρ D (≈ 3 when consistent) and its diagonal form Σ(δ_i/σ_i)², and bias errors against the "
             "simulator's truth (RMSE / max after the warm-up).", "",
             "| filter | 3σ x | 3σ y | 3σ z | NEES | NEES diag. | gyro bias RMSE [rad/s] "
             "| accel bias RMSE [m/s²] |",
             "|---|---:|---:|---:|---:|---:|---|---|"]
    diagonal_only = []
    for key, e in report.items():
        a, b = e.get("attitude"), e.get("bias") or {}
        f3 = a["inside_3sigma"] if a else [float("nan")] * 3
        nees, full = headline_nees(a)
        diag = a["mean_nees_diagonal"] if a else float("nan")
        if not full:
            diagonal_only.append(key)
        lines.append(f"| {key} | {f3[0]:.3f} | {f3[1]:.3f} | {f3[2]:.3f} | {nees:.2f}{'' if full else '*'} "
                     f"| {diag:.2f} | {_fmt_rmse(b.get('gyro_bias'))} | {_fmt_rmse(b.get('accel_bias'))} |")
    if diagonal_only:
        lines += ["", f"\\* {', '.join(diagonal_only)}: diagonal NEES only, the estimates file has no "
                  "rho_xy, rho_xz, rho_yz columns (a run of before them)."]
    return lines + [""]


AXIS_COLOURS = {"x": "tab:red", "y": "tab:green", "z": "tab:blue"}  # bias.png: one colour per axis
FILTER_LINES = {"imu_only": dict(ls=":", lw=1.0), "fused": dict(ls="-", lw=1.0)}  # truth: dashed


def bias_figure(plt, series: dict, biases):
    """bias.png's figure: each filter's bias estimates (colour per axis, line style per filter) and the
    simulator's truth (dashed, in the axis colour) when there is one; legends beside the axes."""
    fig, axes = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    t0 = min(c["t_ns"][0] for c in series.values())
    for ax, prefix, label, true in ((axes[0], "bg", "gyro bias [rad/s]", None if biases is None else biases.gyro),
                                    (axes[1], "ba", "accel bias [m/s²]", None if biases is None else biases.accel)):
        for key, c in series.items():
            for axis in "xyz":
                ax.plot((c["t_ns"] - t0) * 1e-9, c[f"{prefix}_{axis}"], color=AXIS_COLOURS[axis],
                        label=f"{key} {axis}", **FILTER_LINES.get(key, dict(ls="-.", lw=1.0)))
        if true is not None:
            for i, axis in enumerate("xyz"):
                ax.plot((biases.t_ns - t0) * 1e-9, true[:, i], ls="--", lw=1.6, color=AXIS_COLOURS[axis],
                        alpha=0.7, label=f"truth {axis}")
        ax.set_ylabel(label)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, fontsize=8)
    axes[0].set_title("Bias estimates" + (" against the simulator's truth" if biases is not None else ""))
    axes[1].set_xlabel("time [s]")
    fig.tight_layout()
    return fig


def write_figures(run_dir, seq_dir, out_dir) -> list[str]:
    """bias.png: the bias estimates of each filter, with the truth where there is one."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    biases = _truth(seq_dir)
    series = {k: read_columns(Path(run_dir) / n) for k, n in FILES.items() if (Path(run_dir) / n).is_file()}
    series = {k: c for k, c in series.items() if "bg_x" in c and np.isfinite(c["bg_x"]).any()}
    if not series:
        return []
    fig = bias_figure(plt, series, biases)
    fig.savefig(Path(out_dir) / "bias.png", dpi=100)
    plt.close(fig)
    return ["bias.png"]
