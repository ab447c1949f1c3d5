"""The camera–IMU time offset: `hoverfuse calibrate-time` against simulated offsets, and the run with the
estimate against the run on time stamps.

    python bench/time_offset.py [--offsets-ms 5 15 30] [--cases fast-yaw:0 flight:11 ...] [--keep DIR]

Each case (scenario:seed[:gs], gs = global shutter, --rolling-shutter-ms 0) is simulated once on time;
each offset S is then the same sequence with its frames stamped S early, exactly what ``hoverfuse
simulate --cam-time-offset S`` writes (tests/pyref/sim/test_sim_time_offset.py: the same images, the stamps
S earlier), linked rather than rendered again. Per offset: calibrate-time's estimate against S, with the
rolling shutter's readout where there is one taken from the sequence's cam0 sensor.yaml (line_delay x rows,
which simulate writes: checked against simulation.yaml's readout), so the estimate is the offset on top of
the readout; the middle row's offset that the fit measures is beside it (S + readout/2 expected). And the
fused yaw max error (`hoverfuse evaluate`) of the runs, each with the readout from sensor.yaml: on time
stamps without an offset, on the shifted stamps uncorrected, on the shifted stamps with the estimate; with
a rolling shutter also with the estimate and --readout 0 (the frames at their stamps' time, as before the
readout was known). The targets: the estimate within 1 ms; the run with it within 1.1x + 0.002 rad of the
run on time stamps.
The flights run 30 s (their turns and climbs start earlier in a shorter run) to keep the bench short.
"""
from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
from pathlib import Path

import yaml

from hoverfuse.pyref.app import time_offset
from hoverfuse.pyref.app.fusion import RunConfig, run
from hoverfuse.pyref.datasets import asl
from hoverfuse.pyref.evaluation.evaluate import evaluate_run
from hoverfuse.pyref.sim import simulator, truth

# tuning seed 0, and held-out seeds (simulator.HELD_OUT_SEEDS), which no default was tuned on
CASES = ("fast-yaw:0", "fast-yaw:10", "flight:11", "flight:12", "aggressive:13", "aggressive:14", "aggressive:10:gs")
DURATION = {"flight": 30.0, "aggressive": 30.0}  # fast-yaw: its own 106 s (the turns are at 30-54 s)
TARGET_MS = 1.0
TARGET_RATIO, TARGET_ABS = 1.1, 0.002


def simulate_case(case: str, root: Path) -> tuple[Path, float]:
    """The case's sequence on time stamps, and its rolling shutter's readout (s)."""
    scenario, seed, *flags = case.split(":")
    out = root / case.replace(":", "_")
    kw = {"rolling_shutter_ms": 0.0} if "gs" in flags else {}
    simulator.simulate(out, duration=DURATION.get(scenario), seed=int(seed), scenario=scenario, **kw)
    meta = yaml.safe_load((out / "simulation.yaml").read_text())
    readout = float(meta["images"].get("rolling_shutter_ms", 0.0)) * 1e-3
    stated = asl.read_camera(out / "mav0" / "cam0").readout_s  # what calibrate-time and the run read
    if abs(stated - readout) > 1e-12:
        raise RuntimeError(f"{out}: cam0/sensor.yaml states a {stated} s readout, simulation.yaml {readout} s")
    return out, readout


def shifted(seq: Path, offset_s: float, out: Path) -> Path:
    """seq with its frames stamped offset_s early (t_cam = t_imu - S): the stamps rewritten, the rest linked."""
    m, o = seq / "mav0", out / "mav0"
    (o / "cam0").mkdir(parents=True)
    for name in os.listdir(m):
        if name != "cam0":
            os.symlink(m / name, o / name)
    shutil.copyfile(m / "cam0" / "sensor.yaml", o / "cam0" / "sensor.yaml")
    os.symlink(m / "cam0" / "data", o / "cam0" / "data")
    cam = asl.read_camera(m / "cam0")
    stamps = cam.t_ns - truth.offset_ns(offset_s)
    (o / "cam0" / "data.csv").write_text(asl.CAM_HEADER + "\n" + "".join(
        f"{int(t)},{f.name}\n" for t, f in zip(stamps.tolist(), cam.files)))
    truth.write_time_offset(out, offset_s)
    return out


def yaw_max(seq: Path, out: Path, offset: float | None, groundtruth: Path, readout: float | None = None) -> float:
    run(seq, out, RunConfig(progress=False, cam_time_offset=offset, cam_readout=readout))
    return float(evaluate_run(out, groundtruth, plots=False)["fused"]["errors"]["yaw"]["max_abs"])


