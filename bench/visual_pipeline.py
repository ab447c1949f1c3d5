"""Benchmark of the visual yaw and the fused filter on the simulator's scenarios (issues 3 and 4).

    python bench/visual_pipeline.py [--scenarios hover fast-yaw low-texture spin] [--modes paper improved]
                                    [--duration 106] [--work /tmp/hoverfuse-bench]

For each scenario: simulate it (cached in --work), `hoverfuse run` it in each visual mode (C backend,
float), evaluate against the ground truth, and print one table; then the visual-yaw throughput on one
core at 752x480 with 9 patches of 64² (PNG decoding reported separately). Figures, not pass/fail.
"""
from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")  # one core, as on a companion computer

import cv2  # noqa: E402

from hoverfuse.pyref.datasets import asl  # noqa: E402
from hoverfuse.pyref.evaluation.evaluate import evaluate_run  # noqa: E402
from hoverfuse.pyref.evaluation.metrics import interpolate_groundtruth  # noqa: E402
from hoverfuse.pyref.app.estimators import VISUAL_MODES, make_visual  # noqa: E402
from hoverfuse.pyref.app.fusion import RunConfig, run  # noqa: E402
from hoverfuse.pyref.sim.simulator import simulate  # noqa: E402

cv2.setNumThreads(1)


def sequence(work: Path, scenario: str, duration: float, seed: int) -> Path:
    path = work / f"{scenario}-{duration:g}s-seed{seed}"
    if not (path / "mav0" / "imu0" / "data.csv").exists():
        simulate(path, duration=duration, seed=seed, scenario=scenario, overwrite=True)
    return path


def throughput(seq: Path, mode: str, backend: str, n: int = 300) -> tuple[float, float]:
    """(visual-yaw frames/s, PNG decodes/s) on the sequence's first n frames, one thread.

    Mode "improved" gets the ground-truth attitude, as the pipeline gives it the filter's."""
    cam = asl.read_camera(seq / "mav0" / "cam0")
    gt = asl.read_sequence(seq).groundtruth
    q, _ = interpolate_groundtruth(gt.t_ns, gt.q, cam.t_ns[:n])
    t0 = time.perf_counter()
    frames = [asl.load_frame(cam, i) for i in range(min(n, len(cam.files)))]
    decode = len(frames) / (time.perf_counter() - t0)
    vy = make_visual(cam.camera, mode, backend=backend)
    att = (lambda i: q[i]) if mode == "improved" else (lambda i: None)
    vy.process(frames[0], attitude=att(0))
    t0 = time.perf_counter()
    for i, f in enumerate(frames[1:], 1):
        vy.process(f, attitude=att(i))
    return (len(frames) - 1) / (time.perf_counter() - t0), decode


def row(scenario, mode, report, summary):
    v, f, i = report.get("visual", {}), report["fused"], report["imu_only"]
    get = lambda d, *keys: (lambda x: x if x is not None else float("nan"))(_dig(d, keys))
    return {
        "scenario": scenario, "mode": mode,
        "vis_max": get(v, "errors", "yaw", "max_abs"), "vis_rmse": get(v, "errors", "yaw", "rmse"),
        "vis_eps10_mean": get(v, "eps10", "mean"), "vis_eps100_max": get(v, "eps100", "max"),
        "fused_max": get(f, "errors", "yaw", "max_abs"), "imu_max": get(i, "errors", "yaw", "max_abs"),
        "roll_rmse": get(f, "errors", "roll", "rmse"), "pitch_rmse": get(f, "errors", "pitch", "rmse"),
        "frames": summary["frames"]["total"], "valid": summary["frames"]["valid_visual_yaw"],
        "skipped": summary["frames"]["skipped"], "run_s": summary["timing"]["total_s"],
    }


def _dig(d, keys):
    for k in keys:
        if not isinstance(d, dict) or k not in d:
            return None
        d = d[k]
    return d


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenarios", nargs="+", default=["hover", "fast-yaw", "low-texture", "spin"])
    p.add_argument("--modes", nargs="+", default=list(VISUAL_MODES), choices=VISUAL_MODES,
                   help="visual modes to compare (paper: Algorithm 1; improved: levelled keyframes)")
    p.add_argument("--duration", type=float, default=106.0)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--work", default="/tmp/hoverfuse-bench")
    p.add_argument("--visual-backend", choices=("c", "python"), default="c",
                   help="the visual yaw's backend (c: both modes in C; python: pyref)")
    p.add_argument("--model", default="paper", choices=("paper", "bias", "bias-accel"),
                   help="the filter (default paper: the README's table is the paper filter's)")
    args = p.parse_args(argv)
    work = Path(args.work)
    rows = []
    for scenario in args.scenarios:
        seq = sequence(work, scenario, args.duration, args.seed)
        for mode in args.modes:
            out = work / "runs" / f"{seq.name}-{mode}-{args.visual_backend}-{args.model}"
            summary = run(seq, out, RunConfig(model=args.model, visual_mode=mode, visual_backend=args.visual_backend,
                                              progress=False))
            report = evaluate_run(out, seq, out / "eval", plots=False)
            rows.append(row(scenario, mode, report, summary))
    cols = ["vis_max", "vis_rmse", "vis_eps10_mean", "vis_eps100_max", "fused_max", "imu_max", "roll_rmse",
            "pitch_rmse"]
    print(f"\n{args.duration:g} s simulated flights, seed {args.seed}, visual backend {args.visual_backend} "
          "(errors in rad)")
    print(f"{'scenario':12s} {'mode':9s} " + " ".join(f"{c:>14s}" for c in cols) + "   frames valid  run[s]  skipped")
    for r in rows:
        print(f"{r['scenario']:12s} {r['mode']:9s} " + " ".join(f"{r[c]:14.4f}" for c in cols)
              + f"   {r['frames']:6d} {r['valid']:5d} {r['run_s']:7.1f}  {r['skipped']}")
    seq = sequence(work, args.scenarios[0], args.duration, args.seed)
    for mode in args.modes:
        fps, decode = throughput(seq, mode, args.visual_backend)
        print(f"visual yaw throughput ({mode}, 752x480, one thread): {fps:.0f} frames/s; PNG decoding {decode:.0f} frames/s")
    (work / "results.json").write_text(json.dumps(rows, indent=2, default=str))
    return 0


if __name__ == "__main__":
    from figures import run_and_record  # records the output in docs/figures.md; --no-record: print only
    raise SystemExit(run_and_record(main, __file__))
