"""Benchmarks of the C filter, printed as tables.

    python bench/c_filter.py [--broad /work/shared/data/broad/hdf5] [--skip-arm] [--skip-host]

1. Instructions per call on x86-64 (valgrind --tool=callgrind, inclusive counts of the phase_* functions
   of firmware_c/m4f/bench_main.c) and on the emulated Cortex-M4F (QEMU mps2-an386 with the plugin
   firmware_c/m4f/qemu_insn_count.c, which counts every executed guest instruction; Debian's QEMU supports
   plugins but ships none). The M4F measurements come from hoverfuse.firmware_c.measure, which
   tests/m4f/test_ekf_m4f.py also uses to assert the budgets. Counts are per call, loop and call overhead of the benchmark included;
   both are deterministic.
2. Cortex-M4F text size of the filter (hf_ekf.o + hf_trig.o + hf_kernels.o, -Os) and its worst stack (the deepest
   call chain from the .ci call graphs of -fcallgraph-info=su, frames from -fstack-usage).
3. Host throughput, microseconds per sample, on a 21,388-sample simulated hover (106.94 s at 200 Hz):
   our batch entry point (float and double, IMU-only and with a heading every 10th sample) next to
   vqf's VQF.updateBatch (6D) and imufusion's Ahrs.update_no_magnetometer + get_quaternion (a Python
   loop: it has no batch call, so its figure is mostly Python call overhead), all in this run on the
   same samples.
4. Accuracy on BROAD (real IMU, optical ground truth), IMU-only: inclination RMSE in degrees over the
   movement samples (BROAD's metric: q_err = q_est ⊗ q_ref⁻¹, 2·acos(√(w² + z²))).
"""
from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from hoverfuse.firmware_c import manifest, measure

REPO = Path(__file__).resolve().parent.parent
FIRMWARE = REPO / "firmware_c"
PHASES = measure.BENCH_PHASES
PHASE_TEXT = {
    "loop": "loop overhead (no filter call)", "predict": "hf_ekf_predict", "accel": "hf_ekf_update_accel",
    "heading": "hf_ekf_update_heading", "full": "full 200 Hz step (predict + accel, heading 1/10)",
    "batch": "full step via hf_ekf_run_batch", "batch_gated": "full step via hf_ekf_run_batch, all gates on",
}
K = measure.BENCH_K  # calls per phase (BENCH_K in bench_main.c)
TARGETS = {"full_step_m4": 900, "text": 6 * 1024, "stack": 256, "speedup_vs_vqf": 2.0}


ARM_UNITS = ("hf_ekf", "hf_trig", "hf_kernels")  # the library's objects in build/arm


def run(cmd, **kw):
    return subprocess.run(cmd, capture_output=True, text=True, check=True, **kw)


# ----------------------------------------------------------------------------- instruction counts

def callgrind_counts(work: Path) -> dict[str, float]:
    exe = work / "bench_host"
    run(["gcc", "-std=c99", "-O2", "-ffp-contract=off", "-g", *manifest.include_flags("ekf"),
         str(FIRMWARE / "m4f" / "bench_main.c"), *map(str, manifest.sources("ekf")), "-lm",
         "-o", str(exe)])
    out = work / "callgrind.out"
    run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", str(exe)])
    text = run(["callgrind_annotate", "--inclusive=yes", str(out)]).stdout
    counts = {}
    for line in text.splitlines():
        m = re.match(r"\s*([\d,]+)\s.*\bphase_(\w+)\b", line)
        if m and m.group(2) in PHASES:
            counts[m.group(2)] = int(m.group(1).replace(",", "")) / K
    return counts


def qemu_counts(build: Path) -> dict[str, float]:
    return measure.per_call(measure.qemu_marks(build / "hf_bench.elf"))


def arm_size_and_stack(build: Path):
    text = measure.arm_text_bytes([build / f"{u}.o" for u in ARM_UNITS])
    return text, measure.stack_chains([build / f"{u}.ci" for u in ARM_UNITS])


# ----------------------------------------------------------------------------------- throughput

def hover(n=21388, seed=3):
    from hoverfuse.pyref.sim.simulator import imu_timestamps, synthesize_imu
    from hoverfuse.pyref.sim.trajectory import make_trajectory
    rng = np.random.default_rng(seed)
    t_ns = imu_timestamps(n / 200.0, 200.0)
    sim = synthesize_imu(make_trajectory("hover", n / 200.0, rng), t_ns, rng)
    q = sim.q
    yaw = np.arctan2(2 * (q[:, 0] * q[:, 3] + q[:, 1] * q[:, 2]), q[:, 0] ** 2 + q[:, 1] ** 2 - q[:, 2] ** 2 - q[:, 3] ** 2)
    return sim.gyro, sim.accel, np.unwrap(yaw) + rng.normal(0, 0.01, n)


