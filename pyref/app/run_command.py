"""`hoverfuse run`: the subcommand's flags, one sequence or a ROS bag, and many sequences at once.

The flags make a :class:`~hoverfuse.pyref.app.fusion.RunConfig`; each source then runs through
``fusion.run`` (the fusion loop), and nothing below this module imports it back.

A bag is first written as an ASL sequence into ``OUT/sequence`` (kept: ``hoverfuse evaluate OUT
--groundtruth OUT/sequence`` then scores it, peers included), then run like any sequence; the conversion's
counts go into summary.json under ``"bag"``.

Several sequences run in ``--jobs`` worker processes, each into ``OUT/<sequence name>``; one failing
sequence is reported in the table (its folder removed) and does not stop the others. ``OUT/runs.md`` and
``OUT/runs.json`` hold the table of all of them.

OUT follows the one output rule (:mod:`hoverfuse.pyref.output_folder`): a non-empty OUT needs
``--overwrite``, which replaces what a run writes (RUN_OWNED, a stale ``eval/`` included, and the folders
of a previous many-sequence run); the run is built next to OUT and renamed onto it when it succeeds.
"""
from __future__ import annotations

import json
import shutil
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from hoverfuse.pyref import output_folder
from hoverfuse.pyref.app import estimators
from hoverfuse.pyref.app.fusion import RunConfig, run
from hoverfuse.pyref.datasets import rosbag


def register(subparsers) -> None:
    p = subparsers.add_parser("run", help="run the IMU+camera EKF and the IMU-only EKF over a sequence or a ROS bag")
    p.add_argument("sequence", nargs="+", help="ASL/EuRoC folder (containing mav0/), ROS1 .bag or ROS2 bag folder; "
                                               "several run into OUT/<name> each")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--jobs", type=int, default=1, help="sequences run in parallel processes (default 1)")
    p.add_argument("--backend", choices=("c", "python"), default="c",
                   help="c: the generated C filter via ctypes (default); python: the numpy reference")
    p.add_argument("--precision", choices=("float", "double"), default="float", help="C build (default float)")
    p.add_argument("--model", choices=estimators.MODELS, default=RunConfig.model,
                   help="bias: q and gyro bias (default, the C library's: the best of the three on the simulated "
                        "flights and on real hand-held IMU data); bias-accel: q, gyro and accelerometer bias "
                        "(sustained accelerations enter b_a); paper: the 4-state filter")
    p.add_argument("--visual-mode", choices=estimators.VISUAL_MODES, default=RunConfig.visual_mode,
                   help="improved (default): keyframe registration levelled with the filter's roll/pitch, "
                        "patches re-sampled by the predicted motion, texture-aware windows, per-frame sigma for the "
                        "heading update; paper: frame-to-frame homography with sub-pixel peaks (Algorithm 1)")
    p.add_argument("--visual-backend", choices=estimators.VISUAL_BACKENDS, default="c",
                   help="c: the C visual yaw via ctypes (default; modes paper and improved); "
                        "python: pyref")
    p.add_argument("--initial-yaw", type=float, default=0.0, help="initial yaw in rad (no compass: default 0)")
    p.add_argument("--heading-sigma", type=float, default=RunConfig.heading_sigma,
                   help="rad: every heading without its own sigma (in paper mode with a bias model, the floor of "
                        "the --visual-walk sigma)")
    p.add_argument("--visual-correlation", type=float, default=RunConfig.visual_correlation_s,
                   help="s, improved mode, bias models: the visual sigma is inflated to one independent heading per this "
                        "time (frames of one keyframe share its error; default %(default)s, 0: none)")
    p.add_argument("--visual-walk", type=float, default=RunConfig.visual_walk,
                   help="rad per frame, paper mode, bias models: the frame-to-frame yaw's random-walk step, which sets "
                        "its heading sigma where its error spectrum meets the gyro's (default %(default)s, 0: the "
                        "heading sigma)")
    p.add_argument("--accel-tau", type=float, default=RunConfig.bias_accel_tau,
                   help="s, the bias models' gravity pre-filter time constant (default %(default)s)")
    p.add_argument("--accel-sigma", type=float, default=RunConfig.accel_sigma,
                   help="m/s^2, --model paper only (the bias models use the C library's 0.2 plus the measured spread)")
    p.add_argument("--gyro-bias-sigma", type=float, default=RunConfig.gyro_bias_sigma,
                   help="rad/s of unmodelled gyro bias added to the process noise, --model paper only "
                        "(the bias models estimate it)")
    p.add_argument("--decode-threads", type=int, default=RunConfig.decode_threads,
                   help="threads decoding frames ahead of the visual yaw (default %(default)s)")
    _add_camera_timing_arguments(p)
    p.add_argument("--imu-only", action="store_true",
                   help="leave the camera out on purpose (said on the console); without it, a run in which no "
                        "frame gives a visual yaw stops with the counts")
    p.add_argument("--no-progress", action="store_true", help="no progress bar (there is none off a terminal)")
    output_folder.add_overwrite_argument(p, "run")
    rosbag.add_bag_arguments(p.add_argument_group("ROS bags"))
    p.set_defaults(func=_main)


