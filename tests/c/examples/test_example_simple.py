"""firmware_c/examples/hf_simple.c, built by the Makefile and by CMake, tracks a known motion.

The example turns a level, still IMU at 0.1 rad/s about body z for 10 s: the expected attitude is
roll = pitch = 0 and yaw = 0.1 t, independent of the filter.
"""
import re
import shutil
import subprocess

import pytest

from support.tools import copy_firmware

LINE = re.compile(r"t (\S+) s: roll (\S+), pitch (\S+), yaw (\S+) rad")


def check_output(stdout):
    rows = [tuple(map(float, m.groups())) for m in map(LINE.fullmatch, stdout.splitlines()) if m]
    assert [t for t, *_ in rows] == [float(s) for s in range(1, 11)], stdout
    for t, roll, pitch, yaw in rows:
        assert abs(roll) <= 1e-6 and abs(pitch) <= 1e-6, (t, roll, pitch)
        assert yaw == pytest.approx(0.1 * t, abs=1e-5), t


@pytest.fixture
def sources(tmp_path):
    work = tmp_path / "firmware_c"
    copy_firmware(work)
    return work


@pytest.mark.skipif(shutil.which("make") is None or shutil.which("gcc") is None, reason="missing make or gcc")
@pytest.mark.parametrize("precision", ["float", "double"])
def test_makefile_builds_the_simple_example_and_it_tracks_a_constant_rate(sources, precision):
    build = subprocess.run(["make", "-C", str(sources), f"PRECISION={precision}", f"build/{precision}/hf_simple"],
                           capture_output=True, text=True)
    assert build.returncode == 0 and "warning" not in build.stderr, build.stderr
    run = subprocess.run([str(sources / "build" / precision / "hf_simple")], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    check_output(run.stdout)


@pytest.mark.skipif(shutil.which("cmake") is None or shutil.which("gcc") is None, reason="missing cmake or gcc")
def test_cmake_builds_both_examples(sources, tmp_path):
    out = tmp_path / "cmake-build"
    for cmd in (["cmake", "-S", str(sources), "-B", str(out)], ["cmake", "--build", str(out)]):
        result = subprocess.run(cmd, capture_output=True, text=True)
        assert result.returncode == 0, result.stdout + result.stderr
    assert (out / "hf_example").exists() and (out / "hf_bias_simple").exists()
    run = subprocess.run([str(out / "hf_simple")], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    check_output(run.stdout)
