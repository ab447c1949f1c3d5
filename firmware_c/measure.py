"""Deterministic measurements of Cortex-M4F builds, for the budget tests and for bench/c_filter.py.

    from hoverfuse.firmware_c.measure import qemu_marks, arm_text_bytes, worst_stack

- qemu_marks(elf): run a program on qemu-system-arm -M mps2-an386 with the instruction-count plugin
  (m4f/qemu_insn_count.c, built once into a cache folder) and return the executed-instruction count at each
  call of the program's `hf_bench_mark` function. Differences of marks are exact instruction counts.
- qemu_profile(elf): the executed instructions of a whole run per function (m4f/qemu_insn_profile.c), for
  bench/visual_profile.py.
- arm_text_bytes(objects): the summed .text of objects (arm-none-eabi-size).
- worst_stack(ci_files): the deepest call chain of -fcallgraph-info=su .ci files, frames from -fstack-usage.

Needs arm-none-eabi-gcc/binutils, qemu-system-arm and a host gcc; a missing one raises RuntimeError.
"""
from __future__ import annotations

import re
import shutil
import subprocess
import tempfile
from pathlib import Path

from hoverfuse.firmware_c.shared_library import build_shared_library

HERE = Path(__file__).resolve().parent
PLUGIN_SOURCE = HERE / "m4f" / "qemu_insn_count.c"
PROFILE_SOURCE = HERE / "m4f" / "qemu_insn_profile.c"
MARK_SYMBOL = "hf_bench_mark"
QEMU = ["qemu-system-arm", "-M", "mps2-an386", "-nographic", "-semihosting-config", "enable=on,target=native"]
# m4f/bench_main.c: each phase is framed by two marks and makes BENCH_K calls, in this order.
BENCH_PHASES = ("loop", "predict", "accel", "heading", "full", "batch", "batch_gated")
BENCH_K = 1000


def _run(cmd, **kw) -> str:
    if shutil.which(cmd[0]) is None:
        raise RuntimeError(f"missing {cmd[0]}")
    result = subprocess.run(cmd, capture_output=True, text=True, **kw)
    if result.returncode != 0:
        raise RuntimeError(f"{' '.join(map(str, cmd))} failed ({result.returncode}):\n{result.stderr[-3000:]}")
    return result.stdout + result.stderr


def plugin_path(source: Path = PLUGIN_SOURCE) -> Path:
    """A QEMU plugin, built on first use into the per-user build cache (shared_library.py)."""
    return build_shared_library(source.stem, [source], [], ["-fPIC", "-O2"])


def symbol_address(elf: Path, name: str) -> int:
    for line in _run(["arm-none-eabi-nm", str(elf)]).splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[2] == name:
            return int(parts[0], 16)
    raise RuntimeError(f"{elf} has no symbol {name}")


def qemu_marks(elf: Path, timeout: float = 300) -> list[int]:
    """Instruction counts at each execution of `hf_bench_mark` in a run of `elf` on the emulated M4F."""
    mark = symbol_address(elf, MARK_SYMBOL)
    out = _run([*QEMU, "-kernel", str(elf), "-plugin", f"{plugin_path()},mark=0x{mark:x}", "-d", "plugin"],
               timeout=timeout)
    marks = [int(line.split()[1]) for line in out.splitlines() if line.startswith("mark ")]
    if not marks:
        raise RuntimeError(f"{elf} ran without calling {MARK_SYMBOL}:\n{out[-2000:]}")
    return marks


def function_ranges(elf: Path) -> list[tuple[int, int, str]]:
    """(start, end, name) of every function symbol of `elf` with a size (arm-none-eabi-nm -S), sorted."""
    ranges = []
    for line in _run(["arm-none-eabi-nm", "-S", "--defined-only", str(elf)]).splitlines():
        parts = line.split()
        if len(parts) == 4 and parts[2] in "tTwW":
            start = int(parts[0], 16) & ~1
            ranges.append((start, start + int(parts[1], 16), parts[3]))
    return sorted(ranges)


