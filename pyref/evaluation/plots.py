"""PNG equivalents of the paper's Figs. 4–9 from the series :mod:`hoverfuse.pyref.evaluation.evaluate` computes.

matplotlib is imported here only, inside :func:`write_figures`, so the rest of the evaluation runs without
it (an ImportError from here means "skip the plots").
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

STYLE = {"imu_only": dict(ls="--", lw=1.0, color="tab:red", label="IMU EKF"),
         "fused": dict(ls="-", lw=2.0, color="tab:blue", label="IMU/camera EKF")}
GT_STYLE = dict(ls="-", lw=0.8, color="k", label="Ground truth", zorder=5)  # thin, on top
MAX_POINTS = 20000  # plotting every sample of an hour-long log only makes the PNG slow to draw


def _thin(*arrays):
    n = len(arrays[0])
    step = max(1, n // MAX_POINTS)
    return [a[::step] for a in arrays]


def write_figures(series: dict, out_dir) -> list[str]:
    """Write every figure the available series allow; return the file names written."""
    import matplotlib
    matplotlib.use("Agg")  # headless: never needs a display
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    filters = [k for k in STYLE if k in series]
    written = []

    def save(fig, name):
        fig.tight_layout()
        fig.savefig(out_dir / name, dpi=110)
        plt.close(fig)
        written.append(name)

    vis = series.get("visual")
    if vis is not None:
        fig, (a, b) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
        a.plot(*_thin(vis["t"], vis["yaw_gt"]), **GT_STYLE)
        a.plot(*_thin(vis["t"], vis["yaw_est"]), lw=2.0, color="tab:blue", label=f"visual (α = {vis['alpha']:.5f})")
        a.set_ylabel("yaw [rad]"), a.legend(), a.set_title("Fig. 4 — visual yaw")
        b.plot(*_thin(vis["t"], np.abs(vis["yaw_err"])), color="tab:blue")
        b.set_ylabel("yaw absolute error [rad]"), b.set_xlabel("time [s]")
        save(fig, "fig4_visual_yaw.png")

        fig, ax = plt.subplots(figsize=(8, 3.5))
        for N, (t, eps) in vis["eps"].items():
            ax.plot(*_thin(t, eps), label=f"ε{N}")
        ax.set_xlabel("time [s]"), ax.set_ylabel("yaw angle error [rad]"), ax.legend()
        ax.set_title("Fig. 5 — visual yaw mean accumulated error (Eq. 37)")
        save(fig, "fig5_visual_eps.png")

    if not filters:
        return written
    ref = series[filters[-1]]

    fig, axes = plt.subplots(4, 1, figsize=(8, 9), sharex=True)
    for i, ax in enumerate(axes):
        ax.plot(*_thin(ref["t"], ref["q_gt"][:, i]), **GT_STYLE)
        for k in filters:
            ax.plot(*_thin(series[k]["t"], series[k]["q_est"][:, i]), **STYLE[k])
        ax.set_ylabel(f"q{i}")
    axes[0].legend(fontsize=8), axes[0].set_title("Fig. 6 — quaternion components (yaw-aligned)")
    axes[-1].set_xlabel("time [s]")
    save(fig, "fig6_quaternion.png")

    fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    for i, (ax, name) in enumerate(zip(axes, ("roll", "pitch", "yaw"))):
        ax.plot(*_thin(ref["t"], ref["euler_gt"][:, i]), **GT_STYLE)
        for k in filters:
            s = dict(STYLE[k], label=f"{STYLE[k]['label']} (α = {series[k]['alpha'][name]:.5f})")
            ax.plot(*_thin(series[k]["t"], series[k]["euler_est"][:, i]), **s)
        ax.set_ylabel(f"{name} [rad]"), ax.legend(fontsize=8)
    axes[0].set_title("Fig. 7 — Euler angles"), axes[-1].set_xlabel("time [s]")
    save(fig, "fig7_euler.png")

    fig, (a, b) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for k in filters:
        a.plot(*_thin(series[k]["t"], np.abs(series[k]["yaw_err"])), **STYLE[k])
        b.plot(*_thin(*series[k]["eps_samples"]), **STYLE[k])
    a.set_ylabel("yaw absolute error [rad]"), a.legend(), a.set_title("Fig. 8 — yaw errors of both filters")
    b.set_ylabel("mean accumulated error [rad]\n(N = 100 samples)"), b.set_xlabel("time [s]")
    save(fig, "fig8_yaw_errors.png")

    with_p = [k for k in filters if "q_err" in series[k]]
    if with_p:
        fig, axes = plt.subplots(4, len(with_p), figsize=(5 * len(with_p), 9), sharex=True, squeeze=False)
        for c, k in enumerate(with_p):
            t, qe, s3 = series[k]["t"], series[k]["q_err"], series[k]["sigma3"]
            for i in range(4):
                ax = axes[i, c]
                tt, ee, ss = _thin(t, qe[:, i], s3[:, i])
                ax.plot(tt, ee, color=STYLE[k]["color"], lw=0.8, label="error")
                ax.plot(tt, ss, "k--", lw=0.8, label="±3σ")
                ax.plot(tt, -ss, "k--", lw=0.8)
                ax.set_ylabel(f"q{i}")
            axes[0, c].set_title(f"Fig. 9 — {STYLE[k]['label']}: error and ±3σ")
            axes[0, c].legend(fontsize=8), axes[-1, c].set_xlabel("time [s]")
        save(fig, "fig9_quaternion_errors.png")
    return written