def _add_camera_timing_arguments(p) -> None:
    """When each frame's heading counts: its latency, the camera-IMU offset, the readout; and the M4F's
    real-time configuration of improved mode."""
    p.add_argument("--heading-latency", type=float, default=RunConfig.heading_latency, metavar="S",
                   help="s: each heading becomes available this long after its frame's capture and is fused then "
                        "(the IMU loop runs on meanwhile; default %(default)s)")
    p.add_argument("--latency-compensation", choices=("on", "off"), default=RunConfig.latency_compensation,
                   help="on: a late heading is fused at its capture time, through the history of the filter's "
                        "predicted yaw increments (default); off: fused as if it were current (naive)")
    p.add_argument("--cam-time-offset", type=float, default=None, metavar="S",
                   help="s, the camera-IMU time offset in Kalibr's convention t_imu = t_cam + S (timeshift_cam_imu; "
                        "hoverfuse calibrate-time estimates it): each frame is used at its stamp + S (default: the "
                        "cam0 sensor.yaml's timeshift_cam_imu, else 0)")
    p.add_argument("--readout", type=float, default=None, metavar="S",
                   help="s, a rolling shutter's readout, first row to last: each frame is used at its middle row, "
                        "stamp + offset + S/2 (default: the cam0 sensor.yaml's line_delay x rows, else 0: global shutter)")
    p.add_argument("--m4f-realtime", action="store_true",
                   help="improved mode as a 20 Hz, 168 MHz M4F runs it: at most 2 windows measured again, and a "
                        "switch's key made on the next frame, which gives no heading (docs/firmware.md)")


def _main(args) -> int:
    config = RunConfig(backend=args.backend, precision=args.precision, model=args.model,
                       visual_mode=args.visual_mode,
                       visual_backend=args.visual_backend,
                       initial_yaw=args.initial_yaw, heading_sigma=args.heading_sigma,
                       visual_correlation_s=args.visual_correlation, visual_walk=args.visual_walk,
                       bias_accel_tau=args.accel_tau,
                       accel_sigma=args.accel_sigma, gyro_bias_sigma=args.gyro_bias_sigma,
                       decode_threads=args.decode_threads, progress=not args.no_progress,
                       heading_latency=args.heading_latency,
                       latency_compensation=args.latency_compensation,
                       cam_time_offset=args.cam_time_offset, cam_readout=args.readout,
                       m4f_realtime=args.m4f_realtime).validate()
    bag = rosbag.bag_options(args)
    with output_folder.building(args.out, args.overwrite, "run", run_owned) as tmp:
        if len(args.sequence) > 1:
            rows = run_many(args.sequence, tmp, config, args.jobs, bag, imu_only=args.imu_only, final_dir=args.out)
        else:
            summary = run_source(args.sequence[0], tmp, config, bag, imu_only=args.imu_only, final_dir=args.out)
    if len(args.sequence) > 1:
        print(render_table(rows), end="")
        return 1 if any("error" in r for r in rows) else 0
    f = summary["frames"]
    print(f"{summary['imu_samples']} IMU samples, {f['total']} frames ({f['valid_visual_yaw']} with a visual yaw, "
          f"skipped: {f['skipped'] or 'none'}), {summary['heading_updates']['used']} heading updates; "
          f"{summary['timing']['total_s']:.1f} s -> {args.out}")
    return 0


# what `hoverfuse run` writes into OUT (outputs.py's files, a bag's sequence/, a many-sequence table), and
# evaluate's default eval/, stale once the run is replaced
RUN_OWNED = ("fused.tum", "imu_only.tum", "estimates.csv", "estimates_imu_only.csv", "visual_yaw.csv",
             "summary.json", "sequence", "eval", "runs.json", "runs.md")


