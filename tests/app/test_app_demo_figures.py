"""The figures the demo shows, read back from the matplotlib objects (Agg backend, small synthetic series):
Fig. 9's y-limits against the data after the t = 0 spike, bias.png's legend, truth lines, title and axis
label, errors_rpy's coinciding lines, and Fig. 7's legends against the axes' data area."""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from hoverfuse.pyref.evaluation import consistency, plots  # noqa: E402
from hoverfuse.pyref.sim import truth  # noqa: E402


@pytest.fixture
def figs(tmp_path):
    f = plots._Figures(plt, tmp_path, keep=True)
    yield f
    plt.close("all")


def _filter_series(rng, n=400, duration=20.0, spike=True) -> dict:
    t = np.linspace(0.0, duration, n)
    q_err = 1e-3 * np.sin(t[:, None] + np.arange(4)) + 1e-4 * rng.standard_normal((n, 4))
    sigma3 = np.full((n, 4), 3e-3)
    if spike:  # the initial P: a ±3σ and an error spike in the first second
        sigma3[t < 1.0] = 0.5
        q_err[0] = 0.3
    euler = 0.01 * np.sin(np.column_stack([t, 2 * t, 0.5 * t]))
    return {"t": t, "q_err": q_err, "sigma3": sigma3, "euler_gt": euler, "euler_est": euler + 1e-3,
            "alpha": {"roll": 0.1, "pitch": 0.2, "yaw": 0.3}}


def test_fig9_ylim_is_set_by_the_data_after_the_spike(figs):
    """Fig. 9's y-limits against the spike (0.3 error, 0.5 3σ in the first second) and the data after 5 s."""
    rng = np.random.default_rng(0)
    series = {"imu_only": _filter_series(rng), "fused": _filter_series(rng)}
    plots.fig_sigma(figs, series, ["imu_only", "fused"])
    fig = figs.kept["fig9_quaternion_errors.png"]
    for ax in fig.axes:
        lo, hi = ax.get_ylim()
        late = [np.abs(ln.get_ydata()[ln.get_xdata() >= plots.SKIP_S]).max() for ln in ax.get_lines()]
        assert hi < 0.05 and lo > -0.05  # the spike does not set the scale
        assert hi >= max(late) and lo <= -max(late)  # everything after the spike is inside
    assert "percentile" in fig.axes[0].get_title()


def test_robust_limit_falls_back_to_all_samples_on_a_short_series():
    """robust_limit on a 2 s series (no sample after SKIP_S) against MARGIN × the percentile of all of them."""
    t = np.linspace(0.0, 2.0, 50)
    v = np.linspace(-1.0, 1.0, 50)
    assert plots.robust_limit(t, v) == pytest.approx(plots.MARGIN * np.percentile(np.abs(v), plots.PCT))
    assert plots.robust_limit(t, np.zeros(50)) is None


def _bias_columns(rng, n=300):
    t_ns = np.arange(n, dtype=np.int64) * 10_000_000
    cols = {"t_ns": t_ns}
    for i, axis in enumerate("xyz"):
        cols[f"bg_{axis}"] = 1e-3 * (i + 1) + 1e-4 * rng.standard_normal(n)
        cols[f"ba_{axis}"] = 1e-2 * (i + 1) + 1e-3 * rng.standard_normal(n)
    return t_ns, cols


def test_bias_figure_legend_truth_lines_title_and_label():
    """bias.png's figure: legend font size, the truth lines' colours and dashes, its title and time label."""
    rng = np.random.default_rng(1)
    t_ns, fused = _bias_columns(rng)
    _, imu_only = _bias_columns(rng)
    biases = truth.Biases(t_ns, np.tile([1e-3, 2e-3, 3e-3], (len(t_ns), 1)), np.tile([1e-2, 2e-2, 3e-2], (len(t_ns), 1)))
    fig = consistency.bias_figure(plt, {"imu_only": imu_only, "fused": fused}, biases)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    for ax in fig.axes:
        truth_lines = [ln for ln in ax.get_lines() if ln.get_label().startswith("truth")]
        assert len(truth_lines) == 3
        assert len({matplotlib.colors.to_hex(ln.get_color()) for ln in truth_lines}) == 3
        assert all(ln.get_linestyle() == "--" for ln in truth_lines)
        styles = {(matplotlib.colors.to_hex(ln.get_color()), ln.get_linestyle()) for ln in ax.get_lines()}
        assert len(styles) == len(ax.get_lines())  # no two lines alike
        legend = ax.get_legend()
        assert min(t.get_fontsize() for t in legend.get_texts()) >= 8
        assert not legend.get_window_extent(renderer).overlaps(ax.get_window_extent(renderer))
    assert fig.axes[0].get_title()
    assert fig.axes[-1].get_xlabel() == "time [s]"
    plt.close(fig)


def test_errors_rpy_shows_coinciding_lines(figs):
    """errors_rpy with two estimators of identical errors and a peer: each line's colour, dashes and marker
    against the others', the z-order against the line width, and the markers' offsets against each other."""
    rng = np.random.default_rng(2)
    s = _filter_series(rng)
    series = {"imu_only": s, "fused": dict(s), "vqf": dict(s)}
    plots.fig_errors_rpy(figs, series, ["imu_only", "fused", "vqf"], ["vqf"])
    fig = figs.kept["errors_rpy.png"]
    for ax in fig.axes:
        lines = ax.get_lines()
        assert len(lines) == 3
        assert len({(ln.get_color(), ln.get_linestyle(), ln.get_marker()) for ln in lines}) == 3
        assert len({ln.get_marker() for ln in lines}) == 3
        for a in lines:  # a thinner line is drawn over a thicker one
            for b in lines:
                if a.get_linewidth() < b.get_linewidth():
                    assert a.get_zorder() > b.get_zorder()
        assert len({ln.get_markevery()[0] for ln in lines}) == 3


def test_fig7_legends_outside_the_data(figs):
    """Fig. 7: each axes' legend window against the axes' data area (no overlap) and the figure (inside)."""
    rng = np.random.default_rng(3)
    s = _filter_series(rng)
    plots.fig_euler(figs, {"imu_only": s, "fused": dict(s)}, ["imu_only", "fused"])
    fig = figs.kept["fig7_euler.png"]
    renderer = fig.canvas.get_renderer()
    fig_box = fig.bbox
    for ax in fig.axes:
        box = ax.get_legend().get_window_extent(renderer)
        assert not box.overlaps(ax.get_window_extent(renderer))
        assert box.x1 <= fig_box.x1 + 1 and box.y0 >= fig_box.y0 - 1
