"""Robustness of the default configuration: scenarios x seeds x estimators, and BROAD.

1. Simulated flights (`hoverfuse simulate`): hover, vibration, flight, aggressive (and any other scenario
   named), each on the tuning seeds and, reported apart, on the held-out seeds of pyref/sim/simulator.py.
   Every sequence is run with `hoverfuse run`'s defaults ("default") and with the paper's configuration
   (`--model paper --visual-mode paper`), both fused and IMU-only, and scored by `hoverfuse evaluate` with
   the peers VQF, imufusion, Madgwick and Mahony (IMU-only, their defaults). Each cell is the mean over the
   seeds; "worst" columns are the worst seed.
2. BROAD (`--broad DIR`, folders of BROAD's .hdf5 trials; not in the repository): IMU-only inclination RMSE
   over the movement samples, the C library's default filter, the paper's 4-state filter and the peers;
   the trials the defaults were chosen on (BROAD_TUNING) apart from the others.

    python bench/robustness.py [--scenarios hover vibration flight aggressive] [--seeds-tuning 0 1 2]
        [--seeds-held-out 10 11 12 13 14] [--work DIR] [--broad DIR]
"""
from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from hoverfuse.pyref.evaluation.evaluate import evaluate_run  # noqa: E402
from hoverfuse.pyref.sim.simulator import HELD_OUT_SEEDS, TUNING_SEEDS  # noqa: E402

PEERS = ("vqf", "imufusion", "madgwick", "mahony")
CONFIGS = {"default": [], "paper": ["--model", "paper", "--visual-mode", "paper"]}
BROAD_TUNING = ("02", "07", "11", "15", "25")  # the trials the defaults were chosen on
HOVER_FAMILY_S = 40.0  # hover-like scenarios run 40 s (their default is 106 s); flight/aggressive their own 60 s


def hoverfuse(*args) -> None:
    subprocess.run([sys.executable, "-m", "hoverfuse.pyref.app.cli", *map(str, args)], check=True,
                   stdout=subprocess.DEVNULL)


def sequence(work: Path, scenario: str, seed: int) -> Path:
    """The simulated sequence (made once, kept in work/ for reruns)."""
    seq = work / "sequences" / f"{scenario}-{seed}"
    if not (seq / "mav0").is_dir():
        extra = [] if scenario in ("flight", "aggressive") else ["--duration", HOVER_FAMILY_S]
        hoverfuse("simulate", "--scenario", scenario, "--seed", seed, *extra, "--overwrite", seq)
    return seq


def scores(work: Path, scenario: str, seed: int) -> dict[str, dict]:
    """estimator -> its figures on one sequence: both configurations fused and IMU-only, and the peers."""
    seq = sequence(work, scenario, seed)
    out = {}
    for name, options in CONFIGS.items():
        run = work / "runs" / name / f"{scenario}-{seed}"
        hoverfuse("run", seq, "--out", run, "--overwrite", "--no-progress", *options)
        r = evaluate_run(run, seq, plots=False, peer_names=list(PEERS) if name == "default" else None)
        for key in ("fused", "imu_only"):
            out[f"{name} {key.replace('_', '-')}"] = figures(r[key], r["consistency"].get(key))
        out[f"{name} visual"] = {"yaw_max": r["visual"]["errors"]["yaw"]["max_abs"]}
        for peer in r.get("peers", {}) if name == "default" else ():
            out[peer] = figures(r["peers"][peer], None)
    return out


def figures(r: dict, consistency: dict | None) -> dict:
    e = r["errors"]
    f = {"roll": e["roll"]["rmse"], "pitch": e["pitch"]["rmse"], "yaw_max": e["yaw"]["max_abs"]}
    if consistency:
        f["inside3"] = min(consistency["attitude"]["inside_3sigma"])
        f["nees"] = consistency["attitude"]["mean_nees_full"]
        gb = (consistency.get("bias") or {}).get("gyro_bias")
        if gb:
            f["bg_max"] = max(gb["max_abs"])
    return f


