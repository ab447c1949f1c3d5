"""The ctypes structs of firmware_c's bindings (binding.py, bias_binding.py, visual_binding.py) have the C
structs' layout, field by field.

The offsets come from the C compiler itself (a program printing offsetof for each field the binding
names), so a field renamed, reordered or inserted on either side fails here.
"""
import ctypes
import shutil
import subprocess

import pytest

from hoverfuse.firmware_c import manifest

# The binding's flat name for the C's one-array member (HfEkfState state holds x[10]).
C_MEMBER = {("HfEkf", "x"): "state"}


def c_layout(tmp_path, precision, structs, header="hf_ekf.h", module="ekf"):
    """{(struct, field): offset} and {struct: size} as gcc lays them out for this precision."""
    lines = [f'    printf("{c} {f} %zu\\n", offsetof({c}, {C_MEMBER.get((c, f), f)}));'
             for c, fields in structs.items() for f in fields]
    lines += [f'    printf("{c} sizeof %zu\\n", sizeof({c}));' for c in structs]
    src = tmp_path / "layout.c"
    src.write_text(f'#include <stddef.h>\n#include <stdio.h>\n#include "{header}"\nint main(void)\n{{\n'
                   + "\n".join(lines) + "\n    return 0;\n}\n")
    exe = tmp_path / "layout"
    defs = ["-DHF_DOUBLE"] if precision == "double" else []
    incs = manifest.include_flags(module, precision)
    build = subprocess.run(["gcc", "-std=c99", "-Wall", "-Werror", *defs, *incs, str(src), "-o", str(exe)],
                           capture_output=True, text=True)
    assert build.returncode == 0, build.stderr
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout
    return {(c, f): int(v) for c, f, v in (line.split() for line in out.splitlines())}


@pytest.mark.skipif(shutil.which("gcc") is None, reason="missing gcc")
@pytest.mark.parametrize("precision", ["float", "double"])
def test_binding_structs_match_the_c_layout(tmp_path, clib_float, clib_double, precision):
    lib = clib_float if precision == "float" else clib_double
    assert_layout(tmp_path, precision, {"HfEkfSettings": lib.Settings, "HfEkf": lib.Ekf})


def assert_layout(tmp_path, precision, py_structs, **kw):
    names = {c: [f for f, _ in s._fields_] for c, s in py_structs.items()}
    layout = c_layout(tmp_path, precision, names, **kw)
    for c, struct in py_structs.items():
        for f in names[c]:
            assert getattr(struct, f).offset == layout[c, f], f"{c}.{f}"
        assert ctypes.sizeof(struct) == layout[c, "sizeof"], c


@pytest.mark.skipif(shutil.which("gcc") is None, reason="missing gcc")
@pytest.mark.parametrize("precision", ["float", "double"])
def test_bias_binding_structs_match_the_c_layout(tmp_path, precision):
    """CBias hands its ctypes HfBias to the C, which writes all of it: a size or offset off is a buffer overrun."""
    from hoverfuse.firmware_c.bias_binding import _structs

    Settings, State, Bias = _structs(ctypes.c_float if precision == "float" else ctypes.c_double)
    nested = dict(Bias._fields_)
    py_structs = {"HfBiasSettings": Settings, "HfBiasState": State, "HfBias": Bias,
                  "HfBiasConstants": nested["constants"], "HfBiasRest": nested["rest"],
                  "HfBiasCounters": nested["counters"], "HfBiasScratch": nested["scratch"]}
    assert_layout(tmp_path, precision, py_structs, header="hf_bias.h", module="bias")


@pytest.mark.skipif(shutil.which("gcc") is None, reason="missing gcc")
def test_visual_binding_structs_match_the_c_layout(tmp_path):
    from hoverfuse.firmware_c import visual_binding as vb

    py_structs = {"HfVisualSettings": vb.Settings, "HfCamera": vb.Camera, "HfKeyframeSettings": vb.KeyframeSettings}
    assert_layout(tmp_path, "float", py_structs, header="hf_keyframe.h", module="visual")

