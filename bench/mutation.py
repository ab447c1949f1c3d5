"""The mutation check: does a wrong C fail the tests? Applies each mutant of a fixed list in place.

The bindings compile from the package folder (firmware_c/manifest.py names the sources relative to it), so
a mutant is written into the worktree's own file, its tests run (``python -m pytest -q -x -p
no:cacheprovider <tests>`` with a timeout; the content-keyed build cache builds the mutated library), and
the file is ALWAYS put back byte for byte (try/finally; every firmware_c file's hash is checked at the end).
The check refuses to start when ``git status --porcelain firmware_c`` is not empty.

A mutant is killed when its tests fail, survives when they pass, times out otherwise. The exit status is 1
when a mutant survives (or times out, or its tests cannot run) without an ``equivalent`` reason;
``--no-fail`` exits 0 all the same, so that a run with survivors still records its figures (the survivors
are printed as NOT EXPLAINED).

    python bench/mutation.py                     # the whole list; records its section in docs/figures.md
    python bench/mutation.py --only NAME [NAME]  # some mutants (add --no-record to leave figures.md)
"""
from __future__ import annotations

import argparse
import hashlib
import os
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
FIRMWARE = REPO / "firmware_c"
TIMEOUT_S = 600.0

# ------------------------------------------------------------------------------ the fixed list
# A mutant is one small wrong C: a constant changed by 10 %, an operator flipped (+/-, * and /) or a
# comparison inverted (< to >=). Each names its file (under firmware_c/), an exact snippet that occurs once
# in it, the snippet's replacement, the tests that must fail on it (pytest paths or node ids), and why
# those tests see it. A mutant no test can see, because the C it makes computes the same results, is marked
# ``equivalent="why"``; the check fails on a survivor without that mark.

@dataclass(frozen=True)
class Mutant:
    """One wrong C: in ``file``, ``old`` (found exactly once) becomes ``new``; ``tests`` must fail."""
    name: str
    file: str
    old: str
    new: str
    tests: tuple[str, ...]
    reason: str
    equivalent: str = ""


EKF = "ekf/hf_ekf.c"
BIAS = "bias/hf_bias.c"
PHASE, ROBUST = "visual/hf_phasecorr.c", "visual/hf_robust.c"
KEY, VIS = "visual/hf_keyframe.c", "visual/hf_visual.c"
EKF_GEN = "ekf/generated/{}/hf_kernels.c"
BIAS_GEN = "bias/generated/{}/hf_bias_kernels.c"

T_EKF = ("tests/c/ekf/test_ekf_cross_check.py",)
T_EKF_VAL = ("tests/c/ekf/test_ekf_validation.py",)
T_EKF_GATE = ("tests/c/ekf/test_ekf_gating_cross_check.py",)
T_EKF_HEALTH = ("tests/c/ekf/test_ekf_health_margin.py",)
T_BIAS = ("tests/c/bias/test_bias_cross_check.py",)
T_BIAS_FLAGS = ("tests/c/bias/test_bias_getters.py",) + T_BIAS  # the rest flag, the dynamic flag, the counters
T_EKF_DENSITY = ("tests/c/ekf/test_ekf_real_imu.py",)  # the cross-check sets gyro_sigma: no density there
T_PHASE = ("tests/c/visual/test_phasecorr_c.py", "tests/c/visual/test_visual_c.py")
T_ROBUST = ("tests/c/visual/test_robust_c.py",)
T_KEY = ("tests/c/visual/test_keyframe_c.py",)
T_VIS = ("tests/c/visual/test_visual_c.py",)
T_EKF_PREC = {"float": ("tests/c/ekf/test_ekf_cross_check.py::test_float_build_matches_reference_over_the_whole_run",),
              "double": ("tests/c/ekf/test_ekf_cross_check.py::test_double_build_matches_reference_at_every_step",)}