COLUMNS = (("roll", "roll RMSE", "mean"), ("pitch", "pitch RMSE", "mean"), ("yaw_max", "yaw max", "mean"),
           ("yaw_max", "worst yaw max", "max"), ("inside3", "worst ±3σ", "min"), ("nees", "mean NEES", "mean"),
           ("bg_max", "worst b_g error [rad/s]", "max"))


def table(title: str, per_seed: list[dict[str, dict]]) -> None:
    print(f"\n## {title}\n")
    print("| estimator | " + " | ".join(c[1] for c in COLUMNS) + " |")
    print("|---|" + "---:|" * len(COLUMNS))
    for est in per_seed[0]:
        cells = []
        for key, _, how in COLUMNS:
            values = [s[est][key] for s in per_seed if key in s.get(est, {})]
            cells.append("—" if not values else f"{getattr(np, how)(values):.4f}")
        print(f"| {est} | " + " | ".join(cells) + " |")


def broad(folder: Path) -> None:
    from c_filter import broad_trials, inclination_rmse, peer_rmse

    from hoverfuse.firmware_c.bias_binding import CBias, CBiasLibrary
    from hoverfuse.firmware_c.binding import CEkf
    from hoverfuse.pyref.evaluation.peers import run_peer

    rows = {}
    lib = CBiasLibrary("float")
    for name, gyr, acc, dt, ref, mask in broad_trials(folder):
        bias = CBias(library=lib)  # hf_bias_default_settings
        bias.init(acc[0], 0.0)
        q, _, _ = bias.run_batch(gyr, acc, np.full(len(gyr), dt))
        paper = CEkf()
        paper.init(acc[0], 0.0)
        qp, _ = paper.run_batch(gyr, acc, np.full(len(gyr), dt))
        t_ns = np.round(np.arange(len(gyr)) * dt * 1e9).astype(np.int64)
        res = {"default": inclination_rmse(q.astype(np.float64), ref, mask),
               "paper": inclination_rmse(qp.astype(np.float64), ref, mask)}
        for peer in PEERS:
            res[peer] = inclination_rmse(run_peer(peer, t_ns, gyr, acc), ref, mask)
        rows[name] = res
    names = list(next(iter(rows.values())))
    for split, keep in (("tuning", True), ("held out", False)):
        trials = [t for t in rows if (t[:2] in BROAD_TUNING) == keep]
        if not trials:
            continue
        print(f"\n## BROAD, {split} trials: IMU-only inclination RMSE [deg]\n")
        print("| trial | " + " | ".join(names) + " | default / vqf |")
        print("|---|" + "---:|" * (len(names) + 1))
        for t in trials:
            ratio = rows[t]["default"] / rows[t]["vqf"]
            print(f"| {t} | " + " | ".join(f"{rows[t][n]:.3f}" for n in names) + f" | {ratio:.2f} |")
        mean = {n: np.mean([rows[t][n] for t in trials]) for n in names}
        worst = max(rows[t]["default"] / rows[t]["vqf"] for t in trials)
        print("| mean | " + " | ".join(f"{mean[n]:.3f}" for n in names) + f" | worst {worst:.2f} |")


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenarios", nargs="+", default=["hover", "vibration", "flight", "aggressive"])
    p.add_argument("--seeds-tuning", nargs="*", type=int, default=list(TUNING_SEEDS))
    p.add_argument("--seeds-held-out", nargs="*", type=int, default=list(HELD_OUT_SEEDS))
    p.add_argument("--work", type=Path, default=Path.home() / ".cache" / "hoverfuse" / "bench-robustness")
    p.add_argument("--broad", type=Path, help="a folder of BROAD .hdf5 trials")
    args = p.parse_args()
    print("Means over the seeds; the paper configuration is --model paper --visual-mode paper; peers IMU-only.")
    for scenario in args.scenarios:
        for split, seeds in (("tuning seeds", args.seeds_tuning), ("held-out seeds", args.seeds_held_out)):
            if seeds:
                table(f"{scenario}, {split} {', '.join(map(str, seeds))}",
                      [scores(args.work, scenario, s) for s in seeds])
    if args.broad:
        broad(args.broad)
    return 0


if __name__ == "__main__":
    from figures import run_and_record
    sys.exit(run_and_record(main, __file__))