def best_of(fn, repeat=5):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def throughput():
    import imufusion
    import vqf
    from hoverfuse.firmware_c.binding import CEkf, CLibrary
    gyro, acc, heading = hover()
    n = len(gyro)
    dt = np.full(n, 0.005)
    sparse = np.full(n, np.nan)
    sparse[::10] = heading[::10]
    rows = []
    for precision in ("float", "double"):
        lib = CLibrary(precision)
        args = [np.ascontiguousarray(a, dtype=lib.dtype) for a in (gyro, acc, dt, sparse)]

        def ours(yaw):
            f = CEkf(library=lib)
            f.init(acc[0], 0.0)
            f.run_batch(args[0], args[1], args[2], yaw)
        rows.append((f"hoverfuse C {precision}, hf_ekf_run_batch, IMU only", best_of(lambda: ours(None)) / n))
        rows.append((f"hoverfuse C {precision}, hf_ekf_run_batch, heading 1/10", best_of(lambda: ours(args[3])) / n))
    g64, a64 = np.ascontiguousarray(gyro, dtype=np.float64), np.ascontiguousarray(acc, dtype=np.float64)
    rows.append(("vqf VQF.updateBatch (6D)", best_of(lambda: vqf.VQF(0.005).updateBatch(g64, a64)) / n))
    g_deg, a_g = np.degrees(g64), a64 / 9.81

    def fusion():
        ahrs = imufusion.Ahrs()
        ahrs.set_sample_period(0.005)
        for k in range(n):
            ahrs.update_no_magnetometer(g_deg[k], a_g[k])
            ahrs.get_quaternion()
    rows.append(("imufusion Ahrs.update_no_magnetometer (Python loop)", best_of(fusion, 3) / n))
    return n, rows


# -------------------------------------------------------------------------------------- accuracy

def inclination_rmse(q_est, q_ref, mask):
    """BROAD's inclination error: q_err = q_est ⊗ q_ref⁻¹, 2·acos(√(w² + z²)), RMSE in degrees."""
    e = q_est / np.linalg.norm(q_est, axis=1, keepdims=True)
    r = q_ref / np.linalg.norm(q_ref, axis=1, keepdims=True)
    w0, x0, y0, z0 = e.T
    w1, x1, y1, z1 = (r * np.array([1, -1, -1, -1])).T
    w = w0 * w1 - x0 * x1 - y0 * y1 - z0 * z1
    z = w0 * z1 + x0 * y1 - y0 * x1 + z0 * w1
    err = np.degrees(2 * np.arccos(np.clip(np.sqrt(w * w + z * z), 0, 1)))
    ok = mask & np.all(np.isfinite(q_ref), axis=1)
    return float(np.sqrt(np.mean(err[ok] ** 2)))


PAPER_SETTINGS = (("hoverfuse defaults", {}),
                  ("hoverfuse tuned", {"gyro_noise_density": 3e-3, "accel_sigma": 1.0}),
                  ("hoverfuse tuned + norm gate 0.1",
                   {"gyro_noise_density": 3e-3, "accel_sigma": 1.0, "accel_norm_gate": 0.1}))


def broad_trials(folder: Path):
    """(name, gyro, accel, dt, reference quaternion, movement mask) of each BROAD trial in the folder."""
    import h5py

    for path in sorted(folder.glob("*.hdf5")):
        with h5py.File(path) as f:
            gyr, acc = np.array(f["imu_gyr"], dtype=np.float64), np.array(f["imu_acc"], dtype=np.float64)
            ref, mask = np.array(f["opt_quat"]), np.array(f["movement"], dtype=bool)
            dt = 1.0 / float(f.attrs["sampling_rate"])
        yield path.stem, gyr, acc, dt, ref, mask


def paper_filter_rmse(lib, settings, gyr, acc, dt, ref, mask) -> dict[str, float]:
    """Inclination RMSE of the 4-state C filter (float) with each (label, settings overrides)."""
    from hoverfuse.firmware_c.binding import CEkf

    res = {}
    for name, extra in settings:
        ekf = CEkf(library=lib, **extra)
        ekf.init(acc[0], 0.0)
        q, _ = ekf.run_batch(gyr, acc, np.full(len(gyr), dt))
        res[name] = inclination_rmse(q.astype(np.float64), ref, mask)
    return res