def bench_case(case: str, offsets_ms: list[float], root: Path) -> list[dict]:
    seq, readout = simulate_case(case, root)
    on_time = yaw_max(seq, root / "run_on_time", None, seq)
    rows = []
    for ms in offsets_ms:
        s = ms * 1e-3
        var = shifted(seq, s, root / f"{seq.name}_{ms:g}ms")
        fit, _, _ = time_offset.calibrate(var)  # the readout from cam0/sensor.yaml
        rows.append({"case": case, "readout_ms": readout * 1e3, "true_ms": ms, "mid_ms": fit.mid_row_s * 1e3,
                     "estimate_ms": fit.offset_s * 1e3, "error_ms": (fit.offset_s - s) * 1e3,
                     "sigma_ms": fit.sigma_s * 1e3, "sigma_corr_ms": fit.sigma_corr_s * 1e3, "peak": fit.peak_rate,
                     "on_time": on_time,
                     "late": yaw_max(var, root / "run_late", None, seq),
                     "fixed": yaw_max(var, root / "run_fixed", fit.offset_s, seq),
                     "stamp": yaw_max(var, root / "run_stamp", fit.offset_s, seq, 0.0) if readout > 0 else None})
        for d in ("run_late", "run_fixed", "run_stamp"):
            shutil.rmtree(root / d, ignore_errors=True)
    shutil.rmtree(root / "run_on_time")
    return rows


def render(rows: list[dict]) -> list[str]:
    lines = ["## calibrate-time against the simulated offset, and the fused yaw max error of the runs [rad]", "",
             "| case | readout [ms] | fastest turn [rad/s] | S [ms] | middle row, fitted [ms] | estimate [ms] | error [ms] "
             "| σ [ms] | σ, correlated [ms] | on time | shifted, uncorrected | shifted, estimate | estimate / on time "
             "| shifted, estimate, --readout 0 |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        lines.append(f"| {r['case']} | {r['readout_ms']:.0f} | {r['peak']:.2f} | {r['true_ms']:g} | "
                     f"{r['mid_ms']:.3f} | {r['estimate_ms']:.3f} | {r['error_ms']:+.3f} | {r['sigma_ms']:.3f} | "
                     f"{r['sigma_corr_ms']:.3f} | "
                     f"{r['on_time']:.4f} | {r['late']:.4f} | {r['fixed']:.4f} | {r['fixed'] / r['on_time']:.3f} | "
                     + ("—" if r["stamp"] is None else f"{r['stamp']:.4f}") + " |")
    worst = max(abs(r["error_ms"]) for r in rows)
    z = max(abs(r["error_ms"]) / r["sigma_corr_ms"] for r in rows)
    ok_runs = all(r["fixed"] <= TARGET_RATIO * r["on_time"] + TARGET_ABS for r in rows)
    lines += ["", "estimate: the fitted middle row's offset less readout/2, the readout from cam0/sensor.yaml's "
              "line_delay; every run but the last column's adds readout/2 to the frame times",
              f"worst |estimate - S|: {worst:.3f} ms (target <= {TARGET_MS:g} ms): "
              f"{'met' if worst <= TARGET_MS else 'NOT met'}; worst |estimate - S| / correlated σ: {z:.2f}",
              f"run with the estimate within {TARGET_RATIO}x + {TARGET_ABS} rad of the run on time stamps in every "
              f"row: {'met' if ok_runs else 'NOT met'}"]
    return lines


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--offsets-ms", type=float, nargs="+", default=[5.0, 15.0, 30.0])
    p.add_argument("--cases", nargs="+", default=list(CASES), help="scenario:seed[:gs] (gs: global shutter)")
    p.add_argument("--keep", type=Path, help="simulate into this folder and keep it (default: a temporary one)")
    args = p.parse_args()
    if args.keep is not None:
        args.keep.mkdir(parents=True, exist_ok=True)  # mkdtemp needs its folder
    rows = []
    for case in args.cases:
        root = Path(tempfile.mkdtemp(prefix="time_offset_", dir=args.keep))
        try:
            rows += bench_case(case, args.offsets_ms, root)
        finally:
            if args.keep is None:
                shutil.rmtree(root, ignore_errors=True)
        print(f"{case}: done", file=sys.stderr)
    print("\n".join(render(rows)))
    return 0


if __name__ == "__main__":
    from figures import run_and_record  # records the output in docs/figures.md; --no-record: print only
    sys.exit(run_and_record(main, __file__))
