"""The generated kernels' comment blocks, the banner hash and ``refresh --check``'s diff.

The operation counts are checked against CasADi's own instruction list; the parameters against the
C declarations and the runtime's structs in hf_ekf.h.
"""
import re
import shutil

import casadi as ca
import pytest

from hoverfuse.codegen import refresh
from hoverfuse.codegen.generate import CODEGEN_DIR, MODEL_DIR, render, source_hash
from hoverfuse.codegen.kernel_comments import operation
from hoverfuse.firmware_c.binding import HERE as FIRMWARE
from hoverfuse.model import ekf as model_ekf

OPTIONS = [model_ekf.FilterOptions(), model_ekf.FilterOptions(transition="exact"),
           model_ekf.FilterOptions(heading="paper")]
NOT_OPERATIONS = {ca.OP_INPUT, ca.OP_OUTPUT, ca.OP_CONST, ca.OP_PARAMETER}


def comment_of(text, kernel):
    start = text.index(f" * {kernel}\n")
    return text[start:text.index("*/", start)]


@pytest.mark.parametrize("options", OPTIONS, ids=lambda o: f"{o.transition}-{o.heading}")
def test_operation_count_is_casadis_plus_the_shared_reciprocals(options):
    code = render("float", options=options)["hf_kernels.c"]
    for k in model_ekf.attitude_kernels(options):
        name = "hfk_" + k.name()
        casadi_ops = sum(k.instruction_id(i) not in NOT_OPERATIONS for i in range(k.n_instructions()))
        body = code[code.index(f"void {name}("):]
        body = body[:body.index("\n}\n")]
        # Each shared reciprocal r = 1/d adds one division and turns the divisions by d into products.
        reciprocals = len(set(re.findall(r"\br\d+=", body)))
        stated = int(re.search(r"Operations: (\d+) \(", comment_of(code, name)).group(1))
        assert stated == casadi_ops + reciprocals, name


def test_an_unknown_generated_expression_is_refused_not_miscounted():
    assert operation("a1") is None and operation("x[3]") is None and operation("2.5e-06f") is None
    assert operation("(a1*a2)") == "*" and operation("(-a3)") == "neg" and operation("sqrtf(a4)") == "sqrtf"
    with pytest.raises(ValueError):
        operation("(a1*a2+a3)")


def _documented_parameters(comment, section):
    block = comment.split(f" * {section}:\n")[1].split(" *\n")[0]
    return [(m.group(1), int(m.group(2) or 1)) for m in re.finditer(r"\* {5}(\w+)(?:\[(\d+)\])?", block)]


def test_comments_name_the_declared_parameters_with_the_runtime_sizes():
    header = render("float")["hf_kernels.h"]
    # The packed arrays as hf_ekf.h declares them: HfEkfState x, the innovation structs' v.
    runtime = (FIRMWARE / "ekf" / "hf_ekf.h").read_text()
    state, accel, heading = (int(re.search(p, runtime).group(1)) for p in (
        r"hf_real x\[(\d+)\];", r"hf_real v\[(\d+)\];\s*\} HfEkfAccelInnovation;",
        r"hf_real v\[(\d+)\];\s*\} HfEkfHeadingInnovation;"))
    packed = {"x": state, "x_out": state, "update_accel.d": accel, "update_heading.d": heading}
    for decl in re.finditer(r"^void (hfk_(\w+))\((.*)\);$", header, re.M):
        name, kernel, params = decl.groups()
        declared = [p.split()[-1].lstrip("*") for p in params.split(", ")]
        comment = comment_of(header, name)
        documented = _documented_parameters(comment, "Args") + _documented_parameters(comment, "Outputs")
        assert [p for p, _ in documented] == declared, name
        for param, size in documented:
            expected = packed.get(f"{kernel}.{param}", packed.get(param))
            assert expected is None or size == expected, (name, param)


def test_banner_hash_covers_the_model_and_the_generator(tmp_path):
    model, codegen = tmp_path / "model", tmp_path / "codegen"
    shutil.copytree(MODEL_DIR, model, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(CODEGEN_DIR, codegen, ignore=shutil.ignore_patterns("__pycache__"))
    before = source_hash((model, codegen))
    assert before == source_hash() and before in render("float")["hf_kernels.c"].splitlines()[1]
    for edited in (codegen / "float_purity.py", model / "process.py"):
        original = edited.read_text()
        edited.write_text(original + "\n")
        assert source_hash((model, codegen)) != before, edited.name
        edited.write_text(original)


def test_check_prints_a_unified_diff_of_a_stale_copy(tmp_path, monkeypatch, capsys):
    for module in ("ekf", "bias"):
        shutil.copytree(refresh.GENERATED / module / "generated", tmp_path / module / "generated")
    stale = tmp_path / "ekf" / "generated" / "double" / "hf_kernels.h"
    lines = stale.read_text().splitlines(True)
    lines[20] = "/* edited by hand */\n"
    stale.write_text("".join(lines))
    monkeypatch.setattr(refresh, "GENERATED", tmp_path)
    assert refresh.main(["--check"]) == 1
    out = capsys.readouterr().out
    assert f"--- {stale} (checked in)\n+++ {stale} (regenerated)\n@@ " in out
    assert "\n-/* edited by hand */\n" in out and out.count("\n---") == 0  # one file differs
    assert refresh.main(["--check"]) == 1 and stale.read_text() == "".join(lines)  # --check writes nothing
