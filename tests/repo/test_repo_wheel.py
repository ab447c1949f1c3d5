"""`pip install .`'s wheel (setup.py) carries the C libraries that `hoverfuse run` loads by default, and an
install of it runs with no compiler.

- The wheel's prebuilt/ files are compared with the keys of firmware_c/libraries.py's prebuilt() Specs
  computed from this checkout: the same sources and flags as the bindings', one library per Spec.
- The installed `hoverfuse simulate` and `hoverfuse run`, with PATH lacking gcc and cc and CC naming no
  program, are compared with success, and the paths the installed bindings return with the wheel's
  prebuilt/ (the per-user cache stays empty: nothing was compiled).
- A variant the wheel does not carry (--precision double) ends in one line naming the Python backends.

The wheel is built once, from a copy of the package's folders (the checkout gets no build/ folder), with
`pip wheel --no-build-isolation --no-index` (this venv's setuptools, nothing downloaded), and installed with
`pip install --target`.
"""
import json
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

from support.tools import require_tools
from hoverfuse.firmware_c import libraries, shared_library

REPO = Path(__file__).resolve().parents[2]
PACKAGE_FOLDERS = ("model", "codegen", "firmware_c", "pyref")  # pyproject.toml's package-dir
NO_CC = "/nonexistent/cc"


def _pip(*args, cwd=None):
    cmd = [sys.executable, "-m", "pip", "-q", *args]
    run = subprocess.run(cmd, capture_output=True, text=True, cwd=cwd)
    assert run.returncode == 0, f"{' '.join(cmd)}\n{run.stdout}\n{run.stderr}"


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    """(the built wheel, the folder it is installed into)."""
    require_tools("gcc")
    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"
    for name in PACKAGE_FOLDERS:
        shutil.copytree(REPO / name, src / name,
                        ignore=shutil.ignore_patterns("__pycache__", "build", "prebuilt", "*.so", "*.o", "*.a"))
    for name in ("pyproject.toml", "setup.py", "README.md"):
        shutil.copy2(REPO / name, src / name)
    _pip("wheel", str(src), "--no-deps", "--no-build-isolation", "--no-index", "-w", str(tmp / "dist"))
    (built,) = (tmp / "dist").glob("*.whl")
    _pip("install", "--no-deps", "--no-index", "--target", str(tmp / "site"), str(built))
    return built, tmp / "site"


def test_the_wheel_carries_the_default_runs_libraries(wheel):
    """One lib<name>.so and lib<name>.key per prebuilt() Spec, in the folder of its key (the key of this
    checkout's sources and flags, so the installed bindings' key matches), and a platform wheel tag."""
    built, _ = wheel
    specs = libraries.prebuilt()
    keys = {spec.name: [] for spec in specs}
    for spec in specs:
        keys[spec.name].append(shared_library.content_key(spec.sources, spec.headers, spec.flags))
    expected = {f"hoverfuse/firmware_c/prebuilt/{key[:16]}/lib{name}.{ext}"
                for name, ks in keys.items() for key in ks for ext in ("so", "key")}
    with zipfile.ZipFile(built) as z:
        names = {n for n in z.namelist() if "/prebuilt/" in n}
        assert names == expected
        for name, ks in keys.items():
            for key in ks:
                stamp = z.read(f"hoverfuse/firmware_c/prebuilt/{key[:16]}/lib{name}.key").decode()
                assert stamp.splitlines()[0] == key
    assert {"hoverfuse_bias_float", "hoverfuse_float", "hfvisual"} == set(keys)
    assert built.name.endswith(f"-py3-none-{sysconfig.get_platform().replace('-', '_').replace('.', '_')}.whl")


def _no_compiler_env(site: Path, tmp: Path) -> dict:
    env = {"PATH": str(site / "bin"), "PYTHONPATH": str(site), "HOME": str(tmp), "CC": NO_CC,
           "XDG_CACHE_HOME": str(tmp / "xdg")}
    assert shutil.which("gcc", path=env["PATH"]) is None and shutil.which("cc", path=env["PATH"]) is None
    return env


PROBE = """
import hoverfuse.firmware_c as f
from hoverfuse.firmware_c import bias_binding, binding, visual_binding
print(f.__file__)
for path in (bias_binding.build("float"), binding.build("float"), visual_binding.build()):
    print(path)
"""


def test_the_installed_run_needs_no_compiler(wheel, tmp_path):
    _, site = wheel
    env = _no_compiler_env(site, tmp_path)
    hoverfuse = str(site / "bin" / "hoverfuse")
    for cmd in ([hoverfuse, "simulate", str(tmp_path / "seq"), "--duration", "2"],
                [hoverfuse, "run", str(tmp_path / "seq"), "--out", str(tmp_path / "run"), "--no-progress"]):
        run = subprocess.run(cmd, capture_output=True, text=True, env=env)
        assert run.returncode == 0, run.stderr
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert (summary["config"]["backend"], summary["visual_backend"]) == ("c", "c")
    probe = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, env=env, check=True)
    package, *paths = probe.stdout.split()
    assert Path(package).parent == site / "hoverfuse" / "firmware_c"  # the installed copy, not the checkout
    assert [Path(p).parent.parent for p in paths] == [site / "hoverfuse" / "firmware_c" / "prebuilt"] * 3
    assert not (tmp_path / "xdg" / "hoverfuse").exists()


def test_a_variant_it_does_not_carry_is_one_line(wheel, tmp_path):
    _, site = wheel
    env = _no_compiler_env(site, tmp_path)
    subprocess.run([str(site / "bin" / "hoverfuse"), "simulate", str(tmp_path / "seq"), "--duration", "2"],
                   capture_output=True, env=env, check=True)
    run = subprocess.run([str(site / "bin" / "hoverfuse"), "run", str(tmp_path / "seq"), "--out",
                          str(tmp_path / "run"), "--precision", "double"], capture_output=True, text=True, env=env)
    assert run.returncode == 2
    assert run.stderr.count("\n") == 1 and "Traceback" not in run.stderr
    assert run.stderr.startswith("hoverfuse run: error: libhoverfuse_bias_double.so is not prebuilt")
    assert run.stderr.rstrip().endswith("--backend python --visual-backend python")
