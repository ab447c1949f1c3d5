"""The float-purity checker (tests/support/purity.py) itself: it must find double code where there is some, on every
architecture it claims, and refuse to judge one it does not know."""
import subprocess

import pytest

from support.tools import require_tools
from support.purity import assert_float_object, double_instructions, elf_architecture, float_purity_problems

DOUBLE_C = """
#include <math.h>
double scale(double a, double b) { return a * b + sqrt(a); }
"""
PROMOTING_C = """
float promote(float a) { return (float)(a * 1.1); }  /* a double literal: a promotion and a double multiply */
"""
FLOAT_C = """
float axpy(float a, float x, float y) { return a * x + y; }
"""


def _compile(tmp_path, name, code, cc="gcc", flags=("-O2",)):
    src = tmp_path / f"{name}.c"
    src.write_text(code)
    obj = tmp_path / f"{name}.o"
    subprocess.run([cc, "-std=c99", *flags, "-c", str(src), "-o", str(obj)], check=True)
    return obj


@pytest.mark.parametrize("opt", ["-O0", "-O2"])
def test_the_checker_catches_double_objects_and_passes_a_float_one(tmp_path, opt):
    require_tools("gcc", "nm", "objdump")
    double = float_purity_problems(_compile(tmp_path, "double", DOUBLE_C, flags=(opt,)))
    assert any("instruction" in p for p in double), double
    promoting = float_purity_problems(_compile(tmp_path, "promoting", PROMOTING_C, flags=(opt,)))
    assert any("instruction" in p for p in promoting), promoting
    with pytest.raises(AssertionError, match="not float-pure"):
        assert_float_object(tmp_path / "double.o")
    assert_float_object(_compile(tmp_path, "float", FLOAT_C, flags=(opt,)), allowed=set())


def test_the_checker_reads_cortex_m4f_objects(tmp_path):
    require_tools("arm-none-eabi-gcc", "arm-none-eabi-nm", "arm-none-eabi-objdump",
                  hint="apt: gcc-arm-none-eabi")
    cpu = ("-O2", "-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard")
    obj = _compile(tmp_path, "double_arm", DOUBLE_C, cc="arm-none-eabi-gcc", flags=cpu)
    assert elf_architecture(obj) == "arm"
    problems = float_purity_problems(obj)
    assert any("__aeabi_d" in p for p in problems), problems  # the M4F FPU has no double: soft-double calls
    assert_float_object(_compile(tmp_path, "float_arm", FLOAT_C, cc="arm-none-eabi-gcc", flags=cpu), allowed=set())


# objdump -d lines as each binutils prints them (address, bytes, text, tab-separated).
X86_ASM = """
   0:\tf3 0f 5a c0          \tcvtss2sd %xmm0,%xmm0
   4:\tc5 fb 58 c1          \tvaddsd %xmm1,%xmm0,%xmm0
   8:\t0f 5a c0             \tcvtps2pd %xmm0,%xmm0
   b:\tc5 fa 5a c0          \tvcvtss2sd %xmm0,%xmm0,%xmm0
   f:\t66 0f 59 c1          \tmulpd  %xmm1,%xmm0
  13:\tc4 e2 f1 a9 c2       \tvfmadd213sd %xmm2,%xmm1,%xmm0
  18:\tf3 0f 58 c1          \taddss  %xmm1,%xmm0
  1c:\t0f 28 c1             \tmovaps %xmm1,%xmm0
  1f:\tf3 0f 59 05 00 00 00 \tmulss  0x0(%rip),%xmm0
  26:\t00 
  27:\tc3                   \tret
"""
AARCH64_ASM = """
   0:\t1e622820 \tfadd\td0, d1, d2
   4:\t1e22c000 \tfcvt\td0, s0
   8:\t1e624000 \tfcvt\ts0, d0
   c:\t9e620020 \tscvtf\td0, x1
  10:\t4e61d400 \tfadd\tv0.2d, v0.2d, v1.2d
  14:\t1e602008 \tfcmp\td0, #0.0
  18:\t1e212800 \tfadd\ts0, s0, s1
  1c:\tfd400020 \tldr\td0, [x1]
  20:\t9e670020 \tfmov\td0, x1
  24:\t4e20d400 \tfadd\tv0.4s, v0.4s, v0.4s
  28:\td65f03c0 \tret
"""
ARM_ASM = """
   0:\tee30 0b01 \tvadd.f64\td0, d0, d1
   4:\tf7ff fffe \tbl\t0 <__aeabi_dmul>
   8:\tee30 0a20 \tvadd.f32\ts0, s0, s1
   c:\t4770      \tbx\tlr
"""


@pytest.mark.parametrize("arch, asm, expected", [
    ("x86-64", X86_ASM, ["cvtss2sd", "vaddsd", "cvtps2pd", "vcvtss2sd", "mulpd", "vfmadd213sd"]),
    ("aarch64", AARCH64_ASM, ["fadd", "fcvt", "fcvt", "scvtf", "fadd", "fcmp"]),
    ("arm", ARM_ASM, ["vadd.f64", "bl"]),
])
def test_double_instruction_rules_per_architecture(arch, asm, expected):
    assert [i.split()[0] for i in double_instructions(asm, arch)] == expected


def test_an_unknown_architecture_or_format_fails_loudly(tmp_path):
    riscv = tmp_path / "riscv.o"
    riscv.write_bytes(b"\x7fELF\x02\x01\x01" + bytes(11) + (243).to_bytes(2, "little") + bytes(44))
    with pytest.raises(pytest.fail.Exception, match="does not know"):
        assert_float_object(riscv)
    text = tmp_path / "not_elf.o"
    text.write_text("float f;")
    with pytest.raises(pytest.fail.Exception, match="not an ELF"):
        assert_float_object(text)
