"""The health check's margin: after every step the runtime (hf_ekf.c healthy()) refuses a Σ whose LDLᵀ pivot
is below HF_PIVOT_MIN of its diagonal entry, 1e-6 in float and 1e-10 in double (README, Validation).

The state is built through the binding's ctypes struct: q = 1 and a Σ that is symmetric and positive
definite, with one pivot a factor 0.8 below or 1.25 above the floor. The step is a prediction with ω = 0
and a process noise below the precision's resolution, so it returns Σ bit for bit (asserted) and the verdict
is the health check's alone. A copy of the runtime built with the floor at 0 must fail this test.
"""
import re
import subprocess

import numpy as np
import pytest

from support.tools import require_tools
from hoverfuse.firmware_c.binding import HERE as FIRMWARE, CEkf, CLibrary, c_sources, compile_flags

OK, ERR_NUMERIC = 0, 7
FLOOR = {"float": 1e-6, "double": 1e-10}
TINY_GYRO_SIGMA = {"float": 1e-20, "double": 1e-200}  # σ² Δt² is 0 in the precision
DT = 1e-3


def sigma_with_pivot(precision, pivot, ratio):
    """Σ's upper triangle (S00 S01 S02 S11 S12 S22) whose pivot 1 or 2 is `ratio` of its diagonal entry:
    the pivot is Sii − 0.25, exact in either precision (0.5² = 0.25, and Sterbenz for the difference)."""
    real = np.float32 if precision == "float" else np.float64
    diagonal = real(0.25 / (1.0 - ratio))
    upper = [1, 0.5, 0, diagonal, 0, 1] if pivot == 1 else [1, 0, 0, 1, 0.5, diagonal]
    return np.array(upper, dtype=real)


def pivot_ratio(upper):
    """The pivot over its diagonal entry, in exact arithmetic on the stored values."""
    s = upper.astype(np.float64)
    return (s[3] - 0.25) / s[3] if s[1] == 0.5 else (s[5] - 0.25) / s[5]


def step_with_sigma(lib, upper):
    ekf = CEkf(library=lib, gyro_sigma=TINY_GYRO_SIGMA[lib.precision])
    assert ekf.init([0.0, 0.0, 9.81], 0.0) == OK
    ekf._ekf.x[:] = [1.0, 0.0, 0.0, 0.0, *upper]  # q = 1, Σ as given
    before = bytes(ekf._ekf.x)
    status = ekf.predict([0.0, 0.0, 0.0], DT)
    return status, before, bytes(ekf._ekf.x)


def check_floor(lib, pivot):
    floor = FLOOR[lib.precision]
    below = sigma_with_pivot(lib.precision, pivot, 0.8 * floor)
    above = sigma_with_pivot(lib.precision, pivot, 1.25 * floor)
    assert 0.7 * floor < pivot_ratio(below) < 0.9 * floor and 1.1 * floor < pivot_ratio(above) < 1.4 * floor
    for upper in (below, above):  # both positive definite: the refusal is the margin, not definiteness
        np.linalg.cholesky(np.array([[upper[0], upper[1], upper[2]], [upper[1], upper[3], upper[4]],
                                     [upper[2], upper[4], upper[5]]], dtype=np.float64))
    status, before, after = step_with_sigma(lib, above)
    assert status == OK and after == before, "a pivot above the floor must be accepted, Σ unchanged"
    status, before, after = step_with_sigma(lib, below)
    assert status == ERR_NUMERIC, f"a pivot of {pivot_ratio(below):.2e} < {floor:.0e} was accepted"
    assert after == before


@pytest.mark.parametrize("pivot", [1, 2])
@pytest.mark.parametrize("precision", ["float", "double"])
def test_a_pivot_below_the_floor_is_refused_and_one_above_accepted(clib_float, clib_double, precision, pivot):
    check_floor(clib_double if precision == "double" else clib_float, pivot)


@pytest.mark.parametrize("precision", ["float", "double"])
def test_the_check_fails_on_a_runtime_without_the_floor(tmp_path, precision):
    """The same check against hf_ekf.c with HF_PIVOT_MIN (common/hf_macros.h) set to 0: it must fail, or it
    proves nothing. The patched header comes first on the include path."""
    require_tools("gcc")
    source = (FIRMWARE / "common" / "hf_macros.h").read_text()
    patched, n = re.subn(r"(#define HF_PIVOT_MIN )\S+", r"\g<1>0", source)
    assert n == 2, "common/hf_macros.h no longer defines HF_PIVOT_MIN once per precision"
    (tmp_path / "hf_macros.h").write_text(patched)
    lib_path = tmp_path / f"libfloor0_{precision}.so"
    subprocess.run(["gcc", f"-I{tmp_path}", *compile_flags(precision), "-shared", "-o", str(lib_path),
                    *map(str, c_sources(precision)), "-lm"], check=True)
    lib = CLibrary(precision, path=lib_path)
    for pivot in (1, 2):
        with pytest.raises(AssertionError, match="was accepted"):
            check_floor(lib, pivot)