_HAND = [
    # --- the paper filter
    Mutant("ekf-gyro-var-dt", EKF, "ekf->settings.gyro_noise_density * ekf->settings.gyro_noise_density / dt;",
           "ekf->settings.gyro_noise_density * ekf->settings.gyro_noise_density * dt;", T_EKF_DENSITY,
           "the process noise from the density scales with 1/dt; the real-IMU run compares P with pyref's"),
    Mutant("ekf-init-yaw-half", EKF, "hf_trig_sincos(HF_R(0.5) * yaw, &half[5], &half[4]);",
           "hf_trig_sincos(HF_R(0.55) * yaw, &half[5], &half[4]);", T_EKF,
           "the initial quaternion's half yaw angle: the state differs from pyref's from the first step"),
    Mutant("ekf-init-tilt-var", EKF,
           "tilt_var = ekf->settings.initial_tilt_sigma * ekf->settings.initial_tilt_sigma;",
           "tilt_var = ekf->settings.initial_tilt_sigma + ekf->settings.initial_tilt_sigma;", T_EKF,
           "the initial tilt variance enters P, which the cross-check compares"),
    Mutant("ekf-dt-max", EKF, "dt <= ekf->settings.dt_max)) {", "dt > ekf->settings.dt_max)) {", T_EKF_VAL,
           "every ordinary step (dt < dt_max) is refused; the validation tests expect HF_OK"),
    Mutant("ekf-norm-gate", EKF, "deviation = hf_fabs(norm / s->gravity - HF_R(1.0));",
           "deviation = hf_fabs(norm * s->gravity - HF_R(1.0));", T_EKF_GATE + T_EKF_VAL,
           "the accelerometer norm gate rejects every sample; the gating cross-check counts the rejections"),
    Mutant("ekf-health-pivot", EKF, "const hf_real d2 = S[5] - l2 * S[2] - r12 * r12 / d1;",
           "const hf_real d2 = S[5] - l2 * S[2] + r12 * r12 / d1;", T_EKF_HEALTH,
           "the health check's last Cholesky pivot: a near-singular P passes as healthy"),
    # --- the bias filter
    Mutant("bias-gyro-walk-two", BIAS,
           "c->noise[1] = c->noise[0] / (HF_R(2.0) * s->gyro_bias_sigma * s->gyro_bias_sigma);",
           "c->noise[1] = c->noise[0] / (HF_R(2.2) * s->gyro_bias_sigma * s->gyro_bias_sigma);", T_BIAS,
           "the gyro bias's Gauss-Markov rate: the bias covariance differs from pyref's"),
    Mutant("bias-dynamic-weight", BIAS, "c->dynamic_weight = HF_R(1.0) / (s->dynamic_sigma * s->dynamic_sigma);",
           "c->dynamic_weight = HF_R(1.1) / (s->dynamic_sigma * s->dynamic_sigma);", T_BIAS,
           "the weight of the dynamic-acceleration term in the accelerometer variance"),
    Mutant("bias-rest-lowpass", BIAS, "low_pass(r->accel_lp, a, dt / (s->rest_tau + dt));",
           "low_pass(r->accel_lp, a, dt / (s->rest_tau - dt));", T_BIAS_FLAGS,
           "the rest detector's accelerometer low-pass gain: rest starts at other steps than pyref's"),
    Mutant("bias-rest-time", BIAS, "    if (r->still_time >= s->rest_time) {", "    if (r->still_time < s->rest_time) {",
           T_BIAS_FLAGS, "rest is declared while still moving, and never after rest_time"),
    Mutant("bias-accel-tau", BIAS, "w->par[1] = dt / (s->accel_tau + dt);", "w->par[1] = dt * (s->accel_tau + dt);",
           T_BIAS, "the gravity low-pass gain of the accelerometer update"),
    Mutant("bias-rest-innovation", BIAS, "const hf_real nu = (gyro[i] - f->state.gyro_bias[i]) - from[3 + i];",
           "const hf_real nu = (gyro[i] - f->state.gyro_bias[i]) + from[3 + i];", T_BIAS,
           "the zero-rate update's innovation at rest"),
    Mutant("bias-dynamic-threshold", BIAS, "HF_BIAS_FLAG_ACCEL_REJECTED);\n    if (w->dynamic2 > f->constants.dynamic2_threshold) {",
           "HF_BIAS_FLAG_ACCEL_REJECTED);\n    if (w->dynamic2 <= f->constants.dynamic2_threshold) {", T_BIAS_FLAGS,
           "the dynamic-acceleration branch is taken on the wrong samples"),
    Mutant("bias-gyro-correct", BIAS, "w[0] = gyro[0] - f->state.gyro_bias[0];", "w[0] = gyro[0] + f->state.gyro_bias[0];",
           T_BIAS_FLAGS, "the rest detector sees the rate with its bias added instead of removed"),
    Mutant("bias-default-accel-sigma", BIAS, "HF_R(0.2),     /* accel_sigma", "HF_R(0.22),     /* accel_sigma",
           ("tests/c/bias/test_bias_cross_check.py::test_c_defaults_are_the_reference_defaults",),
           "the C default differs from pyref's"),
    # --- phase correlation
    Mutant("phase-subpixel-half", PHASE, "o = 0.5f * (lm - lp) / den;", "o = 0.55f * (lm - lp) / den;", T_PHASE,
           "a 10 % error in the sub-pixel offset of the log-parabola"),
    Mutant("phase-subpixel-den", PHASE, "const float den = lm - 2.0f * lc + lp;", "const float den = lm - 2.0f * lc - lp;",
           T_PHASE, "the log-parabola's curvature"),
    Mutant("phase-subpixel-sign", PHASE, "    if (!(den < 0.0f)) {", "    if (!(den >= 0.0f)) {", T_PHASE,
           "every true peak (negative curvature) loses its sub-pixel offset"),
    Mutant("phase-hann", PHASE, "h[k] = 0.5f - 0.5f * c;", "h[k] = 0.5f - 0.55f * c;", T_PHASE,
           "the Hann window's shape; the window is compared with pyref's"),
    Mutant("phase-weight", PHASE, "g[k] = hf_vmath_expf(-fk * fk / (4.0f * sigma * sigma));",
           "g[k] = hf_vmath_expf(-fk * fk / (4.4f * sigma * sigma));", T_PHASE,
           "the low-pass weight's width; the weight is compared with pyref's"),
    Mutant("phase-ratio", PHASE, "second = second_peak(surface, n, iy, ix);\n    out->ratio = second > 0.0f ? c / second",
           "second = second_peak(surface, n, iy, ix);\n    out->ratio = second > 0.0f ? c * second", T_PHASE,
           "the peak ratio of a correlation surface, a gate of the visual yaw"),
    Mutant("phase-ratio-spread", PHASE, "second = pair_max_value(rest);\n    out->ratio = second > 0.0f ? c / second",
           "second = pair_max_value(rest);\n    out->ratio = second > 0.0f ? c * second", T_PHASE,
           "the peak ratio of a spread surface (the visual front end's path)"),
    # --- robust fits
    Mutant("robust-dlt-sign", ROBUST, "r0[6] = -a * u[0];", "r0[6] = a * u[0];", T_ROBUST,
           "a DLT row: the minimal homography is wrong"),
    Mutant("robust-inlier-cmp", ROBUST, "inl[i] = (uint8_t)(e <= thr2);", "inl[i] = (uint8_t)(e > thr2);", T_ROBUST,
           "inliers and outliers swap"),
    Mutant("robust-reproj", ROBUST, "const float ex = ((a * M[0] + b * M[1] + M[2]) / w - u[2 * i]) * scale[0];",
           "const float ex = ((a * M[0] - b * M[1] + M[2]) / w - u[2 * i]) * scale[0];", T_ROBUST,
           "the reprojection error of a homography"),
    Mutant("robust-similarity-cross", ROBUST, "si += ax * by - ay * bx;", "si += ax * by + ay * bx;", T_ROBUST,
           "the similarity's rotation (the cross term)"),
    Mutant("robust-similarity-t", ROBUST, "t[0] = wx - (a[0] * zx - a[1] * zy);", "t[0] = wx - (a[0] * zx + a[1] * zy);",
           T_ROBUST, "the similarity's translation"),
    Mutant("robust-similarity-scale", ROBUST, "a[0] = q > 0.0f ? sr / q : 0.0f;", "a[0] = q > 0.0f ? sr * q : 0.0f;",
           T_ROBUST, "the similarity's scaled cosine"),
    Mutant("robust-householder", ROBUST, "d = 2.0f * d / vtv;", "d = 2.2f * d / vtv;", T_ROBUST,
           "the Householder reflection of the least-squares homography"),
    Mutant("robust-elimination", ROBUST, "A[r][j] -= f * A[c][j];", "A[r][j] += f * A[c][j];", T_ROBUST,
           "Gaussian elimination of the minimal homography"),
    # --- keyframes
    Mutant("key-focal", KEY, "t.f = 0.5f * (cam->fu + cam->fv);", "t.f = 0.55f * (cam->fu + cam->fv);", T_KEY,
           "the focal length that turns pixel thresholds into angles"),
    Mutant("key-wrap", KEY, "    return r - PI_F;\n}", "    return r + PI_F;\n}", T_KEY,
           "angles wrap to (pi, 3 pi] instead of (-pi, pi]"),
    Mutant("key-sigma", KEY, "k->sigma = sqrtf(key_var + var_fit + k->settings.sigma_model * k->settings.sigma_model);",
           "k->sigma = sqrtf(key_var - var_fit + k->settings.sigma_model * k->settings.sigma_model);", T_KEY,
           "the reported yaw sigma"),
    Mutant("key-var-fit", KEY, "const float var_fit = ps->fit.sigma_beta * ps->fit.sigma_beta;",
           "const float var_fit = ps->fit.sigma_beta / ps->fit.sigma_beta;", T_KEY,
           "the fit's variance in the reported sigma"),
    Mutant("key-second-pass", KEY, "if (ps.have_fit && ps.moved > k->settings.second_pass_px) {",
           "if (ps.have_fit && ps.moved <= k->settings.second_pass_px) {", T_KEY,
           "the second measuring pass runs on the wrong frames"),
    Mutant("key-in-view", KEY, "if (!(x >= 2.0f && x <= W - 3.0f", "if (!(x < 2.0f && x <= W - 3.0f", T_KEY,
           "every key window counts as out of view"),
    # --- the visual yaw
    Mutant("vis-texture-var", VIS, "var = (float)(sq * cnt - sum * sum) / ((float)cnt * (float)cnt);",
           "var = (float)(sq * cnt + sum * sum) / ((float)cnt * (float)cnt);", T_VIS,
           "the frame gate's variance: no frame is textureless"),
    Mutant("vis-texture-cmp", VIS, "return sqrtf(var) < min_std ? HF_VISUAL_TEXTURELESS : HF_VISUAL_OK;",
           "return sqrtf(var) >= min_std ? HF_VISUAL_TEXTURELESS : HF_VISUAL_OK;", T_VIS,
           "every textured frame is refused"),
    Mutant("vis-centre", VIS, "return (float)v->origin[i][axis] + 0.5f * (float)(v->patch - 1);",
           "return (float)v->origin[i][axis] + 0.55f * (float)(v->patch - 1);", T_VIS,
           "the patch centres the homography is fitted on"),
    Mutant("vis-hover-check", VIS, "const float ex = a[0] * x - a[1] * y + t[0] - cur[2 * i];",
           "const float ex = a[0] * x + a[1] * y + t[0] - cur[2 * i];", T_VIS,
           "the hover check's residual"),
    Mutant("vis-yaw-sum", VIS, "const float y = delta - v->yaw_lo, t = v->yaw + y;",
           "const float y = delta - v->yaw_lo, t = v->yaw - y;", T_VIS,
           "the chained yaw runs backwards"),
    Mutant("vis-peak-ratio", VIS, "if (v->peaks[i].peak >= s->min_peak && v->peaks[i].ratio >= s->min_peak_ratio) {",
           "if (v->peaks[i].peak >= s->min_peak && v->peaks[i].ratio < s->min_peak_ratio) {", T_VIS,
           "the peaks used for the homography are the rejected ones"),
]

