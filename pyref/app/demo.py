"""`hoverfuse demo`: the whole job on a built-in default, from nothing to the paper's comparison.

1. simulate the default 106 s hover (an ASL folder with ground truth);
2. `hoverfuse run` it with `hoverfuse run`'s defaults (the C library's: the gyro-bias filter, improved visual mode) and `hoverfuse evaluate` it;
3. the same with the paper's configuration (the 4-state filter, paper visual mode), evaluated likewise;
4. generate the C kernels afresh, build the host example with make, feed it the paper run's IMU samples
   and visual yaws, and check that its final attitude equals the pipeline's (the host example is the
   4-state filter's program).

Everything goes into one folder (by default the per-user cache's demo/, outside any checkout), which
report.md there sums up: both configurations side by side, with a word on what the paper's figures show.
The demo ends by naming that folder and its size.
"""
from __future__ import annotations

import shutil
import subprocess
import textwrap
from pathlib import Path

import numpy as np

# name -> (what it is, RunConfig overrides): the defaults of `hoverfuse run` beside the paper's
CONFIGS = {"default": ("hoverfuse run's defaults", {}),
           "paper": ("the paper's 4-state model and paper visual mode", {"model": "paper", "visual_mode": "paper"})}
PARTS = ("sequence", *CONFIGS, "c")  # the demo's folders inside --out: the only ones it replaces


def register(subparsers) -> None:
    p = subparsers.add_parser("demo", help="simulate, run and evaluate the default and the paper's configuration, "
                                           "build the C example (built-in default)")
    p.add_argument("--out", default=None,
                   help="output folder (default: demo/ in the per-user cache, $XDG_CACHE_HOME/hoverfuse or "
                        "~/.cache/hoverfuse); the demo replaces its own sequence/, default/, paper/ and c/ there")
    p.add_argument("--duration", type=float, default=106.0, help="simulated flight in s (default 106)")
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=_main)


def default_out() -> Path:
    """demo/ in the per-user cache (created 0700): outside the source tree, never a shared /tmp path."""
    from hoverfuse.firmware_c.shared_library import cache_root, private_folder

    return private_folder(private_folder(cache_root()) / "demo")


def folder_size(path: Path) -> int:
    """Bytes in the regular files under path (symbolic links not followed)."""
    return sum(p.lstat().st_size for p in Path(path).rglob("*") if p.is_file() and not p.is_symlink())


