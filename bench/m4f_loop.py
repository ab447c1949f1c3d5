"""The whole loop on the Cortex-M4F (firmware_c/m4f/loop_main.c under QEMU mps2-an386): the bias filter at
200 Hz, the paper-mode visual yaw (9 x 64^2 at 752x480) at a visual rate, each heading fused at its real age
through hf_heading_delay; its instructions per second of data against 60 % of a 168 MHz M4F.

    python bench/m4f_loop.py [--duration 2] [--scenario spin] [--rates 20 10] [--patch 64] [--work DIR]

Per visual rate: the M4F instructions per second of data of the filter task (predict, accelerometer update,
history push, the delayed heading's fusion) and of the visual task (hf_visual_process), from the QEMU
instruction counter (firmware_c/measure.py), their sum against the budget, the largest frame, and whether the
QEMU run printed the host replay's bits. Figures, not pass/fail. --patch 32 runs 9 x 32^2 windows with the same
release (LATENCY_TICKS is derived for 64^2 frames; a 32^2 frame is done sooner).

The helpers (write_inputs, build, run_qemu, run_host, costs) are what tests/m4f/test_loop_m4f.py runs.
"""
from __future__ import annotations

import argparse
import math
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hoverfuse.firmware_c import manifest
from hoverfuse.firmware_c.measure import qemu_marks
from hoverfuse.firmware_c.visual_binding import write_arm_inputs
from hoverfuse.pyref.datasets import asl
from hoverfuse.pyref.sim.simulator import simulate
from hoverfuse.pyref.vision.visual_yaw import VisualYawSettings

FIRMWARE = manifest.HERE
QEMU = ["qemu-system-arm", "-M", "mps2-an386", "-nographic", "-semihosting-config", "enable=on,target=native",
        "-kernel"]
IMU_RATE = 200.0
M4F_HZ = 168e6                       # one instruction a cycle
BUDGET = 0.60 * M4F_HZ               # 100.8 M instructions a second
# The visual result is released this many IMU ticks after its capture: a frame's budgeted processing time,
# run behind the IMU ticks. A frame may take VISUAL_FRAME_MAX instructions and each tick's filter task
# FILTER_TICK_MAX (measured: 7.53 M and 3,018 on the test's second, the ceilings 2 % and 9 % above;
# tests/m4f/test_loop_m4f.py holds both). The frame is done after N ticks when
# VISUAL_FRAME_MAX + N FILTER_TICK_MAX <= N * 168 MHz / 200 Hz = N * 840 k, first at N = 10 (7.70 M + 33 k
# <= 8.40 M; N = 9 allows 7.56 M). The loop's heading is thus 50 ms old when fused.
VISUAL_FRAME_MAX = 7_700_000
FILTER_TICK_MAX = 3_300
LATENCY_TICKS = next(n for n in range(1, 64) if VISUAL_FRAME_MAX + n * FILTER_TICK_MAX <= n * M4F_HZ / IMU_RATE)
NONE = 0xFFFFFFFF
STRICT = ["-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Wconversion", "-Wdouble-promotion", "-Werror",
          "-ffp-contract=off"]
ARM_CPU = ["-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard"]
INCLUDES = ["-I.", "-Icommon", "-Iekf", "-Ibias", "-Ivisual", "-Iekf/generated/float", "-Ibias/generated/float",
            "-Im4f"]
# The host's stand-in for m4f/startup.c's semihosting: the same text to stdout, the same files through stdio.
HOST_SEMIHOST = r"""
#include <stdio.h>
#include <stdlib.h>
#include "semihost.h"
static FILE *files[8];
void sh_write0(const char *text) { fputs(text, stdout); }
void sh_exit(int code) { exit(code); }
void sh_hex32(char **cursor, uint32_t v) { int i; for (i = 7; i >= 0; --i) *(*cursor)++ = "0123456789abcdef"[(v >> (4 * i)) & 0xFu]; }
int sh_open(const char *path) { int i; for (i = 0; i < 8; ++i) if (!files[i]) { files[i] = fopen(path, "rb"); return files[i] ? i : -1; } return -1; }
uint32_t sh_read(int h, void *buf, uint32_t n) { return n - (uint32_t)fread(buf, 1, n, files[h]); }
void sh_close(int h) { fclose(files[h]); files[h] = NULL; }
"""