def qemu_address_counts(elf: Path, timeout: float = 1200) -> tuple[dict[int, int], int]:
    """Executed instructions per address over a whole run of `elf` on the emulated M4F, and the count the
    plugin could not place (addresses above its 4 MB code window, m4f/qemu_insn_profile.c's "outside")."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "profile.txt"
        _run([*QEMU, "-kernel", str(elf), "-plugin", f"{plugin_path(PROFILE_SOURCE)},out={out}", "-d", "plugin"],
             timeout=timeout)
        rows = [line.split() for line in out.read_text().splitlines()]
    outside = sum(int(c) for a, c in rows if a == "outside")
    return {int(a, 16): int(c) for a, c in rows if a != "outside"}, outside


def qemu_profile(elf: Path, timeout: float = 1200, lines: bool = False) -> dict[str, int]:
    """Executed instructions per function over a whole run of `elf` on the emulated M4F (addresses outside
    every sized symbol count as "?", those above the plugin's code window as "outside", if any); static
    functions the compiler inlined count in their caller. lines: per source line instead (file:line from
    arm-none-eabi-addr2line; needs an ELF built with -g)."""
    import bisect

    counts, outside = qemu_address_counts(elf, timeout)
    if lines:
        addrs = sorted(counts)
        out = _run(["arm-none-eabi-addr2line", "-e", str(elf), *(f"{a:x}" for a in addrs)]).splitlines()
        keys = [line.split(" ")[0].rsplit("/", 1)[-1] for line in out]
    else:
        ranges = function_ranges(elf)
        starts = [r[0] for r in ranges]
        addrs, keys = sorted(counts), []
        for pc in addrs:
            i = bisect.bisect_right(starts, pc) - 1
            keys.append(ranges[i][2] if i >= 0 and pc < ranges[i][1] else "?")
    totals: dict[str, int] = {}
    for pc, key in zip(addrs, keys):
        totals[key] = totals.get(key, 0) + counts[pc]
    if outside:
        totals["outside"] = outside
    return totals


def per_call(marks: list[int], phases=BENCH_PHASES, calls: int = BENCH_K) -> dict[str, float]:
    """Instructions per call of each phase, from marks taken at the start and end of every phase."""
    if len(marks) < 2 * len(phases):
        raise ValueError(f"{len(marks)} marks for {len(phases)} phases")
    return {p: (marks[2 * i + 1] - marks[2 * i]) / calls for i, p in enumerate(phases)}


def arm_text_bytes(objects: list[Path]) -> int:
    """Summed .text of the objects, from arm-none-eabi-size's Berkeley table."""
    out = _run(["arm-none-eabi-size", *map(str, objects)])
    return sum(int(line.split()[0]) for line in out.splitlines()[1:] if line.strip())


NODE = re.compile(r'node: \{ title: "([^"]+)" label: "([^\\"]+)(?:\\n[^\\"]*)*?\\n(\d+) bytes')
EDGE = re.compile(r'edge: \{ sourcename: "([^"]+)" targetname: "([^"]+)"')


def stack_chains(ci_files: list[Path]) -> dict[str, tuple[int, list[str]]]:
    """For every exported function of the .ci call graphs: (bytes of its deepest chain, the chain).
    Static functions are titled file:name; a callee without a node (memcpy, sqrtf) counts 0 bytes."""
    frames, edges = {}, {}
    for ci in ci_files:
        text = Path(ci).read_text()
        frames.update({m.group(1): int(m.group(3)) for m in NODE.finditer(text)})
        for m in EDGE.finditer(text):
            edges.setdefault(m.group(1), set()).add(m.group(2))

    def depth(fn, seen=()):
        if fn in seen:
            return 0, [fn + " (recursion!)"]
        best = max((depth(callee, seen + (fn,)) for callee in sorted(edges.get(fn, ()))), default=(0, []))
        return frames.get(fn, 0) + best[0], [fn] + best[1]

    return {f: depth(f) for f in frames if ":" not in f}


def worst_stack(ci_files: list[Path]) -> tuple[int, list[str]]:
    """Bytes and function names (without file prefixes) of the deepest call chain."""
    chains = stack_chains(ci_files)
    if not chains:
        raise ValueError("no function in the .ci files (built without -fcallgraph-info=su?)")
    depth, path = max(chains.values())
    return depth, [p.split(":")[-1] for p in path]
