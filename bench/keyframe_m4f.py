"""Cortex-M4F cost of the C keyframe tracker (mode "improved"), counted under QEMU as bench/visual_c.py counts the
paper mode, and its bit-exactness against the host float build.

    python bench/keyframe_m4f.py [--frames 8] [--scenarios hover fast-yaw spin spin-switch] [--patch 64]
                                 [--no-cache] [--second-pass-windows 2] [--at-once] [--work /tmp/hoverfuse-bench]

The M4F's real-time configuration: at most 2 windows measured again (the library's default, 9, measures
a frame whose inliers moved again whole), and a key made on the frame after the one that asked for it
(defer_key; --at-once: on that frame, as the library's default does).

Per scenario: the frames from 10 s (fast-yaw 35 s, spin 20 s; spin-switch: the spin from 22 s, whose 7th frame
switches the key at 9 x 64^2) of bench/visual_pipeline.py's cached 106 s sequence, with the ground-truth
attitude; instructions per frame after the first (the key) and of the first, the most of a later frame that made
a key (deferred: the frame after a switch, unmeasured; --at-once: the switching frame, measured too; "-": none),
the module's RAM (buffer + state), whether QEMU printed the host's bits, and the host rates (C and pyref, one
core, CPU time, cycling through the frames with their attitudes). Figures, not pass/fail.
"""
from __future__ import annotations

import argparse
from dataclasses import replace
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from hoverfuse.firmware_c.measure import qemu_marks
from hoverfuse.firmware_c.visual_binding import (HERE as FIRMWARE, CVisualYaw, keyframe_host_lines,
                                                 write_keyframe_arm_inputs)
from hoverfuse.pyref.datasets import asl
from hoverfuse.pyref.evaluation.metrics import interpolate_groundtruth
from hoverfuse.pyref.sim.simulator import simulate
from hoverfuse.pyref.vision.keyframe import M4F_REALTIME
from hoverfuse.pyref.vision.visual_yaw import VisualYaw, VisualYawSettings

QEMU = ["qemu-system-arm", "-M", "mps2-an386", "-nographic", "-semihosting-config", "enable=on,target=native"]


def frames_of(work: Path, scenario: str, n: int, start_s: float, duration: float = 106.0):
    path = work / f"{scenario}-{duration:g}s-seed0"  # bench/visual_pipeline.py's cache name
    if not (path / "mav0" / "imu0" / "data.csv").exists():
        simulate(path, duration=duration, seed=0, scenario=scenario, overwrite=True)
    s = asl.read_sequence(path)
    first = int(start_s * 20)
    q, _ = interpolate_groundtruth(s.groundtruth.t_ns, s.groundtruth.q, s.cam.t_ns[first:first + n])
    return s.cam.camera, [asl.load_frame(s.cam, i) for i in range(first, first + n)], list(q)


def build(work: Path, camera, settings, frames, attitudes, cache: bool) -> tuple[Path, int, int]:
    """The ELF, the buffer bytes and sizeof(HfKeyframe) on the M4F."""
    fw = work / "firmware_c_kf"
    if fw.exists():
        shutil.rmtree(fw)
    shutil.copytree(FIRMWARE, fw, ignore=shutil.ignore_patterns("build", "__pycache__"))
    need = write_keyframe_arm_inputs(work / "kf_inputs", camera, settings, frames, attitudes, cache)
    subprocess.run(["make", "-C", str(fw), "arm-keyframe", f"ARM_INPUTS={work / 'kf_inputs'}"], check=True,
                   capture_output=True, text=True)
    elf = fw / "build" / "arm" / "hf_keyframe_check.elf"
    nm = subprocess.run(["arm-none-eabi-nm", "-S", str(elf)], capture_output=True, text=True, check=True).stdout
    state = next(int(line.split()[1], 16) for line in nm.splitlines() if line.split()[-1] == "k")
    return elf, need, state


def qemu_lines(elf: Path) -> list[str]:
    run = subprocess.run([*QEMU, "-kernel", str(elf)], capture_output=True, text=True, timeout=1200)
    return [line for line in (run.stdout + run.stderr).splitlines() if line.strip()]  # semihosting: stderr


def rate(make, camera, settings, frames, q, n: int, **kw) -> float:
    """Frames/s of process() after the first frame, CPU time of this process."""
    vy = make(camera, settings, **kw)
    vy.process(frames[0], attitude=q[0])
    t0 = time.process_time()
    for i in range(n):
        k = 1 + i % (len(frames) - 1)
        vy.process(frames[k], attitude=q[k])
    return n / (time.process_time() - t0)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=8, help="at most ~11: they are linked into 4 MB of code memory")
    ap.add_argument("--scenarios", nargs="+", default=["hover", "fast-yaw", "spin", "spin-switch"])
    ap.add_argument("--patch", type=int, default=64)
    ap.add_argument("--no-cache", action="store_true", help="keep the key windows' pixels, not their spectra")
    ap.add_argument("--second-pass-windows", type=int, default=M4F_REALTIME["second_pass_windows"],
                    help="the M4F's real-time configuration (2); 9 is the library's default, a whole second pass")
    ap.add_argument("--at-once", action="store_true",
                    help="make a switch's key on the switching frame (the library's default), not on the next")
    ap.add_argument("--work", type=Path, default=Path(tempfile.gettempdir()) / "hoverfuse-bench")
    args = ap.parse_args(argv)
    settings = VisualYawSettings(mode="improved", patch_size=args.patch)
    settings = replace(settings, keyframe=replace(settings.keyframe, second_pass_windows=args.second_pass_windows,
                                                  defer_key=not args.at_once))
    print("| scenario | windows | M4F instructions/frame mean (max) | first frame (key) | a later key's frame |"
          " module RAM | bit-exact | host frames/s (C / pyref) |")
    print("|---|---|---:|---:|---:|---:|---|---:|")
    for name, scenario, start in (("hover", "hover", 10.0), ("fast-yaw", "fast-yaw", 35.0), ("spin", "spin", 20.0),
                                  ("spin-switch", "spin", 22.0)):
        if name not in args.scenarios:
            continue
        camera, frames, q = frames_of(args.work, scenario, args.frames, start)
        cache = not args.no_cache
        elf, need, state = build(args.work, camera, settings, frames, q, cache)
        marks = qemu_marks(elf, timeout=1200)
        per = [marks[2 * i + 1] - marks[2 * i] for i in range(len(marks) // 2)]
        lines = qemu_lines(elf)
        same = lines == keyframe_host_lines(camera, settings, frames, q, cache)
        keyed = [n for i, (n, line) in enumerate(zip(per, lines))  # status first_frame, or the counts' switch bit
                 if i > 0 and (int(line.split()[0], 16) == 1 or int(line.split()[4], 16) >> 16)]
        label = name if name == scenario else f"{scenario} from {start:g} s"
        print(f"| {label} | 9 x {args.patch}^2{'' if cache else ', no spectra cache'} | "
              f"{np.mean(per[1:]):,.0f} ({max(per[1:]):,}) | {per[0]:,} | "
              f"{f'{max(keyed):,}' if keyed else '-'} | {need + state:,} B ({need:,} + {state:,}) | "
              f"{'yes' if same else 'NO'} | "
              f"{rate(CVisualYaw, camera, settings, frames, q, 500, cache_spectra=cache):,.0f} / "
              f"{rate(VisualYaw, camera, settings, frames, q, 60):,.0f} |", flush=True)
    return 0


if __name__ == "__main__":
    from figures import run_and_record  # records the output in docs/figures.md; --no-record: print only
    raise SystemExit(run_and_record(main, __file__))
