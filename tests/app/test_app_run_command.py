"""run_command: `hoverfuse run SEQ1 SEQ2 … --jobs N`: one folder each, the same outputs as one at a time, a table of all."""
import filecmp
import json

from hoverfuse.pyref.app.cli import main as cli
from hoverfuse.pyref.app.run_command import output_names
from hoverfuse.pyref.sim.simulator import simulate


def test_parallel_runs_equal_single_runs_and_are_tabled(tmp_path, capsys):
    a = simulate(tmp_path / "a" / "hover", duration=2.0, seed=1)
    b = simulate(tmp_path / "b" / "hover", duration=2.0, seed=2)  # the same folder name: made unique
    missing = tmp_path / "nowhere"
    assert cli(["run", str(a), str(b), str(missing), "--out", str(tmp_path / "all"), "--jobs", "2", "--no-progress"]) == 1
    table = capsys.readouterr().out
    assert cli(["run", str(b), "--out", str(tmp_path / "single"), "--no-progress"]) == 0
    for name in ("fused.tum", "estimates.csv", "visual_yaw.csv"):
        assert filecmp.cmp(tmp_path / "single" / name, tmp_path / "all" / "hover_2" / name, shallow=False)
    rows = json.loads((tmp_path / "all" / "runs.json").read_text())
    assert [r["out"].rsplit("/", 1)[-1] for r in rows] == ["hover", "hover_2", "nowhere"]
    assert rows[0]["imu_samples"] == 400 and rows[1]["heading_updates"] == 38
    assert "error" in rows[2] and "nowhere" in rows[2]["error"]
    assert (tmp_path / "all" / "runs.md").read_text() == table
    assert "error:" in table


def test_output_names_are_unique():
    assert output_names(["x/seq", "y/seq", "z/run.bag", "seq"]) == ["seq", "seq_2", "run", "seq_3"]
    # a source already named like a suffixed one must not share its folder
    assert output_names(["x/a", "y/a", "z/a_2"]) == ["a", "a_2", "a_2_2"]
