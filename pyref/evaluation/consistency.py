"""Consistency and bias figures of a run (issue 11), for ``hoverfuse evaluate``.

- The error δ of each estimate, q_true = exp(δ) ⊗ q_est (a world-frame rotation vector, to first order
  2·vec(q_true ⊗ q_est*)), expressed in the estimate's own world frame (the initial-yaw alignment of the
  evaluation is undone), against the filter's σ columns (sigma_x, sigma_y, sigma_z of estimates.csv):
  the fraction of samples with |δ_i| ≤ 3σ_i per axis and the mean NEES Σ_i (δ_i/σ_i)² (from the
  diagonal: the CSV keeps σ, not the correlations; for a consistent filter its mean is about 3), both
  after a warm-up (10 s).
- The bias estimates (bg_*, ba_*) against the simulator's truth/imu_biases.csv where the sequence has it:
  RMSE and maximum error per axis after the warm-up.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from hoverfuse.pyref.evaluation import metrics as m
from hoverfuse.pyref.sim import truth

WARMUP_S = 10.0
FILES = {"imu_only": "estimates_imu_only.csv", "fused": "estimates.csv"}
SIGMA = ("sigma_x", "sigma_y", "sigma_z")


def read_columns(path: Path) -> dict[str, np.ndarray]:
    header = path.read_text().split("\n", 1)[0].lstrip("#").split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    cols = {name.strip(): data[:, i] for i, name in enumerate(header)}
    cols["t_ns"] = np.loadtxt(path, delimiter=",", skiprows=1, usecols=0, dtype=np.int64, ndmin=1)
    return cols


def attitude_consistency(t_ns, q_est, sigma, t_gt, q_gt, warmup_s: float = WARMUP_S) -> dict | None:
    ok = np.all(np.isfinite(q_est), axis=1) & np.all(np.isfinite(sigma), axis=1)
    q_ref, inside = m.interpolate_groundtruth(t_gt, q_gt, t_ns[ok])
    if len(q_ref) < 2:
        return None
    t, q, s = t_ns[ok][inside], m.quat_normalize(q_est[ok][inside]), sigma[ok][inside]
    q_al, dpsi = m.align_yaw(q, q_ref)
    d = m.quat_mul(q_ref, m.quat_conj(q_al))
    delta = 2.0 * d[:, 1:4] * np.sign(d[:, :1])
    c, sn = np.cos(dpsi), np.sin(dpsi)  # back into the estimate's world frame: R_z(−Δψ) δ
    delta = np.column_stack([c * delta[:, 0] + sn * delta[:, 1], -sn * delta[:, 0] + c * delta[:, 1], delta[:, 2]])
    late = (t - t[0]) * 1e-9 >= warmup_s
    if not late.any():
        return None
    z = delta[late] / s[late]
    return {"inside_3sigma": [float(v) for v in (np.abs(z) <= 3.0).mean(axis=0)],
            "mean_nees_diagonal": float(np.mean(np.sum(z * z, axis=1))), "samples": int(late.sum()),
            "warmup_s": warmup_s}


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
        entry = {"attitude": attitude_consistency(cols["t_ns"], q, sigma, t_gt, q_gt)}
        if biases is not None:
            entry["bias"] = bias_errors(cols, biases)
        report[key] = entry
    return report


def markdown(report: dict) -> list[str]:
    if not report:
        return []
    lines = ["## Consistency and biases", "",
             f"Fraction of samples with |δ_i| ≤ 3σ_i after {WARMUP_S:g} s, mean diagonal NEES (≈ 3 when "
             "consistent), and bias errors against the simulator's truth (RMSE / max after the warm-up).", "",
             "| filter | 3σ x | 3σ y | 3σ z | NEES | gyro bias RMSE [rad/s] | accel bias RMSE [m/s²] |",
             "|---|---:|---:|---:|---:|---|---|"]
    for key, e in report.items():
        a, b = e.get("attitude"), e.get("bias") or {}
        f3 = a["inside_3sigma"] if a else [float("nan")] * 3
        nees = a["mean_nees_diagonal"] if a else float("nan")

        def fmt(x):
            return "—" if x is None else " / ".join(f"{v:.2g}" for v in x["rmse"])
        lines.append(f"| {key} | {f3[0]:.3f} | {f3[1]:.3f} | {f3[2]:.3f} | {nees:.2f} | "
                     f"{fmt(b.get('gyro_bias'))} | {fmt(b.get('accel_bias'))} |")
    return lines + [""]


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
    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    t0 = min(c["t_ns"][0] for c in series.values())
    for ax, prefix, label, true in ((axes[0], "bg", "gyro bias [rad/s]", None if biases is None else biases.gyro),
                                    (axes[1], "ba", "accel bias [m/s²]", None if biases is None else biases.accel)):
        for key, c in series.items():
            for i, axis in enumerate("xyz"):
                ax.plot((c["t_ns"] - t0) * 1e-9, c[f"{prefix}_{axis}"], lw=0.8, label=f"{key} {axis}")
        if true is not None:
            for i, axis in enumerate("xyz"):
                ax.plot((biases.t_ns - t0) * 1e-9, true[:, i], "k--", lw=0.6, label="truth" if i == 0 else None)
        ax.set_ylabel(label)
        ax.legend(fontsize=6, ncol=4)
    axes[1].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(Path(out_dir) / "bias.png", dpi=100)
    plt.close(fig)
    return ["bias.png"]
