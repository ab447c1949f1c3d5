"""`hoverfuse demo`: end to end on a short flight, where it writes by default, what its report says."""
from __future__ import annotations

import os
import stat
import subprocess
from pathlib import Path

import numpy as np

from hoverfuse.pyref.app import demo
from hoverfuse.pyref.app.cli import main as cli

REPO = Path(__file__).resolve().parents[2]


def test_demo_end_to_end(tmp_path, capsys):
    """The README's main job on a short flight: simulate, run and evaluate both configurations, build and run
    the C example; the C example's final q against the paper run's, the printed size against the folder's."""
    assert cli(["demo", "--out", str(tmp_path), "--duration", "3"]) == 0
    out = capsys.readouterr().out
    assert "[4/4]" in out and "vs the pipeline" in out
    for name in demo.CONFIGS:
        assert (tmp_path / name / "eval" / "report.json").exists()
        figures = sorted(p.name for p in (tmp_path / name / "eval").glob("*.png"))
        assert "fig8_yaw_errors.png" in figures and "errors_rpy.png" in figures
    last = np.loadtxt(tmp_path / "c" / "output.csv", delimiter=",", skiprows=1)[-1]
    q_pipeline = np.loadtxt(tmp_path / "paper" / "estimates.csv", delimiter=",", skiprows=1)[-1, 1:5]
    assert np.abs(last[1:5] - q_pipeline).max() < 1e-5
    final = out.strip().splitlines()[-1]
    assert final.startswith(f"demo output: {tmp_path} ({demo.human_size(demo.folder_size(tmp_path))}")
    report = (tmp_path / "report.md").read_text()
    assert "| default | fused |" in report and "| paper | fused |" in report and "## The paper's figures" in report


def test_demo_default_folder_is_private_and_outside_the_checkout(tmp_path, monkeypatch):
    """default_out() under XDG_CACHE_HOME against the checkout's path, and its mode (0700)."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    out = demo.default_out()
    assert out == tmp_path / "cache" / "hoverfuse" / "demo"
    assert stat.S_IMODE(os.stat(out).st_mode) == 0o700
    assert REPO not in out.parents


def test_old_demo_folder_is_git_ignored():
    """The demo's former default folder (./hoverfuse-demo) in the checkout against .gitignore."""
    r = subprocess.run(["git", "-C", str(REPO), "check-ignore", "-q", "hoverfuse-demo/report.md"])
    assert r.returncode == 0


def _report(cov, nees):
    return {"consistency": {"fused": {"attitude": {"inside_3sigma": cov, "mean_nees_full": nees}}}}


def test_comment_names_the_paper_figures_beside_the_default():
    """comment() on made-up reports: the paper's NEES and worst ±3σ axis, the default's figures beside them."""
    reports = {"default": _report([1.0, 1.0, 0.914], 3.97), "paper": _report([0.738, 0.106, 0.426], 49.07)}
    text = " ".join(demo.comment(reports))
    assert "overconfident" in text and "49.1" in text and "10.6\u00a0% of its samples lie inside ±3σ about y" in text
    assert "3.97" in text and "91.4\u00a0%" in text and "no bias state" in text
    consistent = " ".join(demo.comment({"default": _report([1, 1, 1], 3.0), "paper": _report([1, 1, 1], 3.1)}))
    assert "about consistent" in consistent and "no bias state" not in consistent
    assert "too short" in " ".join(demo.comment({"default": {}, "paper": {}}))


def test_sizes(tmp_path):
    """human_size against hand-written strings; folder_size against the bytes written."""
    assert [demo.human_size(n) for n in (0, 999, 1000, 485_279_381, 2_000_000_000)] == \
        ["0 B", "999 B", "1.0 kB", "485.3 MB", "2.0 GB"]
    (tmp_path / "a").mkdir()
    (tmp_path / "a" / "x").write_bytes(b"1" * 10)
    (tmp_path / "y").write_bytes(b"1" * 5)
    (tmp_path / "link").symlink_to(tmp_path / "y")
    assert demo.folder_size(tmp_path) == 15
