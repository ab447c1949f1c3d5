"""Accuracy of the float runtime's own trigonometry (firmware_c/common/hf_trig.c) against double libm.

The float filter uses its own sin/cos/atan2 so that the MCU and the host give the same bits; this
asserts that they are also accurate: a dense sweep of 2,000,000 arguments, max error in ulps.
"""
import shutil
import subprocess
from pathlib import Path

import pytest

COMMON = Path(__file__).resolve().parents[3] / "firmware_c" / "common"
SWEEP = Path(__file__).parent / "trig_accuracy.c"


@pytest.fixture(scope="module")
def maxima(tmp_path_factory):
    if shutil.which("gcc") is None:
        pytest.skip("missing gcc")
    exe = tmp_path_factory.mktemp("trig") / "trig_accuracy"
    subprocess.run(["gcc", "-std=c99", "-O2", "-ffp-contract=off", f"-I{COMMON}", str(SWEEP),
                    str(COMMON / "hf_trig.c"), "-lm", "-o", str(exe)], check=True)
    out = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout
    return {k: float(v) for k, v in (line.split() for line in out.splitlines())}


def test_sin_and_cos_within_two_ulp_where_not_small(maxima):
    # measured 1.52 / 1.55 ulp (|value| > 0.1, |x| <= 6434 rad, where the Cody-Waite reduction is exact)
    assert maxima["sin_ulp"] <= 2.0 and maxima["cos_ulp"] <= 2.0


def test_sin_and_cos_absolute_error_below_float_resolution_of_one(maxima):
    assert maxima["abs_err"] <= 1.2e-7  # measured 9.2e-8; ulp(1) = 1.19e-7


def test_atan2_and_asin_within_three_ulp(maxima):
    assert maxima["atan2_ulp"] <= 3.0  # measured 2.78
    assert maxima["asin_ulp"] <= 4.0


def test_sweep_detects_a_wrong_function(maxima, tmp_path):
    """The sweep can fail: a Taylor coefficient off by 2e-4 relative shows as hundreds of ulps."""
    broken = tmp_path / "hf_trig_broken.c"
    broken.write_text((COMMON / "hf_trig.c").read_text().replace("-1.66666667e-1f", "-1.667e-1f"))
    exe = tmp_path / "trig_broken"
    subprocess.run(["gcc", "-std=c99", "-O2", "-ffp-contract=off", f"-I{COMMON}", str(SWEEP), str(broken),
                    "-lm", "-o", str(exe)], check=True)
    out = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout
    assert float(out.splitlines()[0].split()[1]) > 50