@dataclass
class Schedule:
    """Which IMU tick exposed which frame of the sequence (the frames the loop processes)."""
    n_ticks: int
    frame_ticks: list[int]


def write_inputs(folder: Path, seq_path: Path, visual_rate: float, latency_ticks: int = LATENCY_TICKS,
                 n_frames: int | None = None, patch: int = 64) -> Schedule:
    """The IMU records, the exposed frames (every (camera rate / visual_rate)-th, at most n_frames) and
    hf_loop_inputs.h for m4f/loop_main.c, in folder. A frame is exposed at the IMU sample of its time stamp."""
    folder = Path(folder)
    seq = asl.read_sequence(seq_path, groundtruth=False)
    imu, cam = seq.imu, seq.cam
    cam_rate = 1e9 / float(np.median(np.diff(cam.t_ns)))
    step = int(round(cam_rate / visual_rate))
    if step < 1 or abs(cam_rate / step - visual_rate) > 1e-6 * visual_rate:
        raise ValueError(f"visual rate {visual_rate} Hz is not the camera's {cam_rate:g} Hz divided by an integer")
    chosen = list(range(0, len(cam.t_ns), step))[:n_frames]
    ticks = np.searchsorted(imu.t_ns, cam.t_ns[chosen])
    keep = [(i, int(k)) for i, k in zip(chosen, ticks) if k < len(imu.t_ns) and imu.t_ns[k] == cam.t_ns[i]]
    frame_index = np.full(len(imu.t_ns), NONE, dtype=np.uint32)
    for j, (_, k) in enumerate(keep):
        frame_index[k] = j
    rec = np.zeros(len(imu.t_ns), dtype=[("t", "<u4"), ("g", "<f4", 3), ("a", "<f4", 3), ("frame", "<u4")])
    rec["t"] = ((imu.t_ns - imu.t_ns[0]) // 1000).astype(np.uint32)
    rec["g"], rec["a"], rec["frame"] = imu.gyro, imu.accel, frame_index
    (folder / "hf_loop_imu.bin").parent.mkdir(parents=True, exist_ok=True)
    (folder / "hf_loop_imu.bin").write_bytes(rec.tobytes())
    frames = [asl.load_frame(cam, i) for i, _ in keep]
    write_arm_inputs(folder, cam.camera, VisualYawSettings(patch_size=patch), frames, math.nan)
    (folder / "hf_loop_inputs.h").write_text(
        "/* generated by bench/m4f_loop.py write_inputs */\n#include \"hf_visual_inputs.h\"\n"
        f"#define HF_LOOP_IMU_PATH \"{(folder / 'hf_loop_imu.bin').resolve()}\"\n"
        f"#define HF_LOOP_FRAMES_PATH \"{(folder / 'hf_visual_frames.raw').resolve()}\"\n"
        f"#define HF_LOOP_LATENCY_TICKS {int(latency_ticks)}u\n")
    return Schedule(len(imu.t_ns), [k for _, k in keep])


def _run(cmd, **kw) -> subprocess.CompletedProcess:
    r = subprocess.run(list(map(str, cmd)), capture_output=True, text=True, **kw)
    if r.returncode != 0:
        raise RuntimeError(" ".join(map(str, cmd)) + f" failed ({r.returncode}):\n{r.stdout[-2000:]}{r.stderr[-3000:]}")
    return r


def build(work: Path, inputs: Path) -> tuple[Path, Path]:
    """(the M4F ELF, the host program) of m4f/loop_main.c over a copy of firmware_c in work: the libraries by
    firmware_c/Makefile (the M4F's with its flags, the host's float build), linked with the inputs."""
    fw = Path(work) / "firmware_c"
    if not fw.exists():
        shutil.copytree(FIRMWARE, fw, ignore=shutil.ignore_patterns("build", "__pycache__"))
    _run(["make", "-C", fw, "-j2", "build/arm/libhoverfuse.a", "build/float/libhoverfuse.a"])
    inc = [*INCLUDES, f"-I{Path(inputs).resolve()}"]
    elf, host = fw / "build" / "arm" / "hf_loop.elf", fw / "build" / "float" / "hf_loop_host"
    _run(["arm-none-eabi-gcc", *STRICT, *ARM_CPU, "-Os", "-fno-math-errno", "-ffunction-sections",
          "-fdata-sections", *inc, "m4f/loop_main.c", "m4f/startup.c", "build/arm/libhoverfuse.a", *ARM_CPU,
          "-nostartfiles", "-T", "m4f/mps2_an386.ld", "-Wl,--gc-sections", "--specs=nosys.specs", "-lm", "-o",
          elf.relative_to(fw)], cwd=fw)
    (fw / "build" / "float" / "host_semihost.c").write_text(HOST_SEMIHOST)
    _run(["gcc", *STRICT, "-O2", *inc, "m4f/loop_main.c", "build/float/host_semihost.c", "build/float/libhoverfuse.a",
          "-lm", "-o", host.relative_to(fw)], cwd=fw)
    return elf, host


def run_qemu(elf: Path, timeout: float = 600) -> list[str]:
    """The M4F program's lines (semihosting writes to QEMU's stderr)."""
    return _run([*QEMU, elf], timeout=timeout).stderr.splitlines()


def run_host(program: Path) -> list[str]:
    return _run([program], timeout=120).stdout.splitlines()


def costs(elf: Path, schedule: Schedule) -> tuple[list[int], list[int]]:
    """(M4F instructions of every tick's filter task, of every frame's hf_visual_process), from the marks:
    two around each tick's filter task, then two around the visual task on a tick that exposed a frame."""
    marks, i = qemu_marks(elf, timeout=600), 0
    frame_ticks, filt, vis = set(schedule.frame_ticks), [], []
    for k in range(schedule.n_ticks):
        filt.append(marks[i + 1] - marks[i])
        i += 2
        if k in frame_ticks:
            vis.append(marks[i + 1] - marks[i])
            i += 2
    if i != len(marks):
        raise RuntimeError(f"{len(marks)} marks, the schedule explains {i}")
    return filt, vis


def rate_row(work: Path, seq: Path, rate: float, patch: int = 64) -> str:
    """One table row: the loop at this visual rate, built, run on QEMU and the host, counted."""
    inputs = work / f"inputs-{rate:g}hz-{patch}"
    schedule = write_inputs(inputs, seq, rate, patch=patch)
    elf, host = build(work, inputs)
    same = run_qemu(elf) == run_host(host)
    filt, vis = costs(elf, schedule)
    seconds = schedule.n_ticks / IMU_RATE
    f_s, v_s = sum(filt) / seconds, sum(vis) / seconds
    total = f_s + v_s
    return (f"| {rate:g} Hz | {len(vis)} | {f_s / 1e6:.3f} M | {v_s / 1e6:.2f} M | {max(vis[1:] or vis) / 1e6:.2f} M "
            f"| {total / 1e6:.2f} M | {100 * total / M4F_HZ:.1f} % | {'yes' if total <= BUDGET else 'no'} "
            f"| {'yes' if same else 'NO'} |")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--duration", type=float, default=2.0, help="seconds of simulated data")
    p.add_argument("--scenario", default="spin")
    p.add_argument("--rates", type=float, nargs="+", default=[20.0, 10.0], help="visual rates, Hz")
    p.add_argument("--patch", type=int, default=64, choices=(32, 64), help="the visual yaw's window side")
    p.add_argument("--work", type=Path, default=None)
    args = p.parse_args(argv)
    if args.work is not None:
        return report(args, args.work)
    with tempfile.TemporaryDirectory(prefix="hoverfuse-m4f-loop-") as tmp:
        return report(args, Path(tmp))


def report(args, work: Path) -> int:
    seq = simulate(work / f"{args.scenario}-{args.duration:g}s", duration=args.duration, seed=0,
                   scenario=args.scenario, overwrite=True)
    print(f"{args.duration:g} s of the simulated {args.scenario} (seed 0), 9 x {args.patch}^2 windows, IMU at "
          f"{IMU_RATE:g} Hz, headings "
          f"released {LATENCY_TICKS} ticks ({LATENCY_TICKS * 1e3 / IMU_RATE:g} ms) after capture; budget 60 % of "
          f"{M4F_HZ / 1e6:g} MHz = {BUDGET / 1e6:.1f} M instructions/s. Largest frame: after the first.")
    print("| visual rate | frames | filter /s | visual /s | largest frame | total /s | of 168 MHz | fits 60 % "
          "| QEMU = host |")
    print("|---|---:|---:|---:|---:|---:|---:|---|---|")
    for rate in args.rates:
        print(rate_row(work, seq, rate, args.patch))
    return 0

if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from figures import run_and_record
    sys.exit(run_and_record(main, __file__))
