"""Benchmark of late headings: `hoverfuse run --heading-latency S` with and without compensation on fast turns.

    python bench/latency.py [--scenarios aggressive fast-yaw] [--latencies-ms 0 50 120] [--work DIR]
                            [--visual-modes paper improved] [--durations aggressive=20 fast-yaw=30]
                            [--seeds 0 1 2 10 11 12 13 14]

For each scenario and seed: simulate it (cached in --work), run it (C backend, float, the default model)
in each visual mode with each heading fused S after its capture, compensated to its capture time
(`--latency-compensation on`) and naive (`off`), evaluate against the ground truth. The tuning seeds (0-2)
and the held-out seeds (10-14, pyref/sim/simulator.py) are reported apart: mean and worst over the seeds of
the fused yaw max and of the visual yaw max, mean roll and pitch RMSE, then the target check against
latency 0 seed by seed: fused yaw max within 1.1x + 0.002 rad and roll/pitch RMSE within 1.1x.

The paper mode's frame-to-frame yaw does not read the filter (but where its chain breaks), so its runs
differ only in how the headings are fused. The improved mode levels each frame with the filter's attitude
at the capture and predicts with its yaw change: a late heading changes that attitude, and with it the
visual yaw itself (its max is in the table). Figures, not pass/fail.
"""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np

os.environ.setdefault("OMP_NUM_THREADS", "1")

from hoverfuse.pyref.app.fusion import RunConfig, run  # noqa: E402
from hoverfuse.pyref.evaluation.evaluate import evaluate_run  # noqa: E402
from hoverfuse.pyref.sim.simulator import HELD_OUT_SEEDS, TUNING_SEEDS, simulate  # noqa: E402

DURATIONS = {"aggressive": 20.0, "fast-yaw": 30.0}  # s: aggressive turns to 2 rad/s in 20 s; fast-yaw's turns


def sequence(work: Path, scenario: str, duration: float, seed: int) -> Path:
    path = work / f"{scenario}-{duration:g}s-seed{seed}"
    if not (path / "mav0" / "imu0" / "data.csv").exists():
        simulate(path, duration=duration, seed=seed, scenario=scenario, overwrite=True)
    return path


def errors(seq: Path, out: Path, mode: str, latency_s: float, compensation: str) -> tuple[float, ...]:
    """(fused yaw max, roll RMSE, pitch RMSE, visual yaw max) of one run."""
    config = RunConfig(visual_mode=mode, heading_latency=latency_s,
                       latency_compensation=compensation, progress=False)
    run(seq, out, config)
    r = evaluate_run(out, seq, out / "eval", plots=False)
    e = r["fused"]["errors"]
    return e["yaw"]["max_abs"], e["roll"]["rmse"], e["pitch"]["rmse"], r["visual"]["errors"]["yaw"]["max_abs"]


def measure(work: Path, scenario: str, duration: float, seeds, mode: str, latencies_ms) -> dict:
    """(seed, latency ms, compensation) -> errors; latency 0 once (compensation has nothing to do)."""
    results = {}
    for seed in seeds:
        seq = sequence(work, scenario, duration, seed)
        for ms in latencies_ms:
            for comp in (("on",) if ms == 0 else ("on", "off")):
                out = work / "runs" / f"{seq.name}-{mode}-{ms:g}ms-{comp}"
                results[(seed, ms, comp)] = errors(seq, out, mode, ms * 1e-3, comp)
                print(f"  {seq.name} {ms:g} ms {comp}: yaw max {results[(seed, ms, comp)][0]:.4f}", file=sys.stderr,
                      flush=True)
    return results


def table(scenario: str, mode: str, group: str, seeds, results: dict, latencies_ms) -> None:
    print(f"\n## {scenario}, {mode} visual mode, {group} seeds {', '.join(map(str, seeds))} (rad)\n")
    print("| latency | compensation | fused yaw max, mean | fused yaw max, worst | roll RMSE, mean | pitch RMSE, mean "
          "| visual yaw max, mean |")
    print("|---:|---|---:|---:|---:|---:|---:|")
    for ms in latencies_ms:
        for comp in (("on",) if ms == 0 else ("on", "off")):
            r = np.array([results[(s, ms, comp)] for s in seeds])
            label = "-" if ms == 0 else comp
            print(f"| {ms:g} ms | {label} | {r[:, 0].mean():.4f} | {r[:, 0].max():.4f} | {r[:, 1].mean():.4f} "
                  f"| {r[:, 2].mean():.4f} | {r[:, 3].mean():.4f} |")
    for ms in (m for m in latencies_ms if m > 0):
        zero = np.array([results[(s, 0, "on")] for s in seeds])
        for comp in ("on", "off"):
            r = np.array([results[(s, ms, comp)] for s in seeds])
            yaw, plain = (r[:, 0] / (1.1 * zero[:, 0] + 0.002)).max(), (r[:, 0] / zero[:, 0]).max()
            tilt = max((r[:, 1] / zero[:, 1]).max(), (r[:, 2] / zero[:, 2]).max())
            met = "met" if yaw <= 1.0 and tilt <= 1.1 else "not met"
            print(f"\n{ms:g} ms, compensation {comp}: worst seed's yaw max / (1.1 x latency 0 + 0.002) = {yaw:.3f} "
                  f"(yaw max / latency 0: {plain:.2f}), roll/pitch RMSE / latency 0 = {tilt:.3f} "
                  f"(target <= 1 and <= 1.1: {met})")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", nargs="+", default=list(DURATIONS))
    ap.add_argument("--latencies-ms", nargs="+", type=float, default=[0.0, 50.0, 120.0])
    ap.add_argument("--visual-modes", nargs="+", choices=("paper", "improved"), default=["paper", "improved"])
    ap.add_argument("--durations", nargs="*", default=[], metavar="SCENARIO=S", help="override DURATIONS")
    ap.add_argument("--seeds", nargs="+", type=int, default=[*TUNING_SEEDS, *HELD_OUT_SEEDS])
    ap.add_argument("--work", type=Path, default=Path("/tmp/hoverfuse-latency-bench"))
    args = ap.parse_args(argv)
    durations = {**DURATIONS, **{k: float(v) for k, v in (d.split("=", 1) for d in args.durations)}}
    if 0.0 not in args.latencies_ms:
        ap.error("--latencies-ms needs 0, the reference of the target check")
    print(f"`hoverfuse run` C float, --model {RunConfig().model}; durations "
          f"{', '.join(f'{s} {durations[s]:g} s' for s in args.scenarios)}; each heading fused at the first IMU "
          f"sample at or after capture + latency")
    for scenario in args.scenarios:
        for mode in args.visual_modes:
            results = measure(args.work, scenario, durations[scenario], args.seeds, mode, args.latencies_ms)
            for group, pool in (("tuning", TUNING_SEEDS), ("held-out", HELD_OUT_SEEDS)):
                seeds = [s for s in args.seeds if s in pool]
                if seeds:
                    table(scenario, mode, group, seeds, results, args.latencies_ms)
    return 0


if __name__ == "__main__":
    from figures import run_and_record  # records the output in docs/figures.md; --no-record: print only
    raise SystemExit(run_and_record(main, __file__))
