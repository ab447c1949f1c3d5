"""Figures of the C visual yaw (issue 12): Cortex-M4F instructions per frame (QEMU mps2-an386 with
firmware_c/m4f/qemu_insn_count.c, as bench/c_filter.py counts the EKF), RAM, M4F code size and host frames/s
(the C's: the best of three runs of 2,000 frames).

    python bench/visual_c.py [--frames 10] [--work /tmp/hoverfuse-bench]

Frames: --frames from 10 s into the hover, 35 s into fast-yaw (0.5 rad/s) and 20 s into spin (0.6 rad/s)
(752x480, seed 0; cached in --work as bench/visual_pipeline.py does), the first of each a first frame (not
counted). Figures, not pass/fail.
"""
from __future__ import annotations

import argparse
import math
import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from hoverfuse.firmware_c.measure import qemu_marks  # noqa: E402
from hoverfuse.firmware_c.visual_binding import (HERE as FIRMWARE, VISUAL_CFLAGS, CVisualYaw,  # noqa: E402
                                                 write_arm_inputs)
from hoverfuse.pyref.datasets import asl  # noqa: E402
from hoverfuse.pyref.sim.simulator import simulate  # noqa: E402
from hoverfuse.pyref.vision.visual_yaw import VisualYaw, VisualYawSettings  # noqa: E402



def run(cmd, **kw):
    r = subprocess.run(cmd, capture_output=True, text=True, **kw)
    if r.returncode != 0:
        raise RuntimeError(f"{' '.join(map(str, cmd))} failed:\n{r.stdout[-2000:]}\n{r.stderr[-3000:]}")
    return r


def frames_of(work: Path, scenario: str, n: int, start_s: float = 10.0, duration: float = 106.0):
    """n frames from start_s into a simulated scenario (the scenarios differ only once moving)."""
    path = work / f"{scenario}-{duration:g}s-seed0"  # bench/visual_pipeline.py's cache name
    if not (path / "mav0" / "imu0" / "data.csv").exists():
        simulate(path, duration=duration, seed=0, scenario=scenario, overwrite=True)
    cam = asl.read_camera(path / "mav0" / "cam0")
    first = int(start_s * 20)
    return cam.camera, [asl.load_frame(cam, i) for i in range(first, first + n)]


def m4f(camera, settings, frames, work: Path, cache: bool = True) -> dict:
    """Per-frame instruction counts (frames after the first), RAM and text of the M4F program."""
    fw = work / "firmware_c"
    if fw.exists():
        shutil.rmtree(fw)
    shutil.copytree(FIRMWARE, fw, ignore=shutil.ignore_patterns("build", "__pycache__"))
    need = write_arm_inputs(work / "inputs", camera, settings, frames, math.nan, cache)
    run(["make", "-C", str(fw), "arm-visual", f"ARM_INPUTS={work / 'inputs'}"])
    elf = fw / "build" / "arm" / "hf_visual_check.elf"
    marks = qemu_marks(elf, timeout=1200)
    per = [marks[2 * i + 1] - marks[2 * i] for i in range(len(marks) // 2)]
    sizes = {line.split()[-1]: int(line.split()[1], 16) for line in run(["arm-none-eabi-nm", "-S", str(elf)])
             .stdout.splitlines() if len(line.split()) == 4}
    text = sum(int(run(["arm-none-eabi-size", str(fw / "build" / "arm" / f"{u}.o")]).stdout.splitlines()[1].split()[0])
               for u in ("hf_visual", "hf_phasecorr", "hf_robust", "hf_camera", "hf_vmath", "hf_fft", "hf_trig"))
    return {"per_frame": per[1:], "buffer": need, "state": sizes.get("v", 0), "text": text}


def host_rate(camera, settings, frames, cache: bool = True, n=2000, repeats=3) -> float:
    """Frames/s of the C on one core (CPU time), the best of `repeats` runs: the machine is shared, and a
    run's CPU time grows with the other jobs' cache and core contention."""
    best = 0.0
    for _ in range(repeats):
        vy = CVisualYaw(camera, settings, cache_spectra=cache)
        vy.process_raw(frames[0])
        t0 = time.process_time()
        for i in range(n):
            vy.process_raw(frames[1 + i % (len(frames) - 1)])
        best = max(best, n / (time.process_time() - t0))
    return best


def pyref_rate(camera, settings, frames, n=300) -> float:
    vy = VisualYaw(camera, settings)
    vy.process(frames[0])
    t0 = time.process_time()
    for i in range(n):
        vy.process(frames[1 + i % (len(frames) - 1)])
    return n / (time.process_time() - t0)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=10, help="at most 11: they are linked into 4 MB of code memory")
    ap.add_argument("--work", type=Path, default=Path(tempfile.gettempdir()) / "hoverfuse-bench")
    ap.add_argument("--duration", type=float, default=106.0, help="of the simulated sequences (frames from 10 s)")
    args = ap.parse_args(argv)
    args.work.mkdir(parents=True, exist_ok=True)
    configs = {"9 x 64^2": (VisualYawSettings(), True), "9 x 64^2, no spectra cache": (VisualYawSettings(), False),
               "9 x 32^2": (VisualYawSettings(patch_size=32), True)}
    print(f"host C built with: {' '.join(VISUAL_CFLAGS)}\n")
    print("| scenario | patches | M4F instructions/frame mean | max | module RAM (buffer + state) | "
          "host frames/s (C, one core, best of 3 x 2,000) | pyref frames/s (one run of 300) |")
    print("|---|---|---:|---:|---:|---:|---:|")
    for scenario, start in (("hover", 10.0), ("fast-yaw", 35.0), ("spin", 20.0)):  # fast-yaw: 0.5 rad/s
        camera, frames = frames_of(args.work, scenario, args.frames, start, args.duration)
        for name, (s, cache) in configs.items():
            r = m4f(camera, s, frames, args.work, cache)
            ram = r["buffer"] + r["state"]
            print(f"| {scenario} | {name} | {np.mean(r['per_frame']):,.0f} | {max(r['per_frame']):,} | "
                  f"{ram:,} B ({r['buffer']:,} + {r['state']:,}) | {host_rate(camera, s, frames, cache):,.0f} | "
                  f"{pyref_rate(camera, s, frames):,.0f} |")
    print(f"\nM4F text of the visual units (hf_fft, hf_phasecorr, hf_visual, hf_robust at -O2, the rest -Os, "
          f"with hf_trig): {r['text']:,} B")
    return 0


if __name__ == "__main__":
    from figures import run_and_record  # records the output in docs/figures.md; --no-record: print only
    raise SystemExit(run_and_record(main, __file__))