def run_owned(entry: Path) -> bool:
    """An entry of OUT that a previous run wrote: RUN_OWNED, or a folder of a many-sequence run."""
    return entry.name in RUN_OWNED or (entry.is_dir() and (entry / "summary.json").is_file())


def run_source(source, out_dir, config: RunConfig, bag_options: dict | None = None, imu_only: bool = False,
               final_dir=None) -> dict:
    """Run an ASL folder, or a bag through its ASL conversion; return the summary.

    ``final_dir``: where out_dir will be renamed to (a bag's summary names its sequence there)."""
    out = Path(out_dir)
    if not rosbag.is_bag(source):
        return run(source, out, config, imu_only=imu_only)
    converted = rosbag.convert(source, out / "sequence", overwrite=True,
                               progress=config.progress, **(bag_options or {}))
    summary = run(out / "sequence", out, config, imu_only=imu_only)
    summary["sequence"] = str((Path(final_dir or out) / "sequence").resolve())
    summary["bag"] = converted
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary


def output_names(sources) -> list[str]:
    """One folder name per source: its own name, made unique with a numeric suffix."""
    names = []
    for s in sources:
        base = Path(s).resolve().name.removesuffix(".bag") or "sequence"
        name, k = base, 1
        while name in names:  # also past a source whose own name looks like a suffixed one (a, a_2, ...)
            k += 1
            name = f"{base}_{k}"
        names.append(name)
    return names


def _job(source: str, out: str, config: RunConfig, bag_options: dict, imu_only: bool = False,
         final: str | None = None) -> dict:
    """One source of run_many into ``out`` (later renamed to ``final``, the row's "out")."""
    t0 = time.perf_counter()
    try:
        s = run_source(source, out, config, bag_options, imu_only, final)
    except (ValueError, OSError) as exc:  # the CLI's own error classes: report, go on with the others
        shutil.rmtree(out, ignore_errors=True)  # nothing half-written (a bag's sequence/)
        return {"sequence": source, "out": final or out, "error": str(exc), "seconds": time.perf_counter() - t0}
    return {"sequence": source, "out": final or out, "imu_samples": s["imu_samples"], "frames": s["frames"]["total"],
            "valid_visual_yaw": s["frames"]["valid_visual_yaw"], "heading_updates": s["heading_updates"]["used"],
            "rejected_calls": sum(sum(c.values()) for c in s["rejected_calls"]["fused"].values()),
            "seconds": time.perf_counter() - t0}


def run_many(sources, out_dir, config: RunConfig, jobs: int = 1, bag_options: dict | None = None,
             imu_only: bool = False, final_dir=None) -> list[dict]:
    """Run every source into out_dir/<name>, ``jobs`` at a time; return one table row per source
    (``final_dir``: where out_dir will be renamed to, which the rows name)."""
    if jobs < 1:
        raise ValueError("--jobs must be at least 1")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    final = Path(final_dir or out)
    quiet = RunConfig(**{**vars(config), "progress": False})  # many bars on one terminal only garble it
    args = [(str(s), str(out / name), quiet, bag_options or {}, imu_only, str(final / name))
            for s, name in zip(sources, output_names(sources))]
    if jobs == 1:
        rows = [_job(*a) for a in args]
    else:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            rows = list(pool.map(_job, *zip(*args)))
    (out / "runs.json").write_text(json.dumps(rows, indent=2) + "\n")
    (out / "runs.md").write_text(render_table(rows))
    return rows


def render_table(rows: list[dict]) -> str:
    head = "| sequence | output | IMU samples | frames | valid visual yaw | heading updates | rejected calls | s |"
    lines = [head, "|---" * 8 + "|"]
    for r in rows:
        if "error" in r:
            lines.append(f"| {r['sequence']} | {r['out']} | error: {r['error']} | | | | | {r['seconds']:.1f} |")
        else:
            lines.append(f"| {r['sequence']} | {r['out']} | {r['imu_samples']} | {r['frames']} "
                         f"| {r['valid_visual_yaw']} | {r['heading_updates']} | {r['rejected_calls']} "
                         f"| {r['seconds']:.1f} |")
    return "\n".join(lines) + "\n"
