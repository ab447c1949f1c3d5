"""Accuracy of the bias-aware filter (issue 11), printed as tables (no pass/fail).

    python bench/bias_filter.py [--broad /work/shared/data/broad/hdf5] [--skip-broad] [--skip-hover]
                                [--skip-throughput] [--backend c|python] [--pipeline [SCENARIO ...]]

1. BROAD (real IMU, optical ground truth), IMU only, default settings: inclination RMSE in degrees over
   the movement samples (BROAD's metric, as bench/c_filter.py), for the bias model (gyro bias, and gyro +
   accel bias), the paper's 4-state filter (C, defaults and the tuned noise of bench/c_filter.py), vqf 6D
   and imufusion, all in this run on the same samples.
   The bias model runs in the C float build (hf_bias_run_batch) or, with --backend python, in pyref.
2. Host throughput: µs per sample of hf_bias_run_batch (float, both models, heading every 10th) against
   vqf's VQF.updateBatch (6D) on the same 21,388-sample hover, best of 5, in this run.
4. With --pipeline: `hoverfuse run` of rendered 106 s scenarios (--visual-mode, default improved) with each
   model, evaluated: visual / fused / IMU-only yaw max error, fused roll/pitch RMSE, z gyro bias error, 3σ
   coverage.
5. With --diagnose (after --pipeline, on the same --work): what limits the hover targets. (a) The tilt the
   simulator's accelerometer bias leaves: RMS of b_a,x/g and b_a,y/g (≈ the pitch and roll error of a
   filter that never learns b_a), and a lower bound for any filter with the prior mean b_a = 0: one that
   learns b_a exactly and at once during every yaw manoeuvre of simulation.yaml but, at constant yaw,
   cannot tell b_a's random walk from a tilt. (b) Whether the visual yaw's error is smoothable: its
   autocorrelation at 1 frame and 1 s, its white part (frame-to-frame differences / √2), the
   autocorrelation of those differences at 1 frame (≈ 0: a random walk's white steps, the paper mode's, whose
   std is the step of --visual-walk), and the max of its centred 1 s and 5 s moving averages against its
   max (what even a non-causal smoother would leave). Of the --visual-mode's runs.
3. Simulated 106 s hover scenarios (IMU synthesized by the simulator, seed 0; the heading is the true yaw
   plus 1 mrad white noise at 20 Hz, standing in for the improved visual yaw): roll/pitch RMSE, yaw max
   error, z gyro bias error after 30 s, the largest |z gyro bias estimate| (without heading: how far the
   unobservable vertical bias wanders from its prior mean 0), and the fraction of samples with |δ_i| ≤ 3σ_i after 10 s.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from c_filter import broad_trials, inclination_rmse, paper_filter_rmse, peer_rmse  # noqa: E402

from hoverfuse.pyref.reference import quaternion as quat  # noqa: E402
from hoverfuse.pyref.reference.bias_ekf import BiasEkf, BiasEkfSettings  # noqa: E402


def run_bias(gyr, acc, dt, settings, heading=None, heading_sigma=0.002):
    """The pyref bias filter over a sequence; heading: yaw per sample or NaN. Returns q, b_g, σ (N×3 each)."""
    f = BiasEkf(settings)
    f.init(acc[0], 0.0 if heading is None else float(heading[0]))
    n = len(gyr)
    q, bg, sig = np.empty((n, 4)), np.empty((n, 3)), np.empty((n, 3))
    for k in range(n):
        f.predict(gyr[k], dt)
        f.update_accel(acc[k])
        if heading is not None and np.isfinite(heading[k]):
            f.update_heading(float(heading[k]), heading_sigma)
        q[k], bg[k], sig[k] = f.q, f.bg, f.sigma()
    return q, bg, sig


def run_bias_c(gyr, acc, dt, settings, precision="float"):
    from hoverfuse.firmware_c.bias_binding import CBias, CBiasLibrary
    f = CBias(settings, library=CBiasLibrary(precision))
    f.init(acc[0], 0.0)
    q, status, _ = f.run_batch(gyr, acc, np.full(len(gyr), dt))
    return q.astype(np.float64)


def broad(folder: Path, backend: str = "c"):
    from hoverfuse.firmware_c.binding import CLibrary

    lib, rows = CLibrary("float"), []
    paper = (("paper defaults", {}), ("paper tuned", {"gyro_noise_density": 3e-3, "accel_sigma": 1.0}))
    for name, gyr, acc, dt, ref, mask in broad_trials(folder):
        res = {}
        for label, s in (("bias model (b_g)", BiasEkfSettings()),
                         ("bias model (b_g, b_a)", BiasEkfSettings(accel_bias=True))):
            q = run_bias_c(gyr, acc, dt, s) if backend == "c" else run_bias(gyr, acc, dt, s)[0]
            res[label] = inclination_rmse(q, ref, mask)
        res.update(paper_filter_rmse(lib, paper, gyr, acc, dt, ref, mask))
        peers = peer_rmse(gyr, acc, dt, ref, mask)
        res["vqf 6D"], res["imufusion"] = peers["vqf 6D"], peers["imufusion 6D"]
        rows.append((name, len(gyr), res))
    return rows


def throughput():
    import vqf
    from hoverfuse.firmware_c.bias_binding import CBias, CBiasLibrary
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from c_filter import best_of, hover as hover_inputs
    gyro, acc, heading = hover_inputs()
    n = len(gyro)
    dt = np.full(n, 0.005)
    sparse = np.full(n, np.nan)
    sparse[::10] = heading[::10]
    lib = CBiasLibrary("float")
    rows = []
    for name, s in (("b_g", BiasEkfSettings()), ("b_g, b_a", BiasEkfSettings(accel_bias=True))):
        args = [np.ascontiguousarray(a, dtype=np.float32) for a in (gyro, acc, dt, sparse)]

        def ours():
            f = CBias(s, library=lib)
            f.init(acc[0], 0.0)
            f.run_batch(*args)
        rows.append((f"hoverfuse bias model ({name}), hf_bias_run_batch float, heading 1/10", best_of(ours) / n))
    g64, a64 = np.ascontiguousarray(gyro, dtype=np.float64), np.ascontiguousarray(acc, dtype=np.float64)
    rows.append(("vqf VQF.updateBatch (6D)", best_of(lambda: vqf.VQF(0.005).updateBatch(g64, a64)) / n))
    return n, rows


def world_error(q_true, q_est):
    """δ with q_true = exp(δ) ⊗ q_est, to first order 2·vec(q_true ⊗ q_est*) (sign fixed by the scalar)."""
    d = quat.multiply(q_true, quat.conjugate(q_est))
    return 2.0 * d[:, 1:] * np.sign(d[:, :1])


def run_bias_c_full(gyr, acc, dt, settings, heading=None, heading_sigma=0.002):
    """The C float filter over a sequence; returns q, b_g and σ of δθ (N×3 each)."""
    from hoverfuse.firmware_c.bias_binding import CBias, CBiasLibrary, state_vector
    f = CBias(settings, library=CBiasLibrary("float"), heading_sigma=heading_sigma)
    f.init(acc[0], 0.0 if heading is None else float(heading[0]))
    _, _, states = f.run_batch(gyr, acc, np.full(len(gyr), dt), heading, with_state=True)
    q, bg, _, _, P = state_vector(states, f.n)
    return q, bg, np.sqrt(np.einsum("kii->ki", P[:, 0:3, 0:3]))


def hover(scenario: str, accel_bias: bool, with_heading: bool, seed: int = 0, duration: float = 106.0,
          backend: str = "c"):
    from hoverfuse.pyref.sim.simulator import ImuNoise, imu_timestamps, synthesize_imu
    from hoverfuse.pyref.sim.trajectory import make_trajectory
    rng = np.random.default_rng(seed)
    t_ns = imu_timestamps(duration, 200.0)
    noise = ImuNoise()
    sim = synthesize_imu(make_trajectory(scenario, duration, rng), t_ns, rng, noise)
    yaw_true = np.unwrap(quat.to_euler(sim.q)[2])
    heading = None
    if with_heading:
        heading = np.full(len(t_ns), np.nan)
        heading[::10] = quat.wrap_angle(yaw_true[::10] + rng.normal(0, 1e-3, len(heading[::10])))
    s = BiasEkfSettings(accel_bias=accel_bias, gyro_noise_density=noise.gyroscope_noise_density,
                        gyro_random_walk=noise.gyroscope_random_walk,
                        accel_random_walk=noise.accelerometer_random_walk)
    q, bg, sig = (run_bias_c_full if backend == "c" else run_bias)(sim.gyro, sim.accel, 0.005, s, heading)
    if heading is None:  # IMU only: align the yaw offset as evaluate does (none, the init used yaw 0)
        q = quat.multiply(quat.from_euler(0.0, 0.0, yaw_true[0]), q)
    e = np.array(quat.to_euler(q)) - np.array(quat.to_euler(sim.q))
    e = quat.wrap_angle(e)
    after10, after30 = slice(2000, None), slice(6000, None)
    inside = (np.abs(world_error(sim.q, q)[after10]) <= 3 * sig[after10]).mean(axis=0)
    return {"roll RMSE": float(np.sqrt(np.mean(e[0] ** 2))), "pitch RMSE": float(np.sqrt(np.mean(e[1] ** 2))),
            "yaw max": float(np.abs(e[2]).max()),
            "bz err after 30 s (max)": float(np.abs(bg[after30, 2] - sim.gyro_bias[after30, 2]).max()),
            "bz estimate (max abs)": float(np.abs(bg[:, 2]).max()),  # IMU only: its wander from the prior 0
            "3σ x": inside[0], "3σ y": inside[1], "3σ z": inside[2]}


def pipeline_table(work: Path, scenarios, duration: float = 106.0, seed: int = 0, visual_mode: str = "improved"):
    """`hoverfuse run` (C float) of each model on rendered scenarios, evaluated."""
    from hoverfuse.pyref.app.fusion import RunConfig, run
    from hoverfuse.pyref.evaluation.evaluate import evaluate_run
    from hoverfuse.pyref.sim.simulator import simulate
    rows = []
    for scenario in scenarios:
        seq = work / f"{scenario}-{duration:g}s-seed{seed}"
        if not (seq / "truth" / "imu_biases.csv").exists():
            simulate(seq, duration=duration, seed=seed, scenario=scenario, overwrite=True)
        for model in ("bias", "bias-accel", "paper"):
            out = run_dir_of(work, scenario, model, visual_mode)
            run(seq, out, RunConfig(model=model, visual_mode=visual_mode, progress=False))
            r = evaluate_run(out, seq, out / "eval", plots=False)
            c = r["consistency"]
            bz = (c["fused"].get("bias") or {}).get("gyro_bias")
            rows.append((scenario, model, {
                "visual yaw max": r["visual"]["errors"]["yaw"]["max_abs"], "fused yaw max": r["fused"]["errors"]["yaw"]["max_abs"],
                "IMU-only yaw max": r["imu_only"]["errors"]["yaw"]["max_abs"], "fused roll RMSE": r["fused"]["errors"]["roll"]["rmse"],
                "fused pitch RMSE": r["fused"]["errors"]["pitch"]["rmse"],
                "fused bz max err (>10 s)": float("nan") if bz is None else bz["max_abs"][2],
                "fused 3σ x/y/z": c["fused"]["attitude"]["inside_3sigma"],
                "IMU-only 3σ x/y": c["imu_only"]["attitude"]["inside_3sigma"][0:2]}))
    return rows


def _rms(v) -> float:
    return float(np.sqrt(np.mean(np.square(v))))


def tilt_bound(seq: Path, g: float = 9.81) -> dict:
    """(a) of --diagnose: the tilt left by the true accelerometer bias, never learnt and at best."""
    import yaml
    from hoverfuse.pyref.sim import truth
    b = truth.read_biases(seq)
    t = (b.t_ns - b.t_ns[0]) * 1e-9
    segments = [(d["t_start"], d["t_end"]) for d in yaml.safe_load((seq / "simulation.yaml").read_text())["yaw_segments"]]
    turning = np.zeros(len(t), dtype=bool)
    for t0, t1 in segments:
        turning |= (t >= t0) & (t <= t1)
    learnt = np.maximum.accumulate(np.where(turning, np.arange(len(t)), -1))  # last turning sample, −1 before
    ref = np.where(learnt[:, None] >= 0, b.accel[np.maximum(learnt, 0)], 0.0)  # what an oracle knows of b_a
    left = (b.accel - ref) / g
    return {"b_a x range": (float(b.accel[:, 0].min()), float(b.accel[:, 0].max())),
            "never learnt pitch/roll": (_rms(b.accel[:, 0] / g), _rms(b.accel[:, 1] / g)),
            "oracle bound pitch/roll": (_rms(left[:, 0]), _rms(left[:, 1])), "first turn s": segments[0][0]}


def visual_structure(run_dir: Path, seq: Path) -> dict:
    """(b) of --diagnose: the visual yaw's error (visual_yaw.csv against the ground truth, aligned at its
    first frame as evaluate does) — white and smoothable, or correlated over the keyframes?"""
    from hoverfuse.pyref.evaluation import metrics as m
    from hoverfuse.pyref.evaluation.evaluate import _load_groundtruth
    v = np.loadtxt(run_dir / "visual_yaw.csv", delimiter=",", skiprows=1, ndmin=2)
    t_ns = np.loadtxt(run_dir / "visual_yaw.csv", delimiter=",", skiprows=1, usecols=0, dtype=np.int64, ndmin=1)
    ok = v[:, 2] > 0
    t_gt, q_gt, _ = _load_groundtruth(seq)
    q_ref, inside = m.interpolate_groundtruth(t_gt, q_gt, t_ns[ok])
    e = np.angle(np.exp(1j * (v[ok, 1][inside] - np.unwrap(m.euler_from_quat(q_ref)[:, 2]))))
    e = e - e[0]
    c = e - e.mean()
    out = {"max": float(np.abs(e).max()), "autocorr 1 frame": float(np.corrcoef(c[:-1], c[1:])[0, 1]),
           "autocorr 1 s": float(np.corrcoef(c[:-20], c[20:])[0, 1]),
           "white part": float(np.diff(e).std() / np.sqrt(2)),
           "steps autocorr 1 frame": float(np.corrcoef(np.diff(e)[:-1], np.diff(e)[1:])[0, 1])}
    for w, name in ((20, "MA 1 s max / max"), (100, "MA 5 s max / max")):
        ma = np.convolve(e, np.ones(w) / w, mode="same")[w:-w]
        out[name] = float(np.abs(ma).max() / out["max"]) if ma.size else float("nan")  # too few valid frames
    return out


def run_dir_of(work: Path, scenario: str, model: str, visual_mode: str) -> Path:
    return work / (f"run-{scenario}-{model}" if visual_mode == "improved" else f"run-{scenario}-{model}-{visual_mode}")


def diagnose(work: Path, scenarios, duration: float = 106.0, seed: int = 0, visual_mode: str = "improved") -> None:
    print("\n## What limits the hover targets (--diagnose; rad)\n")
    print("| scenario | true b_a,x range [m/s²] | b_a never learnt: pitch / roll RMSE | oracle bound: pitch / roll RMSE |")
    print("|---|---|---:|---:|")
    for scenario in scenarios:
        r = tilt_bound(work / f"{scenario}-{duration:g}s-seed{seed}")
        print(f"| {scenario} | {r['b_a x range'][0]:.3f} .. {r['b_a x range'][1]:.3f} | "
              f"{r['never learnt pitch/roll'][0]:.4f} / {r['never learnt pitch/roll'][1]:.4f} | "
              f"{r['oracle bound pitch/roll'][0]:.4f} / {r['oracle bound pitch/roll'][1]:.4f} |")
    print(f"\n{visual_mode} visual mode:\n")
    print("| scenario | visual yaw max | autocorr 1 frame | autocorr 1 s | white part | steps' autocorr 1 frame "
          "| MA 1 s max / max | MA 5 s max / max |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    for scenario in scenarios:
        run_dir = run_dir_of(work, scenario, "bias-accel", visual_mode)
        if (run_dir / "visual_yaw.csv").exists():
            r = visual_structure(run_dir, work / f"{scenario}-{duration:g}s-seed{seed}")
            print(f"| {scenario} | " + " | ".join(f"{r[k]:.5f}" if k in ("max", "white part") else f"{r[k]:.2f}"
                                              for k in r) + " |")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--broad", type=Path, default=Path("/work/shared/data/broad/hdf5"))
    ap.add_argument("--skip-broad", action="store_true")
    ap.add_argument("--skip-hover", action="store_true")
    ap.add_argument("--skip-throughput", action="store_true")
    ap.add_argument("--backend", choices=("c", "python"), default="c")
    ap.add_argument("--pipeline", nargs="*", metavar="SCENARIO", default=None,
                    help="also `hoverfuse run` rendered scenarios (default hover) with each model")
    ap.add_argument("--visual-mode", choices=("improved", "paper"), default="improved",
                    help="--pipeline's visual mode")
    ap.add_argument("--diagnose", action="store_true",
                    help="after --pipeline (or on its --work from an earlier run): what limits the hover targets")
    ap.add_argument("--work", type=Path, default=Path("/tmp/hoverfuse-bias-bench"))
    args = ap.parse_args(argv)
    if not args.skip_broad and args.broad.is_dir():
        rows = broad(args.broad, args.backend)
        names = list(rows[0][2])
        print("\n## BROAD, IMU only, default settings: inclination RMSE [deg] over the movement samples\n")
        print("| trial | samples | " + " | ".join(names) + " |")
        print("|---|---:|" + "---:|" * len(names))
        for trial, n, res in rows:
            print(f"| {trial} | {n} | " + " | ".join(f"{res[k]:.3f}" for k in names) + " |")
        print("| mean | | " + " | ".join(f"{np.mean([r[2][k] for r in rows]):.3f}" for k in names) + " |")
        worst = max(r[2]["bias model (b_g)"] / r[2]["vqf 6D"] for r in rows)
        print(f"\nworst trial, bias model (b_g) / vqf 6D: {worst:.2f} (target <= 1.2)")
    if not args.skip_throughput:
        n, rows = throughput()
        print(f"\n## Host throughput, {n} samples (best of 5 runs)\n")
        print(f"| {'filter':70} | {'us/sample':>9} |")
        print(f"|{'-' * 72}|{'-' * 11}|")
        for name, t in rows:
            print(f"| {name:70} | {t * 1e6:9.3f} |")
    if not args.skip_hover:
        print("\n## Simulated 106 s scenarios (seed 0), heading = true yaw + 1 mrad at 20 Hz; angles in rad\n")
        header = None
        for scenario in ("hover", "fast-yaw", "spin"):
            for accel_bias in (False, True):
                for with_heading in (True, False):
                    r = hover(scenario, accel_bias, with_heading, backend=args.backend)
                    if header is None:
                        header = list(r)
                        print("| scenario | model | heading | " + " | ".join(header) + " |")
                        print("|---|---|---|" + "---:|" * len(header))
                    model = "b_g, b_a" if accel_bias else "b_g"
                    print(f"| {scenario} | {model} | {'yes' if with_heading else 'no'} | "
                          + " | ".join(f"{r[k]:.4f}" if 'σ' not in k else f"{r[k]:.3f}" for k in header) + " |",
                          flush=True)
    if args.pipeline is not None:
        rows = pipeline_table(args.work, args.pipeline or ["hover"], visual_mode=args.visual_mode)
        print(f"\n## hoverfuse run, {args.visual_mode} visual mode, 106 s, seed 0 (C float); angles in rad\n")
        names = list(rows[0][2])
        print("| scenario | model | " + " | ".join(names) + " |")
        print("|---|---|" + "---:|" * len(names))
        for scenario, model, r in rows:
            cells = [("/".join(f"{v:.3f}" for v in r[k]) if isinstance(r[k], list) else f"{r[k]:.4f}") for k in names]
            print(f"| {scenario} | {model} | " + " | ".join(cells) + " |", flush=True)
    if args.diagnose:
        diagnose(args.work, args.pipeline or ["hover"], visual_mode=args.visual_mode)
    return 0


if __name__ == "__main__":
    from figures import run_and_record  # records the output in docs/figures.md; --no-record: print only
    sys.exit(run_and_record(main, __file__))
