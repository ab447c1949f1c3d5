"""Where the paper mode's Cortex-M4F instructions go: a per-function profile of m4f/visual_main.c under QEMU
(firmware_c/m4f/qemu_insn_profile.c), over the same frames as bench/visual_c.py.

    python bench/visual_profile.py [--scenario spin] [--frames 10] [--patch 64] [--no-cache] [--top 30] [--lines]

Counts are per counted frame: the whole run (setup and the first frame included) over frames - 1; static
functions the compiler inlined count in their caller. Figures, not pass/fail.
"""
from __future__ import annotations

import argparse
import math
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from visual_c import frames_of  # noqa: E402

from hoverfuse.firmware_c.measure import qemu_profile  # noqa: E402
from hoverfuse.firmware_c.visual_binding import HERE as FIRMWARE, write_arm_inputs  # noqa: E402
from hoverfuse.pyref.vision.visual_yaw import VisualYawSettings  # noqa: E402

STARTS = {"hover": 10.0, "fast-yaw": 35.0, "spin": 20.0}  # bench/visual_c.py's


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", choices=sorted(STARTS), default="spin")
    ap.add_argument("--frames", type=int, default=10)
    ap.add_argument("--patch", type=int, default=64)
    ap.add_argument("--no-cache", action="store_true", help="cache_spectra = 0")
    ap.add_argument("--top", type=int, default=30)
    ap.add_argument("--lines", action="store_true", help="per source line (the program built with -g)")
    ap.add_argument("--work", type=Path, default=Path(tempfile.gettempdir()) / "hoverfuse-bench")
    args = ap.parse_args(argv)
    args.work.mkdir(parents=True, exist_ok=True)
    camera, frames = frames_of(args.work, args.scenario, args.frames, STARTS[args.scenario])
    fw = args.work / "firmware_c-profile"
    if fw.exists():
        shutil.rmtree(fw)
    shutil.copytree(FIRMWARE, fw, ignore=shutil.ignore_patterns("build", "__pycache__"))
    inputs = args.work / "inputs-profile"
    write_arm_inputs(inputs, camera, VisualYawSettings(patch_size=args.patch), frames, math.nan, not args.no_cache)
    debug = ["ARM_CC=arm-none-eabi-gcc -g"] if args.lines else []  # -g: the same code, with line tables
    subprocess.run(["make", "-C", str(fw), "arm-visual", f"ARM_INPUTS={inputs}", *debug], check=True,
                   capture_output=True)
    totals = qemu_profile(fw / "build" / "arm" / "hf_visual_check.elf", lines=args.lines)
    total, per = sum(totals.values()), max(len(frames) - 1, 1)
    print(f"{args.scenario}, {len(frames)} frames, 9 x {args.patch}^2: {total / per:,.0f} instructions a counted frame")
    print(f"| {'source line' if args.lines else 'function'} | instructions/frame | share |")
    print("|---|---:|---:|")
    for name, count in sorted(totals.items(), key=lambda kv: -kv[1])[:args.top]:
        print(f"| {name} | {count / per:,.0f} | {100 * count / total:.1f} % |")
    return 0


if __name__ == "__main__":
    from figures import run_and_record  # records the output in docs/figures.md; --no-record: print only
    raise SystemExit(run_and_record(main, __file__))
