"""`hoverfuse run` with no C compiler (CC naming no program, an empty per-user cache): a C variant that is
neither prebuilt nor cached ends as cli.main's other errors do, its stderr compared with one line that
names the Python backends, exit 2 and no output folder; the Python backends it names then run."""
import shutil

import pytest

from hoverfuse.pyref.app import cli
from hoverfuse.pyref.sim.simulator import simulate

NO_CC = "no-such-compiler-hoverfuse"


@pytest.fixture
def no_compiler(tmp_path, monkeypatch):
    monkeypatch.setenv("CC", NO_CC)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))  # nothing cached: the double build is needed
    assert shutil.which(NO_CC) is None


def test_a_variant_without_a_compiler_is_one_line(tmp_path, capsys, no_compiler):
    seq = simulate(tmp_path / "seq", duration=2.0, seed=1)
    capsys.readouterr()
    rc = cli.main(["run", str(seq), "--out", str(tmp_path / "run"), "--precision", "double", "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 2
    assert err == (f"hoverfuse run: error: libhoverfuse_bias_double.so is not prebuilt for these sources and "
                   f"flags, and there is no C compiler {NO_CC!r} to build it: install gcc or set CC, or run with "
                   f"--backend python --visual-backend python\n")
    assert not (tmp_path / "run").exists()


def test_the_backends_it_names_need_no_compiler(tmp_path, capsys, no_compiler):
    seq = simulate(tmp_path / "seq", duration=2.0, seed=1)
    rc = cli.main(["run", str(seq), "--out", str(tmp_path / "run"), "--precision", "double", "--no-progress",
                   "--backend", "python", "--visual-backend", "python"])
    assert rc == 0 and (tmp_path / "run" / "fused.tum").is_file()
    assert not (tmp_path / "xdg" / "hoverfuse").exists()  # nothing was built or looked up in the cache
