"""`hoverfuse run` on a ROS bag, and on many sequences at once.

A bag is first written as an ASL sequence into ``OUT/sequence`` (kept: ``hoverfuse evaluate OUT
--groundtruth OUT/sequence`` then scores it, peers included), then run like any sequence; the conversion's
counts go into summary.json under ``"bag"``.

Several sequences run in ``--jobs`` worker processes, each into ``OUT/<sequence name>``; one failing
sequence is reported in the table and does not stop the others. ``OUT/runs.md`` and ``OUT/runs.json``
hold the table of all of them.
"""
from __future__ import annotations

import json
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from hoverfuse.pyref.app.pipeline import RunConfig, run
from hoverfuse.pyref.datasets import rosbag


def run_source(source, out_dir, config: RunConfig, bag_options: dict | None = None) -> dict:
    """Run an ASL folder, or a bag through its ASL conversion; return the summary."""
    out = Path(out_dir)
    if not rosbag.is_bag(source):
        return run(source, out, config)
    converted = rosbag.convert(source, out / "sequence", overwrite=True,
                               progress=config.progress, **(bag_options or {}))
    summary = run(out / "sequence", out, config)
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


def _job(source: str, out: str, config: RunConfig, bag_options: dict) -> dict:
    t0 = time.perf_counter()
    try:
        s = run_source(source, out, config, bag_options)
    except (ValueError, OSError) as exc:  # the CLI's own error classes: report, go on with the others
        return {"sequence": source, "out": out, "error": str(exc), "seconds": time.perf_counter() - t0}
    return {"sequence": source, "out": out, "imu_samples": s["imu_samples"], "frames": s["frames"]["total"],
            "valid_visual_yaw": s["frames"]["valid_visual_yaw"], "heading_updates": s["heading_updates"]["used"],
            "rejected_calls": sum(sum(c.values()) for c in s["rejected_calls"]["fused"].values()),
            "seconds": time.perf_counter() - t0}


def run_many(sources, out_dir, config: RunConfig, jobs: int = 1, bag_options: dict | None = None) -> list[dict]:
    """Run every source into out_dir/<name>, ``jobs`` at a time; return one table row per source."""
    if jobs < 1:
        raise ValueError("--jobs must be at least 1")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    quiet = RunConfig(**{**vars(config), "progress": False})  # many bars on one terminal only garble it
    args = [(str(s), str(out / name), quiet, bag_options or {}) for s, name in zip(sources, output_names(sources))]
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
