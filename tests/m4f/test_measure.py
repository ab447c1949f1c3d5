"""hoverfuse.firmware_c.measure on inputs whose answers are known: call graphs written out here, marks, and
(with the ARM tools) a compiled object."""
import subprocess

import pytest

from support.tools import require_tools
from hoverfuse.firmware_c import measure

# -fcallgraph-info=su output of two units, in arm-none-eabi-gcc's format: entry -> static -> other unit.
UNIT_A = '''graph: { title: "a.c"
node: { title: "a.c:helper.isra.0" label: "helper.isra\\na.c:1:38\\n40 bytes (static)" }
node: { title: "entry" label: "entry\\na.c:2:5\\n24 bytes (static)" }
node: { title: "small" label: "small\\na.c:3:5\\n8 bytes (static)" }
edge: { sourcename: "entry" targetname: "a.c:helper.isra.0" label: "a.c:2:37" }
edge: { sourcename: "entry" targetname: "small" label: "a.c:2:40" }
edge: { sourcename: "a.c:helper.isra.0" targetname: "kernel" label: "a.c:1:50" }
edge: { sourcename: "small" targetname: "memcpy" label: "a.c:3:9" }
}
'''
UNIT_B = '''graph: { title: "b.c"
node: { title: "kernel" label: "kernel\\nb.c:1:5\\n100 bytes (static)" }
}
'''


def test_worst_stack_follows_calls_across_units(tmp_path):
    (tmp_path / "a.ci").write_text(UNIT_A)
    (tmp_path / "b.ci").write_text(UNIT_B)
    depth, chain = measure.worst_stack([tmp_path / "a.ci", tmp_path / "b.ci"])
    assert (depth, chain) == (164, ["entry", "helper.isra.0", "kernel"])
    chains = measure.stack_chains([tmp_path / "a.ci", tmp_path / "b.ci"])
    assert chains["small"] == (8, ["small", "memcpy"])  # a library callee without a node counts 0
    assert set(chains) == {"entry", "small", "kernel"}  # statics are not entry points


def test_worst_stack_reports_recursion(tmp_path):
    (tmp_path / "r.ci").write_text('graph: { title: "r.c"\n'
                                   'node: { title: "f" label: "f\\nr.c:1:5\\n16 bytes (static)" }\n'
                                   'edge: { sourcename: "f" targetname: "f" label: "r.c:1:20" }\n}\n')
    depth, chain = measure.worst_stack([tmp_path / "r.ci"])
    assert depth == 16 and chain[-1].endswith("(recursion!)")


def test_per_call_pairs_the_marks():
    marks = [100, 1100, 1100, 3100]  # two phases of 10 calls: 100 and 200 instructions per call
    assert measure.per_call(marks, ("a", "b"), 10) == {"a": 100.0, "b": 200.0}
    with pytest.raises(ValueError):
        measure.per_call(marks[:3], ("a", "b"), 10)


def test_text_bytes_of_a_compiled_object(tmp_path):
    require_tools("arm-none-eabi-gcc", "arm-none-eabi-size")
    src = tmp_path / "t.c"
    src.write_text("int f(int x) { return x + 1; }\nint g(int x) { return x * 3; }\n")
    obj = tmp_path / "t.o"
    subprocess.run(["arm-none-eabi-gcc", "-Os", "-mcpu=cortex-m4", "-mthumb", "-c", str(src), "-o", str(obj)],
                   check=True)
    assert measure.arm_text_bytes([obj]) == measure.arm_text_bytes([obj, obj]) // 2
    assert 4 <= measure.arm_text_bytes([obj]) <= 32  # two Thumb functions of two or three instructions
