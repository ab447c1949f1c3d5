"""Float purity of a compiled object, checked on the machine code: the reusable check for every C unit of a
float build (the runtime, the kernels, and any unit added later).

    from support.purity import assert_float_object
    assert_float_object(obj)                      # no double libm symbol, no double instruction
    assert_float_object(obj, allowed={"memcpy"})  # and nothing undefined outside `allowed`

The architecture comes from the ELF header, not from the host, and each one has its own rule:
- x86-64: the scalar, packed and AVX double forms (addsd, vaddpd, cvtss2sd, vcvtps2pd, ucomisd, vfmadd…sd, …);
- aarch64: an FP data-processing instruction (fadd, fmul, fcvt, scvtf, fcmp, …) with a `d` register or a
  `.2d`/`.1d` vector operand (loads, stores and moves of d registers copy bits and are allowed);
- 32-bit ARM (Cortex-M4F objects): a `.f64` instruction, or a call into the soft-double runtime (__aeabi_d…).
Any other architecture, or a file that is not ELF, fails loudly: a check that cannot look must not pass.
"""
from __future__ import annotations

import platform
import re
import shutil
import subprocess
from pathlib import Path

import pytest

# Double-precision libm entry points; their float variants end in 'f'.
DOUBLE_LIBM = {"sqrt", "sin", "cos", "sincos", "tan", "asin", "acos", "atan", "atan2", "exp", "log", "log10",
               "log2", "pow", "fabs", "floor", "ceil", "round", "trunc", "fmod", "fmin", "fmax", "tanh", "sinh",
               "cosh", "hypot", "rint", "nearbyint", "cbrt", "expm1", "log1p", "lround", "ldexp", "frexp", "modf",
               "copysign"}
EM_ARM, EM_X86_64, EM_AARCH64 = 40, 62, 183
ARCH = {EM_X86_64: "x86-64", EM_AARCH64: "aarch64", EM_ARM: "arm"}
HOST = {"x86_64": "x86-64", "amd64": "x86-64", "aarch64": "aarch64", "arm64": "aarch64"}
CROSS_PREFIX = {"x86-64": "x86_64-linux-gnu-", "aarch64": "aarch64-linux-gnu-", "arm": "arm-none-eabi-"}

X86_DOUBLE = re.compile(
    r"v?(add|sub|mul|div|sqrt|max|min|round|hadd|hsub|addsub|dp|and|andn|or|xor|blend|blendv|shuf|unpckl|unpckh"
    r"|movap|movup|movnt|movmsk|perm|broadcasts|perm2f128|maskmov|rcp|rsqrt|getexp|getmant|scalef|range"
    r"|reduce|fixupimm|test)[sp]d"
    r"|v?u?comisd|v?cmp\w*[sp]d|v?cvt\w*2[sp]d\w*|v?cvtt?[sp]d2\w+"
    r"|v?f(n)?m(add|sub|addsub|subadd)\d*[sp]d")
AARCH64_FP = re.compile(r"f(?!mov\b)[a-z0-9]+|[su]cvtf")
AARCH64_DOUBLE_OPERAND = re.compile(r"\bd\d+\b|\.[12]d\b")
ARM_SOFT_DOUBLE = ("__aeabi_d", "__aeabi_f2d", "__aeabi_i2d", "__aeabi_ui2d", "__aeabi_l2d", "__aeabi_ul2d")
PREFIXES = {"rep", "repz", "repe", "repnz", "repne", "lock", "bnd", "notrack", "data16", "addr32", "cs", "ds"}
ADDRESS = re.compile(r"\s*[0-9a-f]+:")


def elf_architecture(obj: Path) -> str:
    """'x86-64', 'aarch64' or 'arm' from the ELF header; pytest.fail for anything else."""
    head = Path(obj).read_bytes()[:20]
    if head[:4] != b"\x7fELF":
        pytest.fail(f"{obj}: not an ELF object, the float-purity check knows no other format")
    machine = int.from_bytes(head[18:20], "little" if head[5] == 1 else "big")
    if machine not in ARCH:
        pytest.fail(f"{obj}: ELF machine {machine}, an architecture the float-purity check does not know")
    return ARCH[machine]


def binutil(name: str, arch: str) -> str:
    """The objdump or nm that reads `arch`: the host's own for the host's architecture, else a cross one."""
    candidates = [CROSS_PREFIX[arch] + name]
    if HOST.get(platform.machine().lower()) == arch:
        candidates.insert(0, name)
    for tool in candidates:
        if shutil.which(tool):
            return tool
    pytest.fail(f"no {' or '.join(candidates)} to read a {arch} object")


def mnemonics(asm: str):
    """(mnemonic, operands) of each instruction line of `objdump -d` output: `addr:<TAB>bytes<TAB>text`
    (a line with bytes only continues a long x86 instruction)."""
    for line in asm.splitlines():
        parts = line.split("\t")
        if len(parts) < 3 or not ADDRESS.fullmatch(parts[0]) or not parts[2].strip():
            continue
        words = " ".join(parts[2:]).split(None, 1)
        while len(words) > 1 and words[0] in PREFIXES:
            words = words[1].split(None, 1)
        yield words[0], (words[1] if len(words) > 1 else "")


def double_instructions(asm: str, arch: str) -> list[str]:
    """The instructions of a disassembly that compute in double precision."""
    found = []
    for mnemonic, operands in mnemonics(asm):
        operands = operands.split("//")[0].split(";")[0].split("#")[0] if arch == "aarch64" else operands
        if arch == "x86-64":
            bad = X86_DOUBLE.fullmatch(mnemonic) is not None
        elif arch == "aarch64":
            bad = AARCH64_FP.fullmatch(mnemonic) is not None and AARCH64_DOUBLE_OPERAND.search(operands) is not None
        else:
            bad = ".f64" in mnemonic or any(s in operands for s in ARM_SOFT_DOUBLE)
        if bad:
            found.append(f"{mnemonic} {operands}".strip())
    return found


def undefined_symbols(obj: Path, arch: str) -> set[str]:
    out = subprocess.run([binutil("nm", arch), "--undefined-only", str(obj)], capture_output=True, text=True,
                         check=True).stdout
    return {line.split()[-1].split("@")[0] for line in out.splitlines() if line.strip()}


def float_purity_problems(obj: Path, allowed: set[str] | None = None) -> list[str]:
    """Everything double about a compiled object: libm or soft-double symbols, and instructions."""
    arch = elf_architecture(obj)
    undefined = undefined_symbols(obj, arch)
    problems = [f"double libm call: {s}" for s in sorted(undefined & DOUBLE_LIBM)]
    problems += [f"soft-double call: {s}" for s in sorted(undefined) if s.startswith(ARM_SOFT_DOUBLE)]
    if allowed is not None:
        problems += [f"call outside the allowed set: {s}" for s in sorted(undefined - set(allowed) - DOUBLE_LIBM)]
    asm = subprocess.run([binutil("objdump", arch), "-d", str(obj)], capture_output=True, text=True,
                         check=True).stdout
    if not list(mnemonics(asm)):
        pytest.fail(f"{obj}: objdump shows no instruction; the check could not look")
    problems += [f"double instruction: {i}" for i in double_instructions(asm, arch)]
    return problems


def assert_float_object(obj: Path, allowed: set[str] | None = None) -> None:
    problems = float_purity_problems(obj, allowed)
    assert not problems, f"{obj} is not float-pure:\n" + "\n".join(problems[:40])
