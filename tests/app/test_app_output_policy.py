"""One output rule for simulate, run, convert and evaluate (pyref/output_folder.py), command by command.

Each test compares what is on disk after a command (exit code, message, files) with the rule in
docs/pipeline.md: an existing file as OUT is a clear error; a non-empty OUT needs --overwrite, which
replaces what that command wrote and keeps anything else; a failing command leaves nothing behind; a
successful run writes the same bytes as the library's run().
"""
import filecmp
import json

import pytest

from hoverfuse.pyref import output_folder
from hoverfuse.pyref.app.cli import main as cli
from hoverfuse.pyref.app.fusion import RunConfig, run
from hoverfuse.pyref.sim.simulator import simulate
from support.bags import write_bag

OUTPUTS = ("fused.tum", "imu_only.tum", "estimates.csv", "estimates_imu_only.csv", "visual_yaw.csv")


@pytest.fixture(scope="module")
def seq(tmp_path_factory):
    return simulate(tmp_path_factory.mktemp("policy") / "hover", duration=2.0, seed=6)


def leftovers(folder):
    """Temporary folders of the rule left next to OUT (none may survive a command)."""
    return sorted(p.name for p in folder.iterdir() if ".partial-" in p.name or ".old-" in p.name)


def run_cmd(src, out, *extra):
    return cli(["run", str(src), "--out", str(out), "--no-progress", *extra])


COMMANDS = {  # command -> argv writing into OUT
    "simulate": lambda seq, out: ["simulate", str(out), "--duration", "0.5"],
    "run": lambda seq, out: ["run", str(seq), "--out", str(out), "--no-progress"],
    "evaluate": lambda seq, out: ["evaluate", str(seq.parent / "base_run"), "--groundtruth", str(seq),
                                  "--out", str(out), "--no-plots"],
}


@pytest.fixture(scope="module")
def base_run(seq):
    assert run_cmd(seq, seq.parent / "base_run") == 0
    return seq.parent / "base_run"


@pytest.mark.parametrize("command", list(COMMANDS))
def test_an_existing_file_as_out_is_a_clear_error(seq, base_run, tmp_path, capsys, command):
    out = tmp_path / "a_file"
    out.write_text("mine\n")
    assert cli(COMMANDS[command](seq, out)) == 2
    err = capsys.readouterr().err
    assert f"{out} is a file, not a folder" in err and "Errno" not in err
    assert out.read_text() == "mine\n" and leftovers(tmp_path) == []


@pytest.mark.parametrize("command", list(COMMANDS))
def test_a_non_empty_out_needs_overwrite_which_keeps_other_files(seq, base_run, tmp_path, capsys, command):
    out = tmp_path / "out"
    assert cli(COMMANDS[command](seq, out)) == 0
    before = sorted(p.name for p in out.iterdir())
    (out / "notes.txt").write_text("mine\n")
    assert cli(COMMANDS[command](seq, out)) == 2
    assert f"{out} already exists and is not empty: give --overwrite" in capsys.readouterr().err
    assert cli([*COMMANDS[command](seq, out), "--overwrite"]) == 0
    assert sorted(p.name for p in out.iterdir()) == sorted([*before, "notes.txt"])
    assert (out / "notes.txt").read_text() == "mine\n" and leftovers(tmp_path) == []


def test_run_overwrite_clears_a_stale_eval(seq, base_run, tmp_path):
    out = tmp_path / "out"
    assert run_cmd(seq, out) == 0
    assert cli(["evaluate", str(out), "--groundtruth", str(seq), "--no-plots"]) == 0
    assert (out / "eval" / "report.json").is_file()
    assert run_cmd(seq, out, "--overwrite") == 0
    assert not (out / "eval").exists()


def test_a_failing_run_leaves_nothing_half_written(seq, tmp_path):
    """A bag run that fails after its conversion (no calibration) leaves no OUT/sequence, no OUT at all;
    into an existing OUT with --overwrite, the previous run stays as it was."""
    bag = write_bag(seq, tmp_path / "hover.bag", ros=1, images="mono8")
    assert run_cmd(bag, tmp_path / "out") == 2
    assert not (tmp_path / "out").exists() and leftovers(tmp_path) == []
    assert run_cmd(seq, tmp_path / "prev") == 0
    before = (tmp_path / "prev" / "estimates.csv").read_bytes()
    assert run_cmd(bag, tmp_path / "prev", "--overwrite") == 2
    assert (tmp_path / "prev" / "estimates.csv").read_bytes() == before and leftovers(tmp_path) == []


def test_a_failing_convert_leaves_nothing(seq, tmp_path):
    """Not even the parent folders it had to make for OUT."""
    bag = write_bag(seq, tmp_path / "hover.bag", ros=1, images="mono8")
    assert cli(["convert", str(bag), str(tmp_path / "new" / "deep" / "asl")]) == 2  # no calibration
    assert not (tmp_path / "new").exists() and leftovers(tmp_path) == []


def test_convert_follows_the_rule(seq, tmp_path, capsys):
    bag = write_bag(seq, tmp_path / "hover.bag", ros=1, images="mono8")
    calibration = ["--calibration", str(seq / "mav0" / "cam0" / "sensor.yaml")]
    assert cli(["convert", str(bag), str(tmp_path / "asl"), *calibration]) == 0
    assert cli(["convert", str(bag), str(tmp_path / "asl"), *calibration]) == 2
    assert "is not empty: give --overwrite" in capsys.readouterr().err
    assert cli(["convert", str(bag), str(tmp_path / "asl"), *calibration, "--overwrite"]) == 0
    assert sorted(p.name for p in (tmp_path / "asl").iterdir()) == ["mav0"] and leftovers(tmp_path) == []


def test_the_cli_run_writes_the_bytes_of_the_library_run(seq, base_run, tmp_path):
    run(seq, tmp_path / "lib", RunConfig(progress=False))
    assert [n for n in OUTPUTS if not filecmp.cmp(base_run / n, tmp_path / "lib" / n, shallow=False)] == []


def test_many_sequences_are_built_aside_and_name_their_final_folders(seq, tmp_path):
    out = tmp_path / "all"
    assert cli(["run", str(seq), str(tmp_path / "nowhere"), "--out", str(out), "--no-progress"]) == 1
    rows = json.loads((out / "runs.json").read_text())
    assert [r["out"] for r in rows] == [str(out / "hover"), str(out / "nowhere")]
    assert (out / "hover" / "fused.tum").is_file() and not (out / "nowhere").exists()
    assert leftovers(tmp_path) == []


def test_commit_replaces_only_owned_entries(tmp_path):
    out, tmp = tmp_path / "out", tmp_path / "new"
    for folder, names in ((out, ("a.txt", "old.txt", "keep.txt")), (tmp, ("a.txt", "b.txt"))):
        folder.mkdir()
        for n in names:
            (folder / n).write_text(f"{folder.name} {n}")
    output_folder.commit(tmp, out, owned=lambda e: e.name == "old.txt")
    assert {p.name: p.read_text() for p in out.iterdir()} == {"a.txt": "new a.txt", "b.txt": "new b.txt",
                                                              "keep.txt": "out keep.txt"}
    assert not tmp.exists()
