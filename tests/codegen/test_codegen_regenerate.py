"""The generated C: byte-identical regeneration, banner, and float purity checked mechanically."""
import re
import shutil
import subprocess

import casadi
import pytest

from hoverfuse.codegen import refresh
from hoverfuse.codegen.generate import render, source_hash as model_hash
from hoverfuse.firmware_c import manifest
from hoverfuse.firmware_c.binding import STRICT_CFLAGS
from hoverfuse.model.ekf import FilterOptions
from hoverfuse.pyref.app.cli import main as cli
from support.purity import DOUBLE_LIBM, assert_float_object
from support.tools import copy_firmware, require_tools

KERNEL_FILES = ["hf_bias_kernels.c", "hf_bias_kernels.h", "hf_kernels.c", "hf_kernels.h"]  # generate's output

# What the float units may call: float libm, memcpy/memset, and each other.
FLOAT_OK = {name + "f" for name in DOUBLE_LIBM} | {"memcpy", "memset", "hfk_init", "hfk_predict",
                                                   "hfk_update_accel", "hfk_update_heading", "hfk_covariance",
                                                   "hf_trig_sincos", "hf_trig_atan2", "hf_trig_asin",
                                                   "hf_trig_euler"}


def test_checked_in_kernels_equal_a_fresh_generation():
    diffs = refresh.differences()
    assert not diffs, "firmware_c/{ekf,bias}/generated is stale; run python -m hoverfuse.codegen.refresh\n" + diffs[0][:3000]


def test_generation_is_deterministic_and_bannered(tmp_path):
    assert cli(["generate", "--out", str(tmp_path / "a")]) == 0
    assert cli(["generate", "--out", str(tmp_path / "b")]) == 0
    assert sorted(p.name for p in (tmp_path / "a").iterdir()) == KERNEL_FILES  # every kernel set
    for name in KERNEL_FILES:
        a = (tmp_path / "a" / name).read_bytes()
        assert a == (tmp_path / "b" / name).read_bytes()
        head = a.decode().splitlines()[:3]
        assert "DO NOT EDIT" in head[0]
        assert f"CasADi {casadi.__version__}" in head[1] and model_hash() in head[1]


def test_prefix_option_renames_every_external_symbol(tmp_path):
    assert cli(["generate", "--out", str(tmp_path), "--precision", "double", "--prefix", "alt_"]) == 0
    for source in ("hf_kernels.c", "hf_bias_kernels.c"):
        obj = tmp_path / f"{source}.o"
        subprocess.run(["gcc", "-std=c99", "-c", str(tmp_path / source), "-o", str(obj)], check=True)
        defined = _symbols(obj, "--defined-only")
        assert defined and all(s.startswith("alt_") for s in defined), (source, defined)


@pytest.mark.parametrize("precision", ["float", "double"])
def test_generated_kernels_link_with_the_runtime(tmp_path, precision):
    """`hoverfuse generate`'s output, put where the runtime expects its kernels, builds the library and both
    filters' examples, which then run and track their motion (the examples' own tests check the figures)."""
    require_tools("make", "gcc")
    work = tmp_path / "firmware_c"
    copy_firmware(work, "generated")
    out = tmp_path / "generated"
    assert cli(["generate", "--out", str(out), "--precision", precision]) == 0
    for module, names in (("ekf", ("hf_kernels.c", "hf_kernels.h")), ("bias", ("hf_bias_kernels.c", "hf_bias_kernels.h"))):
        (work / module / "generated" / precision).mkdir(parents=True)
        for name in names:
            shutil.copy(out / name, work / module / "generated" / precision / name)
    for example in ("hf_simple", "hf_bias_simple"):
        target = f"build/{precision}/{example}"
        build = subprocess.run(["make", "-C", str(work), f"PRECISION={precision}", target], capture_output=True, text=True)
        assert build.returncode == 0, build.stderr
        run = subprocess.run([str(work / target)], capture_output=True, text=True)
        assert run.returncode == 0 and run.stdout.count("yaw") == 10, run.stdout + run.stderr


def test_options_change_the_kernels():
    base = render("double")["hf_kernels.c"]
    exact = render("double", options=FilterOptions(transition="exact"))["hf_kernels.c"]
    paper = render("double", options=FilterOptions(heading="paper"))["hf_kernels.c"]
    assert "transition=exact" in exact and exact != base and paper != base
    with pytest.raises(ValueError):
        FilterOptions(transition="euler")


def test_float_source_has_no_double_literal_or_call():
    code = render("float")["hf_kernels.c"]
    body = "\n".join(ln for ln in code.splitlines() if not ln.lstrip().startswith(("/*", "*", "#")))
    bare_literals = re.findall(r"(?<![\w.])(\d+\.\d*(?:e[+-]?\d+)?)(?![\w.])", body)
    assert bare_literals == []
    calls = set(re.findall(r"\b([a-z0-9]+)\(", body))
    assert not calls & DOUBLE_LIBM


def _symbols(obj, which="--undefined-only"):
    out = subprocess.run(["nm", which, str(obj)], capture_output=True, text=True, check=True).stdout
    return {line.split()[-1] for line in out.splitlines() if line.strip() and line.split()[-2] in "TUtu"}


@pytest.mark.parametrize("opt", ["-O0", "-O2", "-Os"])
def test_float_build_is_warning_free_and_uses_no_double_math(tmp_path, opt):
    """-Werror with -Wconversion -Wdouble-promotion, then the objects themselves: no double libm symbol
    and no double-precision instruction anywhere in the code."""
    for src in manifest.sources("ekf", "float"):  # common/ and ekf/ sources.mk
        obj = tmp_path / (src.stem + ".o")
        result = subprocess.run(["gcc", "-std=c99", *STRICT_CFLAGS, opt, *manifest.include_flags("ekf", "float"),
                                 "-c", str(src), "-o", str(obj)], capture_output=True, text=True)
        assert result.returncode == 0 and result.stderr == "", result.stderr
        assert_float_object(obj, allowed=FLOAT_OK)  # tests/support/purity.py: symbols and instructions, any arch


def test_makefile_builds_library_and_example_warning_free(tmp_path):
    work = tmp_path / "firmware_c"
    copy_firmware(work)
    for precision in ("float", "double"):
        result = subprocess.run(["make", "-C", str(work), f"PRECISION={precision}"],
                                capture_output=True, text=True)
        assert result.returncode == 0, result.stderr
        assert "warning" not in result.stderr
        assert (work / "build" / precision / "libhoverfuse.a").exists()
