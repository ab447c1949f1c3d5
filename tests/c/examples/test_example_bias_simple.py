"""firmware_c/examples/hf_bias_simple.c, the recommended filter's smallest loop, built by the Makefile in both
precisions (CMake builds it with the others: test_example_simple.py), learns a known gyro bias.

The example turns a level, still IMU at 0.1 rad/s about body z for 10 s with a constant gyro bias
(0.004, -0.003, 0.002) rad/s and the true yaw every 10th sample: the expected attitude is roll = pitch = 0,
yaw = 0.1 t, q0 = cos(yaw / 2) at zero tilt, and the bias estimate approaches the true one.
Bounds, from the run at t = 10 s (the same in float and double to the printed digits): |roll|, |pitch|
1.1e-3 rad measured (the tilt the x/y bias caused before it was learnt, decaying) -> 3e-3; yaw 4.4e-5 rad
-> 2e-4; the bias error 5.2e-4 rad/s on y -> 1.5e-3, the z bias (observed through the headings) 1e-5 ->
1e-4; and at every printed second the tilt (worst 4.9e-3 measured, at 5 s) within 1e-2 and the yaw
(worst 7.6e-4, at 1 s) within 2e-3.
"""
import math
import re
import subprocess

import pytest

from support.tools import require_tools

LINE = re.compile(r"t (\S+) s: roll (\S+), pitch (\S+), yaw (\S+) rad; q0 (\S+); gyro bias (\S+) (\S+) (\S+) rad/s")
BIAS = (0.004, -0.003, 0.002)


def rows_of(stdout):
    return [tuple(map(float, m.groups())) for m in map(LINE.fullmatch, stdout.splitlines()) if m]


@pytest.mark.parametrize("precision", ["float", "double"])
def test_the_bias_example_learns_the_bias_and_tracks_the_rate(fresh_firmware, precision):
    require_tools("make", "gcc")
    target = f"build/{precision}/hf_bias_simple"
    build = subprocess.run(["make", "-C", str(fresh_firmware), f"PRECISION={precision}", target],
                           capture_output=True, text=True)
    assert build.returncode == 0 and "warning" not in build.stderr, build.stderr
    run = subprocess.run([str(fresh_firmware / target)], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    rows = rows_of(run.stdout)
    assert [r[0] for r in rows] == [float(s) for s in range(1, 11)], run.stdout
    for t, roll, pitch, yaw, q0, *_ in rows:
        assert abs(roll) <= 1e-2 and abs(pitch) <= 1e-2, t
        assert yaw == pytest.approx(0.1 * t, abs=2e-3), t
    t, roll, pitch, yaw, q0, bx, by, bz = rows[-1]
    assert abs(roll) <= 3e-3 and abs(pitch) <= 3e-3
    assert yaw == pytest.approx(1.0, abs=2e-4) and q0 == pytest.approx(math.cos(0.5), abs=1e-4)
    assert bx == pytest.approx(BIAS[0], abs=1.5e-3) and by == pytest.approx(BIAS[1], abs=1.5e-3)
    assert bz == pytest.approx(BIAS[2], abs=1e-4)