# Generated math, one line per kernel (each line is unique in its file); the same lines in both precisions.
_EKF_LINES = [("init", "a4=(a2*a3);", "a4=(a2/a3);"), ("predict", "a01=(a01*a02);", "a01=(a01/a02);"),
              ("accel", "a08=(a04-a07);", "a08=(a04+a07);"), ("heading", "a02=(a02+a04);", "a02=(a02-a04);")]
_BIAS_LINES = [("predict", "a001=(a001*a002);", "a001=(a001/a002);"), ("row", "a001=(a027*a001);", "a001=(a027/a001);"),
               ("accel", "a005=(a008-a005);", "a005=(a008+a005);"), ("accel-ga", "a004=(a000-a003);", "a004=(a000+a003);")]
# hfk_bias_accel_g's acc[2] - x[12]: the gyro-bias-only model never estimates the accelerometer bias x[10..12],
# which stays 0 from hf_bias_init, so acc[2] + x[12] gives the same bits; only hf_bias_set_state with a
# non-zero accelerometer bias in that model could tell them apart.
_BIAS_EQUIVALENT = {"accel": "x[12], the accelerometer bias, is 0 in the gyro-bias-only model (hf_bias_init's, "
                             "carried unchanged): acc[2] - 0 == acc[2] + 0; only hf_bias_set_state could make it not"}


