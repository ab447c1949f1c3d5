"""The whole `hoverfuse run` of a sequence against decoding its PNGs one after another with cv2.imread.

    python bench/run_speed.py [SEQ] [--repeat 3] [--duration 106] [--baseline-path DIR] [-- RUN ARGS...]

Without SEQ it simulates the demo's 106 s hover (seed 0) into a temporary folder. Each repeat times,
back to back, (a) cv2.imread of every frame in one thread and (b) the `hoverfuse run` command in a fresh
process (imports included), and prints both and their ratio; issue 13's target is a ratio ≤ 0.75. On a
shared machine the figures move with the load, so compare the two of the same repeat.
``--baseline-path DIR`` also times the command with ``PYTHONPATH=DIR``, a folder holding another
``hoverfuse`` package (e.g. an older commit's tree, linked as hoverfuse/{model,codegen,firmware_c,pyref}).
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2

from hoverfuse.pyref.datasets import asl


def time_imread(files) -> float:
    t0 = time.perf_counter()
    for f in files:
        if cv2.imread(str(f), cv2.IMREAD_UNCHANGED) is None:
            raise RuntimeError(f"{f}: unreadable")
    return time.perf_counter() - t0


def time_run(seq: Path, out: Path, extra: list[str], pythonpath: str | None = None) -> float:
    cmd = [sys.executable, "-m", "hoverfuse.pyref.app.cli", "run", str(seq), "--out", str(out), "--no-progress", *extra]
    env = dict(os.environ, PYTHONPATH=pythonpath) if pythonpath else None
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, env=env)
    return time.perf_counter() - t0


def split(out: Path) -> str:
    """The in-process split of the run from its summary.json: decoding (in the threads), frame waits,
    visual yaw, filter (the loop's remainder), whole run."""
    t = json.loads((out / "summary.json").read_text())["timing"]
    return " ".join(f"{t[k]:6.2f}" for k in ("png_decode_s", "frame_wait_s", "visual_yaw_s", "filter_s", "total_s"))


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("sequence", nargs="?", help="ASL folder (default: simulate the 106 s hover)")
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--duration", type=float, default=106.0)
    p.add_argument("--baseline-path", help="PYTHONPATH of another hoverfuse to time alongside")
    argv = sys.argv[1:]
    cut = argv.index("--") if "--" in argv else len(argv)  # after "--": `hoverfuse run` arguments
    args = p.parse_args(argv[:cut])
    args.run_args = argv[cut + 1:]
    with tempfile.TemporaryDirectory(prefix="hoverfuse-bench-") as tmp:
        seq = Path(args.sequence) if args.sequence else None
        if seq is None:
            from hoverfuse.pyref.sim.simulator import simulate

            seq = simulate(Path(tmp) / "hover", duration=args.duration, seed=0)
        files = asl.read_camera(Path(seq) / "mav0" / "cam0").files
        time_run(seq, Path(tmp) / "warm", args.run_args)  # builds the C library once, warms the page cache
        base = args.baseline_path
        if base:
            time_run(seq, Path(tmp) / "warm_base", args.run_args, base)
        print(f"{len(files)} frames of {seq}")
        print(f"{'repeat':>6s} {'cv2.imread serial [s]':>22s} {'hoverfuse run [s]':>18s} {'ratio':>6s}"
              + (f" {'baseline run [s]':>17s} {'ratio':>6s}" if base else "")
              + "   summary.json: decode wait visual filter total [s]")
        for r in range(args.repeat):
            t_decode = time_imread(files)
            t_run = time_run(seq, Path(tmp) / f"run{r}", args.run_args)
            line = f"{r + 1:6d} {t_decode:22.2f} {t_run:18.2f} {t_run / t_decode:6.2f}"
            if base:
                t_base = time_run(seq, Path(tmp) / f"base{r}", args.run_args, base)
                line += f" {t_base:17.2f} {t_base / t_decode:6.2f}"
            line += "   " + split(Path(tmp) / f"run{r}")
            print(line, flush=True)
    return 0


if __name__ == "__main__":
    from figures import run_and_record  # records the output in docs/figures.md; --no-record: print only
    sys.exit(run_and_record(main, __file__))