def peer_rmse(gyr, acc, dt, ref, mask) -> dict[str, float]:
    """Inclination RMSE of vqf 6D and imufusion (default settings, gain 0.5, NWU: z up, as its examples)."""
    import imufusion
    import vqf

    res = {"vqf 6D": inclination_rmse(vqf.VQF(dt).updateBatch(gyr, acc)["quat6D"], ref, mask)}
    ahrs = imufusion.Ahrs()
    ahrs.set_sample_period(dt)
    qf = np.empty((len(gyr), 4))
    g_deg, a_g = np.degrees(gyr), acc / 9.81
    for k in range(len(gyr)):
        ahrs.update_no_magnetometer(g_deg[k], a_g[k])
        qf[k] = ahrs.get_quaternion()
    res["imufusion 6D"] = inclination_rmse(qf, ref, mask)
    return res


def broad(folder: Path):
    # defaults (tuned for an ADIS16448-class gyro), and noise settings chosen on these four trials
    # (BROAD's gyro bias is uncompensated; this filter has no bias state and absorbs it as rate noise)
    from hoverfuse.firmware_c.binding import CLibrary

    lib = CLibrary("float")
    return [(name, len(gyr), {**paper_filter_rmse(lib, PAPER_SETTINGS, gyr, acc, dt, ref, mask),
                              **peer_rmse(gyr, acc, dt, ref, mask)})
            for name, gyr, acc, dt, ref, mask in broad_trials(folder)]


# ------------------------------------------------------------------------------------------ main

def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--broad", type=Path, default=Path("/work/shared/data/broad/hdf5"))
    ap.add_argument("--skip-arm", action="store_true")
    ap.add_argument("--skip-host", action="store_true")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        x86 = callgrind_counts(work) if shutil.which("valgrind") and not args.skip_host else {}
        m4, text, worst = {}, None, {}
        if not args.skip_arm and shutil.which("arm-none-eabi-gcc") and shutil.which("qemu-system-arm"):
            build = work / "arm"
            run(["make", "-C", str(FIRMWARE), f"ARM_BUILD={build}", "arm", "arm-bench"])
            m4 = qemu_counts(build)
            text, worst = arm_size_and_stack(build)

    print("\n## Instructions per call (deterministic counts, benchmark loop included)\n")
    print(f"| {'call':50} | {'x86-64 (callgrind)':>18} | {'Cortex-M4F (QEMU)':>17} |")
    print(f"|{'-' * 52}|{'-' * 20}|{'-' * 19}|")
    for p in PHASES:
        print(f"| {PHASE_TEXT[p]:50} | {x86.get(p, float('nan')):18.1f} | {m4.get(p, float('nan')):17.1f} |")
    if text is not None:
        print("\n## Cortex-M4F footprint (-Os, hf_ekf.o + hf_trig.o + hf_kernels.o)\n")
        print(f"text: {text} B (target <= {TARGETS['text']} B)")
        order = sorted(worst.items(), key=lambda kv: -kv[1][0])
        for fn, (depth, path) in order[:6]:
            print(f"stack {depth:4d} B  {' -> '.join(p.split(':')[-1] for p in path)}")
        if "batch_gated" in m4:
            print(f"\nfull step with gating: {m4['batch_gated']:.0f} M4F instructions (target <= {TARGETS['full_step_m4']});"
                  f" worst stack {order[0][1][0]} B (target <= {TARGETS['stack']})")

    if not args.skip_host:
        n, rows = throughput()
        print(f"\n## Host throughput, {n} samples (best of 5 runs)\n")
        print(f"| {'filter':55} | {'us/sample':>9} |")
        print(f"|{'-' * 57}|{'-' * 11}|")
        for name, t in rows:
            print(f"| {name:55} | {t * 1e6:9.3f} |")
        ours = dict(rows)["hoverfuse C float, hf_ekf_run_batch, IMU only"]
        print(f"\nspeed-up of hoverfuse float (IMU only) over vqf updateBatch: "
              f"{dict(rows)['vqf VQF.updateBatch (6D)'] / ours:.2f}x (target >= {TARGETS['speedup_vs_vqf']}x)")
    if args.broad.is_dir():
        rows = broad(args.broad)
        names = list(rows[0][2])
        print("\n## BROAD, IMU only: inclination RMSE [deg] over the movement samples\n")
        print("| trial | samples | " + " | ".join(names) + " |")
        print("|---|---:|" + "---:|" * len(names))
        for trial, n, res in rows:
            print(f"| {trial} | {n} | " + " | ".join(f"{res[k]:.2f}" for k in names) + " |")
        print("| mean | | " + " | ".join(f"{np.mean([r[2][k] for r in rows]):.2f}" for k in names) + " |")
    return 0


if __name__ == "__main__":
    from figures import run_and_record  # records the output in docs/figures.md; --no-record: print only
    sys.exit(run_and_record(main, __file__))