def _generated() -> list[Mutant]:
    out = []
    for prec in ("float", "double"):
        for kernel, old, new in _EKF_LINES:
            out.append(Mutant(f"ekf-gen-{prec}-{kernel}", EKF_GEN.format(prec), "\n  " + old + "\n",
                              "\n  " + new + "\n", T_EKF_PREC[prec],
                              f"generated hfk_{kernel} ({prec}): the state or P differs from pyref's"))
        for kernel, old, new in _BIAS_LINES:
            out.append(Mutant(f"bias-gen-{prec}-{kernel}", BIAS_GEN.format(prec), "\n  " + old + "\n",
                              "\n  " + new + "\n", T_BIAS,
                              f"generated bias kernel {kernel} ({prec}): the state or P differs from pyref's",
                              equivalent=_BIAS_EQUIVALENT.get(kernel, "")))
    return out


MUTANTS: list[Mutant] = _HAND + _generated()

# The CI subset (tests/repo/test_repo_mutation.py): fixed mutants whose killing tests are fast.
CI_SUBSET = ("phase-subpixel-half", "robust-similarity-cross", "vis-yaw-sum", "ekf-dt-max")


# ------------------------------------------------------------------------------ the runner


def apply_mutant(path: Path, old: str, new: str) -> bytes:
    """Replace the one occurrence of ``old`` in ``path`` by ``new``; return the original bytes."""
    original = path.read_bytes()
    text = original.decode("utf-8")
    count = text.count(old)
    if count != 1:
        raise ValueError(f"{path}: the snippet occurs {count} times, not once: {old!r}")
    path.write_bytes(text.replace(old, new).encode("utf-8"))
    return original


