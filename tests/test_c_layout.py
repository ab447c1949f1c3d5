"""The ctypes structs in firmware_c/binding.py have the C structs' layout, field by field.

The offsets come from the C compiler itself (a program printing offsetof for each field the binding
names), so a field renamed, reordered or inserted on either side fails here.
"""
import ctypes
import shutil
import subprocess

import pytest

from hoverfuse.firmware_c.binding import HERE as FIRMWARE

# The binding's flat name for the C's one-array member (HfState state holds x[10]).
C_MEMBER = {"x": "state"}


def c_layout(tmp_path, precision, structs):
    """{(struct, field): offset} and {struct: size} as gcc lays them out for this precision."""
    lines = [f'    printf("{c} {f} %zu\\n", offsetof({c}, {C_MEMBER.get(f, f)}));'
             for c, fields in structs.items() for f in fields]
    lines += [f'    printf("{c} sizeof %zu\\n", sizeof({c}));' for c in structs]
    src = tmp_path / "layout.c"
    src.write_text('#include <stddef.h>\n#include <stdio.h>\n#include "hf_ekf.h"\nint main(void)\n{\n'
                   + "\n".join(lines) + "\n    return 0;\n}\n")
    exe = tmp_path / "layout"
    defs = ["-DHF_DOUBLE"] if precision == "double" else []
    build = subprocess.run(["gcc", "-std=c99", "-Wall", "-Werror", *defs, f"-I{FIRMWARE}", str(src), "-o", str(exe)],
                           capture_output=True, text=True)
    assert build.returncode == 0, build.stderr
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout
    return {(c, f): int(v) for c, f, v in (line.split() for line in out.splitlines())}


@pytest.mark.skipif(shutil.which("gcc") is None, reason="missing gcc")
@pytest.mark.parametrize("precision", ["float", "double"])
def test_binding_structs_match_the_c_layout(tmp_path, clib_float, clib_double, precision):
    lib = clib_float if precision == "float" else clib_double
    py_structs = {"HfSettings": lib.Settings, "HfEkf": lib.Ekf}
    names = {c: [f for f, _ in s._fields_] for c, s in py_structs.items()}
    layout = c_layout(tmp_path, precision, names)
    for c, struct in py_structs.items():
        for f in names[c]:
            assert getattr(struct, f).offset == layout[c, f], f"{c}.{f}"
        assert ctypes.sizeof(struct) == layout[c, "sizeof"], c
