"""The delayed-heading history on the Cortex-M4F: strict flags, float only (no double instruction, no soft
double, no libm but what is allowed), no heap and no mutable globals, a run on QEMU mps2-an386 bit-identical
to the host float build of the same program (tests/m4f/heading_delay_main.c), and its instructions per call.

Needs arm-none-eabi-gcc (with newlib) and qemu-system-arm; without them these tests skip (fail in CI).
"""
import subprocess
from pathlib import Path

import pytest

from hoverfuse.firmware_c import manifest, measure
from support.purity import assert_float_object
from support.tools import ARM_TOOLS, require_tools

FIRMWARE = manifest.HERE
MAIN = Path(__file__).with_name("heading_delay_main.c")
SOURCE = FIRMWARE / "common" / "hf_heading_delay.c"
CPU = ["-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard"]
CFLAGS = ["-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Wconversion", "-Wdouble-promotion", "-Wshadow", "-Wundef",
          "-Werror", "-ffp-contract=off", "-Os", "-fno-math-errno", "-ffunction-sections", "-fdata-sections"]
LDFLAGS = [*CPU, "-nostartfiles", "-T", str(FIRMWARE / "m4f" / "mps2_an386.ld"), "-Wl,--gc-sections",
           "--specs=nosys.specs"]
QEMU = ["qemu-system-arm", "-M", "mps2-an386", "-nographic", "-semihosting-config", "enable=on,target=native",
        "-kernel"]
# The host's stand-in for m4f/startup.c's semihosting: the same text to stdout.
HOST_SEMIHOST = r"""
#include <stdio.h>
#include <stdlib.h>
#include "semihost.h"
void sh_write0(const char *text) { fputs(text, stdout); }
void sh_exit(int code) { exit(code); }
void sh_hex32(char **cursor, uint32_t v) { int i; for (i = 7; i >= 0; --i) *(*cursor)++ = "0123456789abcdef"[(v >> (4 * i)) & 0xFu]; }
"""


def _run(cmd, **kw):
    result = subprocess.run(list(map(str, cmd)), capture_output=True, text=True, **kw)
    assert result.returncode == 0, " ".join(map(str, cmd)) + "\n" + result.stdout + result.stderr
    return result


@pytest.fixture(scope="module")
def arm(tmp_path_factory):
    require_tools(*ARM_TOOLS, hint="apt: gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm")
    out = tmp_path_factory.mktemp("heading_delay_arm")
    inc = [*manifest.include_flags("common"), f"-I{FIRMWARE / 'm4f'}"]
    obj = out / "hf_heading_delay.o"
    res = _run(["arm-none-eabi-gcc", *CFLAGS, *CPU, *inc, "-c", SOURCE, "-o", obj])
    assert "warning" not in res.stderr.lower(), res.stderr
    elf = out / "heading_delay.elf"
    _run(["arm-none-eabi-gcc", *CFLAGS, *CPU, *inc, MAIN, FIRMWARE / "m4f" / "startup.c", obj, *LDFLAGS, "-lm",
          "-o", elf])
    return out, obj, elf


def test_float_only_no_heap_no_globals(arm):
    _, obj, _ = arm
    assert_float_object(obj, allowed={"memset"})  # the setup's clearing loop; nothing else is called
    line = _run(["arm-none-eabi-size", obj]).stdout.splitlines()[1]
    text, data, bss = (int(x) for x in line.split()[:3])
    assert data == 0 and bss == 0, line
    assert text <= 720, text  # measured 644 B at -Os (arm-none-eabi-gcc 12.2.1); the ceiling 12 % above


def test_m4f_run_is_bit_identical_to_the_host_float_build(arm):
    """100 queries (status, yaw now and sigma now as float bits, age status, age) on QEMU and on the host."""
    out, _, elf = arm
    emulated = _run([*QEMU, elf], timeout=120).stderr  # semihosting writes to the host's stderr
    shim = out / "host_semihost.c"
    shim.write_text(HOST_SEMIHOST)
    host = out / "heading_delay_host"
    _run(["gcc", "-std=c99", "-O2", "-ffp-contract=off", *manifest.include_flags("common"), f"-I{FIRMWARE / 'm4f'}",
          MAIN, shim, SOURCE, "-lm", "-o", host])
    native = _run([host]).stdout
    lines = native.splitlines()
    assert len(lines) == 100 and emulated.splitlines() == lines
    statuses = {line.split()[0] for line in lines}
    assert statuses == {"00000000", "00000005"}  # ages both held and beyond the 64 held: both paths ran


def test_instructions_per_call(arm):
    """M4F instructions (QEMU plugin): a push, a compensation at age 24 (120 ms at 200 Hz) and at 64."""
    _, _, elf = arm
    marks = measure.qemu_marks(elf)
    push, at24, at64 = ((b - a) / n for a, b, n in zip(marks, marks[1:], (1000, 100, 100)))
    print(f"M4F instructions: push {push:.1f}, compensate age 24 {at24:.1f}, age 64 {at64:.1f}")
    # measured 133.0, 410.1 and 890.1 (arm-none-eabi-gcc 12.2.1, -Os, the loop's own instructions included);
    # the ceilings 10 % above them. At 200 Hz pushes and 20 Hz headings of age 24: ~35 k instructions a second
    assert push <= PUSH_MAX and at24 <= AGE24_MAX and at64 <= AGE64_MAX, (push, at24, at64)


PUSH_MAX, AGE24_MAX, AGE64_MAX = 147, 452, 980