def restore(path: Path, original: bytes) -> None:
    """Put ``original`` back into ``path`` and check it is there byte for byte."""
    path.write_bytes(original)
    if path.read_bytes() != original:
        raise RuntimeError(f"{path} was not restored")


def tree_hashes(root: Path = FIRMWARE) -> dict[str, str]:
    """sha256 of every file under ``root``, by its relative path."""
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file() and "__pycache__" not in p.parts}


def firmware_is_clean() -> bool:
    out = subprocess.run(["git", "status", "--porcelain", "firmware_c"], cwd=REPO, capture_output=True,
                         text=True, check=True)
    return out.stdout.strip() == ""


def run_tests(tests: tuple[str, ...], timeout: float) -> str:
    """'killed' (the tests fail), 'survived' (they pass), 'timeout', or 'error' (pytest could not run them)."""
    cmd = [sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", *tests]
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
    try:
        rc = subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, timeout=timeout).returncode
    except subprocess.TimeoutExpired:
        return "timeout"
    return {0: "survived", 1: "killed"}.get(rc, "error")


def run_mutant(m: Mutant, timeout: float = TIMEOUT_S, root: Path = FIRMWARE) -> str:
    """Apply ``m``, run its tests, restore the file whatever happens; the outcome of run_tests."""
    path = root / m.file
    original = apply_mutant(path, m.old, m.new)
    try:
        return run_tests(m.tests, timeout)
    finally:
        restore(path, original)


