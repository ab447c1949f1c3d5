"""`hoverfuse demo`: the whole job on a built-in default, from nothing to the paper's comparison.

1. simulate the default 106 s hover (an ASL folder with ground truth);
2. `hoverfuse run` it (the generated C filter, float build) and `hoverfuse evaluate` it;
3. generate the C kernels afresh, build the host example with make, feed it the same IMU samples and
   visual yaws, and check that its final attitude equals the pipeline's.
"""
from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np


def register(subparsers) -> None:
    p = subparsers.add_parser("demo", help="simulate, run, evaluate and build the C example (built-in default)")
    p.add_argument("--out", default="hoverfuse-demo", help="output folder (default ./hoverfuse-demo)")
    p.add_argument("--duration", type=float, default=106.0, help="simulated flight in s (default 106)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--visual-mode", choices=("paper", "improved"), default="paper",
                   help="paper: Algorithm 1 (default); improved: levelled keyframes (see README)")
    p.set_defaults(func=_main)


def example_input(seq_dir: Path, run_dir: Path, path: Path) -> None:
    """The host example's CSV: IMU samples, with the visual yaw on the samples that had a valid frame."""
    from hoverfuse.pyref.datasets import asl

    imu = asl.read_imu(Path(seq_dir) / "mav0" / "imu0")
    t_vis = np.loadtxt(run_dir / "visual_yaw.csv", delimiter=",", skiprows=1, usecols=0, dtype=np.int64, ndmin=1)
    vis = np.loadtxt(run_dir / "visual_yaw.csv", delimiter=",", skiprows=1, usecols=(1, 2), ndmin=2)
    yaw_at = {int(t): y for t, (y, valid) in zip(t_vis, vis) if valid}
    with open(path, "w") as fh:
        fh.write("#timestamp [ns],gyro_x,gyro_y,gyro_z,acc_x,acc_y,acc_z,yaw\n")
        for t, g, a in zip(imu.t_ns, imu.gyro, imu.accel):
            yaw = yaw_at.get(int(t))
            fh.write(f"{int(t)}," + ",".join(f"{v:.9g}" for v in (*g, *a)) + "," + ("" if yaw is None else f"{yaw:.9g}") + "\n")


def example_settings(summary: dict) -> list[str]:
    """hf_example flags for the pipeline's filter settings, so both runs are the same filter."""
    s = summary["filter_settings"]
    return ["-g", repr(s["gyro_sigma"]), "-a", repr(s["accel_sigma"]), "-h", repr(s["heading_sigma"])]


def build_example(work: Path) -> Path:
    """Copy the C runtime, regenerate its float kernels from the model, make the host example."""
    from hoverfuse.codegen import generate_bias
    from hoverfuse.codegen.generate import generate
    import hoverfuse.firmware_c as firmware

    src = Path(firmware.__file__).resolve().parent
    if work.exists():
        shutil.rmtree(work)
    shutil.copytree(src, work, ignore=shutil.ignore_patterns("build", "__pycache__", "*.py", "generated"))
    generate(work / "ekf" / "generated" / "float", "float")
    generate_bias.generate(work / "bias" / "generated" / "float", "float")  # the library also builds hf_bias.c
    subprocess.run(["make", "-s", "-C", str(work), "PRECISION=float"], check=True)
    return work / "build" / "float" / "hf_example"


def _main(args) -> int:
    from hoverfuse.pyref.evaluation.evaluate import evaluate_run
    from hoverfuse.pyref.app.fusion import RunConfig, run
    from hoverfuse.pyref.sim.simulator import simulate

    out = Path(args.out)
    print(f"[1/3] simulating a {args.duration:g} s hover -> {out / 'sequence'}")
    seq = simulate(out / "sequence", duration=args.duration, seed=args.seed, overwrite=True)  # the demo owns it
    print(f"[2/3] running the IMU+camera ({args.visual_mode} visual yaw) and IMU-only filters "
          "(generated C, float) and evaluating")
    # the paper model: step 3 re-runs the samples through hf_example, the 4-state filter's host program
    summary = run(seq, out / "run", RunConfig(visual_mode=args.visual_mode, model="paper"))
    report = evaluate_run(out / "run", seq, out / "run" / "eval")
    print(f"      {summary['imu_samples']} IMU samples, {summary['frames']['total']} frames, "
          f"{summary['heading_updates']['used']} heading updates, {summary['timing']['total_s']:.1f} s")
    print(f"      {'':10s} {'yaw max':>9s} {'yaw RMSE':>9s} {'roll RMSE':>10s} {'pitch RMSE':>11s}  [rad]")
    for name in ("visual", "imu_only", "fused"):
        e = report.get(name, {}).get("errors", {})
        cells = [e.get(k, {}).get(m) for k, m in (("yaw", "max_abs"), ("yaw", "rmse"), ("roll", "rmse"), ("pitch", "rmse"))]
        print(f"      {name:10s} " + " ".join(f"{c:9.4f}" if c is not None else f"{'—':>9s}" for c in cells))
    figures = report.get("plots") or []
    print(f"      report: {out / 'run' / 'eval' / 'report.md'} "
          + (f"({len(figures)} figures inline)" if figures else f"(plots skipped: {report.get('plots_skipped')})"))

    print("[3/3] generating the C kernels, building the host example, running it on the same samples")
    exe = build_example(out / "c")
    example_input(seq, out / "run", out / "c" / "input.csv")
    with open(out / "c" / "output.csv", "w") as fh:
        subprocess.run([str(exe), *example_settings(summary), str(out / "c" / "input.csv")], check=True, stdout=fh)
    last = np.loadtxt(out / "c" / "output.csv", delimiter=",", skiprows=1)[-1]
    q_pipeline = np.loadtxt(out / "run" / "estimates.csv", delimiter=",", skiprows=1)[-1, 1:5]
    diff = float(np.abs(last[1:5] - q_pipeline).max())
    print(f"      host example final q = [{', '.join(f'{v:.6f}' for v in last[1:5])}], "
          f"yaw {last[7]:.4f} rad; |Δq| vs the pipeline = {diff:.1e}")
    return 0 if diff < 1e-5 else 1