def human_size(n: int) -> str:
    """n bytes in decimal units: "812 B", "4.2 kB", "485.3 MB"."""
    if n < 1000:
        return f"{n} B"
    exp = min(3, int(np.log10(n) // 3))
    return f"{n / 1000 ** exp:.1f} {('kB', 'MB', 'GB')[exp - 1]}"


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


def run_and_evaluate(seq: Path, run_dir: Path, overrides: dict) -> tuple[dict, dict]:
    """`hoverfuse run` (its defaults but for overrides) into run_dir and `hoverfuse evaluate` into run_dir/eval."""
    from hoverfuse.pyref.evaluation.evaluate import evaluate_run
    from hoverfuse.pyref.app.fusion import RunConfig, run

    if run_dir.exists():
        shutil.rmtree(run_dir)  # the demo's own folder: no stale eval/ from an earlier demo
    summary = run(seq, run_dir, RunConfig(**overrides))
    return summary, evaluate_run(run_dir, seq, run_dir / "eval")


def consistency_of(report: dict, key: str = "fused") -> tuple[list[float], float] | None:
    """(fraction inside ±3σ per axis x/y/z, mean NEES) of a filter after the warm-up, None without."""
    att = ((report.get("consistency") or {}).get(key) or {}).get("attitude")
    if not att:
        return None
    nees = att["mean_nees_full"] if att.get("mean_nees_full") is not None else att["mean_nees_diagonal"]
    return att["inside_3sigma"], float(nees)


def table_rows(reports: dict) -> list[tuple[str, str, list]]:
    """(configuration, estimator, [yaw max, yaw RMSE, roll RMSE, pitch RMSE, 3σ x, 3σ y, 3σ z, NEES])."""
    rows = []
    for name, report in reports.items():
        for key in ("visual", "imu_only", "fused"):
            e = report.get(key, {}).get("errors", {})
            cells = [e.get(k, {}).get(m) for k, m in (("yaw", "max_abs"), ("yaw", "rmse"), ("roll", "rmse"),
                                                       ("pitch", "rmse"))]
            c = consistency_of(report, key)
            rows.append((name, key, cells + (list(c[0]) + [c[1]] if c else [None] * 4)))
    return rows


HEADER = ("yaw max", "yaw RMSE", "roll RMSE", "pitch RMSE", "3σ x", "3σ y", "3σ z", "NEES")


def _cell(v, i: int) -> str:
    return "—" if v is None else (f"{v:.4f}" if i < 4 else f"{v:.3f}" if i < 7 else f"{v:.2f}")


def console_table(reports: dict) -> list[str]:
    lines = [f"      {'':8s} {'':9s} " + " ".join(f"{h:>10s}" for h in HEADER) + "  (angles in rad)"]
    for name, key, cells in table_rows(reports):
        lines.append(f"      {name:8s} {key:9s} " + " ".join(f"{_cell(v, i):>10s}" for i, v in enumerate(cells)))
    return lines


def comment(reports: dict) -> list[str]:
    """What the paper configuration's consistency figures (Fig. 9, the NEES) say, the default's beside them."""
    paper, default = consistency_of(reports["paper"]), consistency_of(reports["default"])
    if paper is None or default is None:
        return ["The flight is too short for the consistency figures (they start after a 10 s warm-up)."]
    (cov_p, nees_p), (cov_d, nees_d) = paper, default
    worst = int(np.argmin(cov_p))
    fmt = lambda cov: "/".join(f"{100 * v:.1f}\u00a0%" for v in cov)  # noqa: E731
    over = nees_p > 2 * 3  # a mean NEES of twice its expected 3: the errors are ~1.4× the σ the filter claims
    text = (f"The paper configuration's fused filter {'is overconfident' if over else 'is about consistent'}: its "
            f"mean NEES is {nees_p:.1f}, where a consistent filter gives about 3, and {100 * cov_p[worst]:.1f}\u00a0% of "
            f"its samples lie inside ±3σ about {'xyz'[worst]} (x/y/z {fmt(cov_p)}; 99.7\u00a0% expected)")
    if over:
        text += (", which Fig. 9 shows as errors leaving the ±3σ band. Its 4-state model has no bias state: the "
                 "simulated IMU's gyro and accelerometer biases become attitude errors (a steady tilt of about "
                 "b_a/g) that its covariance does not describe")
    return [text + f". The default configuration (the gyro-bias filter, whose σ adds the tilt an unestimated b_a "
            f"leaves) estimates the gyro bias and levels from a window: mean NEES "
            f"{nees_d:.2f}, inside ±3σ x/y/z {fmt(cov_d)}."]


def write_report(out: Path, reports: dict) -> Path:
    """out/report.md: both configurations side by side, the comment, links to both evaluation reports."""
    lines = ["# hoverfuse demo", "", "The same simulated hover run with two configurations and evaluated "
             "(`hoverfuse evaluate`: errors after aligning the initial yaw; ±3σ and NEES after a 10 s warm-up):", ""]
    for name, (what, _) in CONFIGS.items():
        lines.append(f"- **{name}**: {what}; report [{name}/eval/report.md]({name}/eval/report.md)")
    lines += ["", "| configuration | estimator | " + " | ".join(HEADER) + " |", "|---|---|" + "---:|" * len(HEADER)]
    for name, key, cells in table_rows(reports):
        lines.append(f"| {name} | {key} | " + " | ".join(_cell(v, i) for i, v in enumerate(cells)) + " |")
    lines += ["", "Angles in rad; 3σ: the fraction of samples with |δ_i| ≤ 3σ_i; NEES: the mean δᵀC⁻¹δ.", "",
              "## The paper's figures", ""] + comment(reports) + [
              "", "The C host example (c/) re-runs the paper configuration's samples; its final attitude "
              "matches the pipeline's.", ""]
    (out / "report.md").write_text("\n".join(lines))
    return out / "report.md"


def check_example(seq: Path, paper_dir: Path, summary: dict, work: Path) -> float:
    """Build the host example, run it on the paper run's samples, return |Δq| of its final q vs the pipeline's."""
    exe = build_example(work)
    example_input(seq, paper_dir, work / "input.csv")
    with open(work / "output.csv", "w") as fh:
        subprocess.run([str(exe), *example_settings(summary), str(work / "input.csv")], check=True, stdout=fh)
    last = np.loadtxt(work / "output.csv", delimiter=",", skiprows=1)[-1]
    q_pipeline = np.loadtxt(paper_dir / "estimates.csv", delimiter=",", skiprows=1)[-1, 1:5]
    diff = float(np.abs(last[1:5] - q_pipeline).max())
    print(f"      host example final q = [{', '.join(f'{v:.6f}' for v in last[1:5])}], "
          f"yaw {last[7]:.4f} rad; |Δq| vs the pipeline = {diff:.1e}")
    return diff


def _main(args) -> int:
    from hoverfuse.pyref.sim.simulator import simulate

    out = Path(args.out) if args.out else default_out()
    out.mkdir(parents=True, exist_ok=True)
    print(f"[1/4] simulating a {args.duration:g} s hover -> {out / 'sequence'}")
    seq = simulate(out / "sequence", duration=args.duration, seed=args.seed, overwrite=True)  # the demo owns it
    reports, summaries = {}, {}
    for step, (name, (what, overrides)) in enumerate(CONFIGS.items(), start=2):
        print(f"[{step}/4] {name}: {what} (generated C, float), IMU+camera and IMU-only; running and evaluating")
        summaries[name], reports[name] = run_and_evaluate(seq, out / name, overrides)
        s = summaries[name]
        print(f"      {s['imu_samples']} IMU samples, {s['frames']['total']} frames, "
              f"{s['heading_updates']['used']} heading updates, {s['timing']['total_s']:.1f} s; "
              f"{len(reports[name].get('plots') or [])} figures in {out / name / 'eval' / 'report.md'}")
    print("[4/4] generating the C kernels, building the host example, running it on the paper run's samples")
    diff = check_example(seq, out / "paper", summaries["paper"], out / "c")
    print(*console_table(reports), sep="\n")
    print(*(textwrap.fill(line, 110, initial_indent=" " * 6, subsequent_indent=" " * 6) for line in comment(reports)),
          sep="\n")
    report = write_report(out, reports)
    sizes = ", ".join(f"{p} {human_size(folder_size(out / p))}" for p in PARTS if (out / p).exists())
    print(f"demo output: {out} ({human_size(folder_size(out))}: {sizes}); summary: {report}")
    return 0 if diff < 1e-5 else 1