def unexplained(m: Mutant, outcome: str) -> bool:
    return outcome != "killed" and not m.equivalent


def report(results: list[tuple[Mutant, str, float]], total_s: float) -> None:
    """The table of outcomes, the kill rate and the survivors, as printed (and recorded)."""
    killed = sum(outcome == "killed" for _, outcome, _ in results)
    print(f"## Mutants: {killed} of {len(results)} killed")
    print("| mutant | file | tests | outcome | seconds |")
    print("|---|---|---|---|---:|")
    for m, outcome, secs in results:
        tests = ", ".join(t.split("/")[-1] for t in m.tests)
        print(f"| {m.name} | {m.file} | {tests} | {outcome} | {secs:.0f} |")
    print()
    rate = 100.0 * killed / len(results) if results else 0.0
    print(f"kill rate: {killed}/{len(results)} = {rate:.1f} % in {total_s:.0f} s")
    for m, outcome, _ in results:
        if outcome != "killed":
            why = f"equivalent: {m.equivalent}" if m.equivalent else "NOT EXPLAINED"
            print(f"{outcome}: {m.name} ({m.file}: {m.old.strip()!r} -> {m.new.strip()!r}): {why}")


def baseline_failures(chosen: list[Mutant], timeout: float) -> list[tuple[str, ...]]:
    """The test sets that do not pass on the unmutated C (a mutant could not be judged by them)."""
    sets = list(dict.fromkeys(m.tests for m in chosen))
    return [tests for tests in sets if run_tests(tests, timeout) != "survived"]


def select(names: list[str] | None) -> list[Mutant]:
    if not names:
        return list(MUTANTS)
    by_name = {m.name: m for m in MUTANTS}
    missing = [n for n in names if n not in by_name]
    if missing:
        raise SystemExit(f"no such mutant: {', '.join(missing)}")
    return [by_name[n] for n in names]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="+", metavar="NAME", help="run these mutants only")
    ap.add_argument("--timeout", type=float, default=TIMEOUT_S, help="seconds per mutant's tests")
    ap.add_argument("--no-fail", action="store_true",
                    help="exit 0 (and so record the figures) even when a mutant survives unexplained")
    ap.add_argument("--no-baseline", action="store_true", help="skip running each test set on the unmutated C")
    args = ap.parse_args()
    if not firmware_is_clean():
        print("firmware_c has uncommitted changes (git status --porcelain firmware_c): refusing", file=sys.stderr)
        return 2
    chosen, before, results, start = select(args.only), tree_hashes(), [], time.monotonic()
    failing = [] if args.no_baseline else baseline_failures(chosen, args.timeout)
    if failing:
        print(f"these tests fail without a mutant: {failing}", file=sys.stderr)
        return 2
    for m in chosen:
        t0 = time.monotonic()
        outcome = run_mutant(m, args.timeout)
        results.append((m, outcome, time.monotonic() - t0))
        print(f"{m.name}: {outcome} ({time.monotonic() - t0:.0f} s)", file=sys.stderr, flush=True)
    if tree_hashes() != before:
        print("firmware_c differs from before the run", file=sys.stderr)
        return 2
    report(results, time.monotonic() - start)
    failed = any(unexplained(m, o) for m, o, _ in results)
    return 1 if failed and not args.no_fail else 0


if __name__ == "__main__":
    from figures import run_and_record  # records the output in docs/figures.md; --no-record: print only
    raise SystemExit(run_and_record(main, __file__))
