"""The CI machinery itself: the minimum-version constraints generator, the CI=true strictness, and that
.ci/run installs every tool the ARM tests run."""
import importlib.util
import json
import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from support.tools import REPO
from support.tools import ARM_TOOLS

CI_RUN = REPO / ".ci" / "run"


def _generator():
    spec = importlib.util.spec_from_file_location("min_constraints", REPO / ".ci" / "min_constraints.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _pyproject(tmp_path, dependencies, test):
    path = tmp_path / "pyproject.toml"
    path.write_text(textwrap.dedent(f"""\
        [project]
        name = "x"
        dependencies = {json.dumps(dependencies)}
        [project.optional-dependencies]
        test = {json.dumps(test)}
        other = ["never-pinned>=1"]
        """))
    return path


def test_constraints_pin_every_lower_bound_and_keep_pins(tmp_path):
    path = _pyproject(tmp_path, ["casadi==3.8.2", "numpy>=1.26,<3", "Py_YAML >= 6.0.1", "evo~=1.28"],
                      ["pytest>=8.1", "rosbags[extra]>=0.9.19; python_version >= '3.10'", "numpy>=2.0"])
    lines = _generator().constraints(path, ["test"])
    assert lines == ["casadi==3.8.2", "evo==1.28", "numpy==2.0", "Py_YAML==6.0.1", "pytest==8.1",
                     "rosbags==0.9.19; python_version >= '3.10'"]


def test_constraints_refuse_a_dependency_without_lower_bound(tmp_path):
    path = _pyproject(tmp_path, ["numpy>=1.26"], ["tqdm"])
    with pytest.raises(ValueError, match="tqdm"):
        _generator().constraints(path, ["test"])
    run = subprocess.run([sys.executable, str(REPO / ".ci" / "min_constraints.py"), "--pyproject", str(path)],
                         capture_output=True, text=True)
    assert run.returncode == 1 and "no lower bound" in run.stderr and run.stdout == ""


def test_constraints_of_this_project_cover_every_dependency():
    lines = _generator().constraints(REPO / "pyproject.toml", ["test"])
    names = {re.split(r"[=;]", line)[0].lower() for line in lines}
    assert {"numpy", "opencv-python-headless", "casadi", "pytest", "hypothesis"} <= names
    assert all(re.fullmatch(r"[\w.-]+==[\w.]+(; .*)?", line) for line in lines), lines


def test_ci_run_installs_and_checks_every_arm_tool():
    text = CI_RUN.read_text()
    known = set(re.findall(r"\[([\w.-]+)\]=", text))
    assert set(ARM_TOOLS) <= known, set(ARM_TOOLS) - known
    assert "libnewlib-arm-none-eabi" in text and "-rs" in text


@pytest.mark.parametrize("ci, outcome", [("true", "2 failed, 1 passed"), ("", "1 passed, 2 skipped")])
def test_a_skip_is_an_error_only_under_ci(tmp_path, ci, outcome):
    """A missing tool and a plain pytest.skip both fail the run in CI; elsewhere they skip, with a reason."""
    (tmp_path / "conftest.py").write_text((REPO / "tests" / "conftest.py").read_text())
    (tmp_path / "test_x.py").write_text(textwrap.dedent("""\
        import pytest
        from support.tools import require_tools
        def test_tool():
            require_tools("no-such-tool-hoverfuse")
        def test_plain_skip():
            pytest.skip("some reason")
        def test_runs():
            pass
        """))
    env = dict(os.environ, CI=ci, PYTHONPATH=str(REPO / "tests"))  # the copied conftest imports support/
    run = subprocess.run([sys.executable, "-m", "pytest", "-q", "-rs", "-p", "no:cacheprovider", str(tmp_path)],
                         capture_output=True, text=True, cwd=tmp_path, env=env)
    assert outcome in run.stdout, run.stdout
    assert "no-such-tool-hoverfuse" in run.stdout  # the reason is printed either way
    assert (run.returncode != 0) == (ci == "true")


def test_the_package_ships_the_qemu_plugin_source():
    """hoverfuse.firmware_c.measure builds firmware_c/m4f/qemu_insn_count.c: an installed package needs it."""
    import fnmatch

    data = _generator().tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]
    assert (REPO / "firmware_c" / "m4f" / "qemu_insn_count.c").exists()
    assert any(fnmatch.fnmatch("m4f/qemu_insn_count.c", pattern) for pattern in data["hoverfuse.firmware_c"])


def tools_the_tests_require(root):
    """Every tool a test asks for by name, through require_tools or shutil.which (skipif guards); not the
    made-up names of the tests that check the missing-tool path, nor this file's own sample."""
    names = set()
    for path in root.rglob("*.py"):
        if path.resolve() == Path(__file__).resolve():
            continue
        text = path.read_text(encoding="utf-8")
        for call in re.findall(r"require_tools\(([^)]*)\)", text):
            names |= set(re.findall(r'"([\w.+-]+)"', call.split("hint=")[0]))
        names |= set(re.findall(r'shutil\.which\("([\w.+-]+)"\)', text))
    return {n for n in names if not n.startswith("no-such-")}


def test_ci_run_installs_every_tool_the_tests_require(tmp_path):
    """A fresh machine gets every tool a test requires (a missing one is an error under CI=true)."""
    known = set(re.findall(r"\[([\w.+-]+)\]=", CI_RUN.read_text()))
    assert tools_the_tests_require(REPO / "tests") - known == set()
    (tmp_path / "test_x.py").write_text('require_tools("gcc", "valgrind")\nshutil.which("cmake")\n')
    assert tools_the_tests_require(tmp_path) == {"gcc", "valgrind", "cmake"}  # the reader finds them
