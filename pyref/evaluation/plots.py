"""PNG equivalents of the paper's Figs. 4–9 from the series :mod:`hoverfuse.pyref.evaluation.evaluate` computes,
plus the roll, pitch and yaw errors over time of every estimator (ours and the peers).

matplotlib is a regular dependency; it is imported inside the figure writers only (here and in
consistency.py), so an install without it still evaluates (an ImportError from here means "skip the plots", and the report says so).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

STYLE = {"imu_only": dict(ls="--", lw=1.0, color="tab:red", label="IMU EKF"),
         "fused": dict(ls="-", lw=2.0, color="tab:blue", label="IMU/camera EKF")}
PEER_COLOURS = ("tab:green", "tab:orange", "tab:purple", "tab:brown", "tab:pink", "tab:olive")
GT_STYLE = dict(ls="-", lw=0.8, color="k", label="Ground truth", zorder=5)  # thin, on top
MAX_POINTS = 20000  # plotting every sample of an hour-long log only makes the PNG slow to draw
# Fig. 9's y-scale: the initial P gives a ±3σ spike at t = 0 that would flatten the rest, so the limits
# come from the samples after the first SKIP_S seconds: ±MARGIN × their PCT-th percentile of |value|
SKIP_S, PCT, MARGIN = 5.0, 99.0, 1.2
# legends beside the axes, never over the data (Fig. 7, bias.png)
OUTSIDE = dict(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, fontsize=8)
MARKERS = ("o", "s", "^", "v", "D", "x", "+", "*")  # errors_rpy: one per estimator, so coinciding lines show
MARKS = 15  # errors_rpy: markers per line
# file name -> what it shows (report.md's captions)
CAPTIONS = {
    "fig4_visual_yaw.png": "Fig. 4 — the visual yaw against the ground truth, and its absolute error.",
    "fig5_visual_eps.png": "Fig. 5 — the visual yaw's mean accumulated error ε_N (Eq. 37).",
    "fig6_quaternion.png": "Fig. 6 — quaternion components of both filters (yaw-aligned).",
    "fig7_euler.png": "Fig. 7 — Euler angles of both filters, with α per angle.",
    "fig8_yaw_errors.png": "Fig. 8 — yaw absolute error and mean accumulated error of both filters.",
    "fig9_quaternion_errors.png": "Fig. 9 — quaternion errors against ±3σ of the filter's P.",
    "errors_rpy.png": "Roll, pitch and yaw error over time of every estimator, peers included.",
    "bias.png": "Estimated gyro and accelerometer biases against the simulator's truth.",
}


def _thin(*arrays):
    n = len(arrays[0])
    step = max(1, n // MAX_POINTS)
    return [a[::step] for a in arrays]


def style_of(key: str, peers: list[str]) -> dict:
    """Line style of an estimator: ours fixed, peers thin lines in their own colours."""
    if key in STYLE:
        return STYLE[key]
    colour = PEER_COLOURS[peers.index(key) % len(PEER_COLOURS)] if key in peers else "tab:gray"
    return dict(ls="-", lw=0.8, color=colour, label=key)


def rpy_style(key: str, peers: list[str], j: int, n: int, points: int) -> dict:
    """errors_rpy's style of the j-th of n estimators (a line of ``points`` points): its colour and dashes,
    a marker of its own on MARKS points of it (staggered, so coinciding lines still show every marker) and
    a z-order that falls with the line width (thinner lines drawn over thicker ones)."""
    s = style_of(key, peers)
    step = max(1, points // MARKS)
    return dict(s, marker=MARKERS[j % len(MARKERS)], markersize=4, markevery=(j * step // n, step),
                zorder=3.0 - s["lw"] / 10.0)


class _Figures:
    """Saves figures into one folder and keeps the names written."""

    def __init__(self, plt, out_dir: Path, keep: bool = False):
        self.plt, self.out_dir, self.written = plt, out_dir, []
        self.kept = {} if keep else None  # keep=True: the figures stay open, by name (tests inspect them)

    def save(self, fig, name: str) -> None:
        fig.tight_layout()
        fig.savefig(self.out_dir / name, dpi=110)
        if self.kept is None:
            self.plt.close(fig)
        else:
            self.kept[name] = fig
        self.written.append(name)


def robust_limit(t: np.ndarray, *values: np.ndarray) -> float | None:
    """Half-height of a symmetric y-range that shows ``values`` after the first SKIP_S seconds of ``t``:
    MARGIN × the PCT-th percentile of their |value| (all samples when the series is shorter)."""
    late = (t - t[0]) >= SKIP_S
    if late.sum() < 10:
        late = np.ones(len(t), dtype=bool)
    v = np.abs(np.concatenate([np.asarray(x)[late] for x in values]))
    v = v[np.isfinite(v)]
    if len(v) == 0:
        return None
    lim = MARGIN * float(np.percentile(v, PCT))
    return lim if lim > 0 else None


def fig_visual(figs: _Figures, vis: dict) -> None:
    fig, (a, b) = figs.plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    a.plot(*_thin(vis["t"], vis["yaw_gt"]), **GT_STYLE)
    a.plot(*_thin(vis["t"], vis["yaw_est"]), lw=2.0, color="tab:blue", label=f"visual (α = {vis['alpha']:.5f})")
    a.set_ylabel("yaw [rad]"), a.legend(), a.set_title("Fig. 4 — visual yaw")
    b.plot(*_thin(vis["t"], np.abs(vis["yaw_err"])), color="tab:blue")
    b.set_ylabel("yaw absolute error [rad]"), b.set_xlabel("time [s]")
    figs.save(fig, "fig4_visual_yaw.png")

    fig, ax = figs.plt.subplots(figsize=(8, 3.5))
    for N, (t, eps) in vis["eps"].items():
        ax.plot(*_thin(t, eps), label=f"ε{N}")
    ax.set_xlabel("time [s]"), ax.set_ylabel("yaw angle error [rad]"), ax.legend()
    ax.set_title("Fig. 5 — visual yaw mean accumulated error (Eq. 37)")
    figs.save(fig, "fig5_visual_eps.png")


def fig_quaternion(figs: _Figures, series: dict, filters: list[str]) -> None:
    ref = series[filters[-1]]
    fig, axes = figs.plt.subplots(4, 1, figsize=(8, 9), sharex=True)
    for i, ax in enumerate(axes):
        ax.plot(*_thin(ref["t"], ref["q_gt"][:, i]), **GT_STYLE)
        for k in filters:
            ax.plot(*_thin(series[k]["t"], series[k]["q_est"][:, i]), **STYLE[k])
        ax.set_ylabel(f"q{i}")
    axes[0].legend(fontsize=8), axes[0].set_title("Fig. 6 — quaternion components (yaw-aligned)")
    axes[-1].set_xlabel("time [s]")
    figs.save(fig, "fig6_quaternion.png")


def fig_euler(figs: _Figures, series: dict, filters: list[str]) -> None:
    ref = series[filters[-1]]
    fig, axes = figs.plt.subplots(3, 1, figsize=(11, 8), sharex=True)
    for i, (ax, name) in enumerate(zip(axes, ("roll", "pitch", "yaw"))):
        ax.plot(*_thin(ref["t"], ref["euler_gt"][:, i]), **GT_STYLE)
        for k in filters:
            s = dict(STYLE[k], label=f"{STYLE[k]['label']} (α = {series[k]['alpha'][name]:.5f})")
            ax.plot(*_thin(series[k]["t"], series[k]["euler_est"][:, i]), **s)
        ax.set_ylabel(f"{name} [rad]"), ax.legend(**OUTSIDE)
    axes[0].set_title("Fig. 7 — Euler angles"), axes[-1].set_xlabel("time [s]")
    figs.save(fig, "fig7_euler.png")


def fig_yaw_errors(figs: _Figures, series: dict, filters: list[str]) -> None:
    fig, (a, b) = figs.plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for k in filters:
        a.plot(*_thin(series[k]["t"], np.abs(series[k]["yaw_err"])), **STYLE[k])
        b.plot(*_thin(*series[k]["eps_samples"]), **STYLE[k])
    a.set_ylabel("yaw absolute error [rad]"), a.legend(), a.set_title("Fig. 8 — yaw errors of both filters")
    b.set_ylabel("mean accumulated error [rad]\n(N = 100 samples)"), b.set_xlabel("time [s]")
    figs.save(fig, "fig8_yaw_errors.png")


def fig_sigma(figs: _Figures, series: dict, with_p: list[str]) -> None:
    fig, axes = figs.plt.subplots(4, len(with_p), figsize=(5 * len(with_p), 9), sharex=True, squeeze=False)
    for c, k in enumerate(with_p):
        t, qe, s3 = series[k]["t"], series[k]["q_err"], series[k]["sigma3"]
        for i in range(4):
            ax = axes[i, c]
            tt, ee, ss = _thin(t, qe[:, i], s3[:, i])
            ax.plot(tt, ee, color=STYLE[k]["color"], lw=0.8, label="error")
            ax.plot(tt, ss, "k--", lw=0.8, label="±3σ")
            ax.plot(tt, -ss, "k--", lw=0.8)
            lim = robust_limit(t, qe[:, i], s3[:, i])
            if lim is not None:
                ax.set_ylim(-lim, lim)
            ax.set_ylabel(f"q{i}")
        axes[0, c].set_title(f"Fig. 9 — {STYLE[k]['label']}: error and ±3σ\n"
                             f"(y-scale: {PCT:g}th percentile after the first {SKIP_S:g} s)", fontsize=10)
        axes[0, c].legend(fontsize=8), axes[-1, c].set_xlabel("time [s]")
    figs.save(fig, "fig9_quaternion_errors.png")


def fig_errors_rpy(figs: _Figures, series: dict, keys: list[str], peers: list[str]) -> None:
    """Roll, pitch and yaw error over time, one line per estimator (each aligned by its initial yaw)."""
    fig, axes = figs.plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    for i, (ax, name) in enumerate(zip(axes, ("roll", "pitch", "yaw"))):
        for j, k in enumerate(keys):
            tt, err = _thin(series[k]["t"], series[k]["euler_est"][:, i] - series[k]["euler_gt"][:, i])
            ax.plot(tt, err, **rpy_style(k, peers, j, len(keys), len(tt)))
        ax.set_ylabel(f"{name} error [rad]")
    axes[0].legend(fontsize=8), axes[0].set_title("Attitude errors over time")
    axes[-1].set_xlabel("time [s]")
    figs.save(fig, "errors_rpy.png")


def write_figures(series: dict, out_dir, peers: list[str] | None = None) -> list[str]:
    """Write every figure the available series allow; return the file names written.

    ``series``: "visual", "imu_only", "fused" and one entry per peer named in ``peers``.
    """
    import matplotlib
    matplotlib.use("Agg")  # headless: never needs a display
    import matplotlib.pyplot as plt

    peers = [p for p in (peers or []) if p in series]
    figs = _Figures(plt, Path(out_dir))
    if series.get("visual") is not None:
        fig_visual(figs, series["visual"])
    filters = [k for k in STYLE if k in series]
    if filters:
        fig_quaternion(figs, series, filters)
        fig_euler(figs, series, filters)
        fig_yaw_errors(figs, series, filters)
        with_p = [k for k in filters if "q_err" in series[k]]
        if with_p:
            fig_sigma(figs, series, with_p)
    if filters or peers:
        fig_errors_rpy(figs, series, filters + peers, peers)
    return figs.written
