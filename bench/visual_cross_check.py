"""The C visual yaw against pyref's, frame by frame, on the simulator's full-length scenarios (issue 12).

    python bench/visual_cross_check.py [--scenarios hover fast-yaw low-texture spin] [--duration 106]
                                       [--modes paper improved] [--work /tmp/hoverfuse-bench]

Per scenario and mode (default settings, no fallback yaw, so both chains only ever add their own
measurements; mode "improved" gets the ground-truth attitude at each frame, as the pipeline gives it the
filter's): the share of frames with the same decision (status), the largest |delta yaw change|,
|delta accumulated yaw| and relative |delta sigma| over frames both call valid, and every frame whose
decision differs. Sequences are cached in --work under bench/visual_pipeline.py's names. Figures, not
pass/fail.
"""
from __future__ import annotations

import argparse
from pathlib import Path


from hoverfuse.firmware_c.visual_binding import CVisualYaw
from hoverfuse.pyref.datasets import asl
from hoverfuse.pyref.evaluation.metrics import interpolate_groundtruth
from hoverfuse.pyref.sim.simulator import simulate
from hoverfuse.pyref.vision.visual_yaw import VisualYaw, VisualYawSettings


def sequence(work: Path, scenario: str, duration: float, seed: int = 0) -> Path:
    path = work / f"{scenario}-{duration:g}s-seed{seed}"
    if not (path / "mav0" / "imu0" / "data.csv").exists():
        simulate(path, duration=duration, seed=seed, scenario=scenario, overwrite=True)
    return path


def compare(seq: Path, mode: str = "paper") -> dict:
    cam = asl.read_camera(seq / "mav0" / "cam0")
    settings = VisualYawSettings(mode=mode)
    py, c = VisualYaw(cam.camera, settings), CVisualYaw(cam.camera, settings)
    attitude = lambda i: None  # noqa: E731
    if mode == "improved":
        gt = asl.read_sequence(seq).groundtruth
        q, _ = interpolate_groundtruth(gt.t_ns, gt.q, cam.t_ns)
        attitude = lambda i: q[i]  # noqa: E731
    same, d_delta, d_yaw, d_sigma, differ = 0, 0.0, 0.0, 0.0, []
    n = len(cam.files)
    for i in range(n):
        f = asl.load_frame(cam, i)
        a, b = py.process(f, attitude=attitude(i)), c.process(f, attitude=attitude(i))
        if a.reason == b.reason:
            same += 1
        else:
            differ.append((i, a.reason, b.reason, a.n_inliers, b.n_inliers))
        if a.valid and b.valid:
            d_delta = max(d_delta, abs(a.delta - b.delta))
            d_yaw = max(d_yaw, abs(a.yaw - b.yaw))
            if a.sigma == a.sigma:  # NaN in paper mode
                d_sigma = max(d_sigma, abs(a.sigma - b.sigma) / a.sigma)
    return {"frames": n, "same": same, "valid_py": py.counts["ok"], "valid_c": c.counts["ok"],
            "max_d_delta": d_delta, "max_d_yaw": d_yaw, "final_d_yaw": abs(py.yaw - c.yaw),
            "max_d_sigma": d_sigma if mode == "improved" else float("nan"), "differ": differ}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", nargs="+", default=["hover", "fast-yaw", "low-texture", "spin"])
    ap.add_argument("--duration", type=float, default=106.0)
    ap.add_argument("--modes", nargs="+", choices=["paper", "improved"], default=["paper"])
    ap.add_argument("--work", type=Path, default=Path("/tmp/hoverfuse-bench"))
    args = ap.parse_args(argv)
    print("| scenario | mode | frames | same decision | valid (pyref / C) | max abs d(yaw change) | max abs d(yaw) |"
          " final abs d(yaw) | max rel d(sigma) |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|")
    notes = []
    for scenario in args.scenarios:
        for mode in args.modes:
            r = compare(sequence(args.work, scenario, args.duration), mode)
            print(f"| {scenario} | {mode} | {r['frames']} | {100.0 * r['same'] / r['frames']:.2f} % | "
                  f"{r['valid_py']} / {r['valid_c']} | {r['max_d_delta']:.2e} | {r['max_d_yaw']:.2e} | {r['final_d_yaw']:.2e} | "
                  f"{r['max_d_sigma']:.2e} |", flush=True)
            notes += [f"{scenario} ({mode}) frame {i}: pyref {a} ({ia} inliers), C {b} ({ib} inliers)"
                      for i, a, b, ia, ib in r["differ"]]
    print("\nframes with different decisions:" + ("".join(f"\n- {n}" for n in notes) if notes else " none"))
    return 0


if __name__ == "__main__":
    from figures import run_and_record  # records the output in docs/figures.md; --no-record: print only
    raise SystemExit(run_and_record(main, __file__))
