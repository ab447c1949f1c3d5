"""`hoverfuse evaluate` refuses a ground truth that covers less than 90 % of the run (most likely the wrong
sequence), and with --allow-partial-groundtruth scores the covered part with a loud warning.

The coverage is compared with the fraction of ground-truth rows kept (the rows are evenly spaced and the
run spans the same time), and the exit codes, messages and report keys with docs/pipeline.md.
"""
import json
import shutil

import pytest

from hoverfuse.pyref.app.cli import main as cli
from hoverfuse.pyref.evaluation import evaluate
from hoverfuse.pyref.sim.simulator import simulate


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("coverage")
    seq = simulate(root / "hover", duration=2.0, seed=9)
    assert cli(["run", str(seq), "--out", str(root / "run"), "--no-progress"]) == 0
    return seq, root / "run"


def truncated(seq, root, keep: float):
    """A copy of the sequence whose ground truth keeps its first ``keep`` fraction of rows."""
    out = shutil.copytree(seq, root / f"gt{keep}")
    csv = out / "mav0" / "state_groundtruth_estimate0" / "data.csv"
    lines = csv.read_text().splitlines()
    csv.write_text("\n".join(lines[:1 + int(keep * (len(lines) - 1))]) + "\n")
    return out


def test_a_full_groundtruth_passes_silently(short_run, tmp_path, capsys):
    seq, run = short_run
    assert cli(["evaluate", str(run), "--groundtruth", str(seq), "--out", str(tmp_path / "e"), "--no-plots"]) == 0
    assert "WARNING" not in capsys.readouterr().err
    assert "groundtruth_coverage" not in json.loads((tmp_path / "e" / "report.json").read_text())


def test_a_groundtruth_covering_half_the_run_is_refused(short_run, tmp_path, capsys):
    seq, run = short_run
    gt = truncated(seq, tmp_path, 0.5)
    assert cli(["evaluate", str(run), "--groundtruth", str(gt), "--out", str(tmp_path / "e"), "--no-plots"]) == 2
    err = capsys.readouterr().err
    assert "the ground truth covers 4" in err or "the ground truth covers 5" in err
    assert "at least 90 % needed" in err and "--allow-partial-groundtruth" in err
    assert not (tmp_path / "e" / "report.json").exists()


def test_allow_partial_groundtruth_scores_with_a_loud_warning(short_run, tmp_path, capsys):
    seq, run = short_run
    gt = truncated(seq, tmp_path, 0.5)
    assert cli(["evaluate", str(run), "--groundtruth", str(gt), "--out", str(tmp_path / "e"), "--no-plots",
                "--allow-partial-groundtruth"]) == 0
    err = capsys.readouterr().err
    assert "hoverfuse evaluate: WARNING: " in err and "scoring the covered part only" in err
    report = json.loads((tmp_path / "e" / "report.json").read_text())
    assert 0.45 < report["groundtruth_coverage"] < 0.55
    assert "WARNING: the ground truth covers only" in (tmp_path / "e" / "report.md").read_text()


def test_coverage_is_the_overlap_over_the_run_span():
    def head(run, gt):
        return {"time_span": {"run": run, "groundtruth": gt}}
    assert evaluate.groundtruth_coverage(head([0.0, 10.0], [-1.0, 11.0])) == 1.0
    assert evaluate.groundtruth_coverage(head([0.0, 10.0], [1.0, 9.0])) == pytest.approx(0.8)
    assert evaluate.groundtruth_coverage(head([0.0, 10.0], [20.0, 30.0])) == 0.0
    assert evaluate.groundtruth_coverage(head([0.0, 0.0], [-1.0, 1.0])) == 1.0
