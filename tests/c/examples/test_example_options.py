"""hf_example's command line: --help (and -h with no value after it) prints the usage on stdout and exits 0,
and each bad argument exits 2 (1: a file that cannot be opened) with a stderr line that names it, compared
with the expected text; the float and double builds alike, and -c/-v named as float-only in the double."""
import subprocess

import pytest

USAGE = ("usage: hf_example [-g gyro_sigma] [-a accel_sigma] [-h heading_sigma] [-c CAMERA_DIR "
         "[-v paper|improved]] [FILE]")


def run(exe, *args, stdin=""):
    return subprocess.run([str(exe), *args], input=stdin, capture_output=True, text=True, timeout=30)


@pytest.fixture(params=["float", "double"])
def exe(request):
    return request.getfixturevalue("example" if request.param == "float" else "example_double")


@pytest.mark.parametrize("args", [["--help"], ["-h"], ["-g", "0.01", "-h"], ["--help", "no-such-file.csv"]])
def test_help_prints_the_usage_and_exits_0(exe, args):
    r = run(exe, *args)
    assert r.returncode == 0 and r.stderr == ""
    lines = r.stdout.splitlines()
    assert lines[0] == USAGE and any(line.lstrip().startswith("-c CAMERA_DIR") for line in lines)
    assert "hoverfuse export-c-input SEQ DIR" in r.stdout  # where a camera folder comes from


@pytest.mark.parametrize("args, code, first", [
    (["--hlep"], 2, "hf_example: unknown option --hlep"),
    (["-x", "in.csv"], 2, "hf_example: unknown option -x"),
    (["-g"], 2, "hf_example: -g needs a value"),
    (["-a", "abc"], 2, "hf_example: -a takes a number, not 'abc'"),
    (["-h", "in.csv"], 2, "hf_example: -h takes a number, not 'in.csv'"),
    (["-g", "0.1x"], 2, "hf_example: -g takes a number, not '0.1x'"),
    (["-", "second.csv"], 2, "hf_example: one input file only, 'second.csv' is a second"),
    (["no-such-file.csv"], 1, "hf_example: cannot open no-such-file.csv"),
])
def test_a_bad_argument_is_named(exe, args, code, first):
    r = run(exe, *args)
    assert r.returncode == code and r.stdout == ""
    lines = r.stderr.splitlines()
    assert lines[0] == first
    if code == 2:
        assert lines[1:] == [USAGE, "(hf_example --help for the options)"]


def test_camera_options_are_checked(example, example_double):
    r = run(example, "-v", "fast")
    assert r.returncode == 2 and r.stderr.splitlines()[0] == "hf_example: -v takes paper or improved, not 'fast'"
    assert run(example, "-c").stderr.splitlines()[0] == "hf_example: -c needs a value"
    r = run(example_double, "-c", "cam")
    assert r.returncode == 2
    assert r.stderr == "hf_example: -c needs the float build (the visual yaw is float only)\n"


def test_values_and_stdin_still_work(exe):
    """Negative and exponent values are numbers, "-" is stdin: one estimate line per sample, status 0."""
    r = run(exe, "-g", "1e-3", "-a", "0.5", "-h", "-0.2", "-", stdin="1000,0,0,0,0,0,9.81\n")
    assert r.returncode == 2 and "invalid settings" in r.stderr  # a negative sigma reaches hf_ekf_setup
    r = run(exe, "-g", "1e-3", "-h", "0.2", "-", stdin="1000,0,0,0,0,0,9.81\n2000000,0,0,0,0,0,9.81\n")
    assert r.returncode == 0, r.stderr
    rows = r.stdout.splitlines()[1:]
    assert [row.split(",")[0] for row in rows] == ["1000", "2000000"] and all(row.endswith(",0") for row in rows)
