"""``hoverfuse evaluate``: score a ``hoverfuse run`` output folder against ground truth (paper Section 5).

Reads the run's ``estimates.csv`` / ``estimates_imu_only.csv`` (falling back to ``fused.tum`` /
``imu_only.tum``, which carry no covariance) and ``visual_yaw.csv``, interpolates the ground truth to their
timestamps, aligns each estimate by its initial yaw offset only, and writes ``report.json``, ``report.md``
and the PNGs of Figs. 4–9. Missing inputs drop their sections; malformed ones raise a ValueError naming the
file. Programmatic entry point: :func:`evaluate_run`.
"""
from __future__ import annotations

import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from hoverfuse.pyref import output_folder
from hoverfuse.pyref.datasets import tum
from hoverfuse.pyref.evaluation import consistency
from hoverfuse.pyref.evaluation import metrics as m
from hoverfuse.pyref.evaluation import peers

EPS_FRAMES = (10, 100)  # ε_N on the camera frame timeline (Fig. 5: 0.5 s and 5 s at 20 fps)
EPS_SAMPLES = 100  # ε_N on the IMU timeline, N = 100 samples as in Fig. 8b
FILTERS = {  # report key -> (estimates file, TUM fallback, label)
    "imu_only": ("estimates_imu_only.csv", "imu_only.tum", "IMU-only EKF"),
    "fused": ("estimates.csv", "fused.tum", "IMU/camera EKF"),
}

VISUAL_FILE = "visual_yaw.csv"
GROUNDTRUTH_TUM = "groundtruth.tum"
# the run's time span the ground truth must cover: less is most likely the wrong sequence, whose "errors"
# would be meaningless; --allow-partial-groundtruth scores the covered part, with a loud warning
MIN_GROUNDTRUTH_COVERAGE = 0.9


class PartialGroundTruth(ValueError):
    """The ground truth covers less than MIN_GROUNDTRUTH_COVERAGE of the run's time span."""

# --------------------------------------------------------------------------- input files


@dataclass
class Estimates:
    source: str
    t_ns: np.ndarray  # int64
    q: np.ndarray  # (n, 4) scalar first
    P: np.ndarray | None = None  # (n, 4) diagonal P00 P11 P22 P33
    columns: dict | None = None  # every other named column of estimates.csv


def _read_csv(path: Path, required: list[str]) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """A ``#timestamp [ns],name,...`` CSV: int64 timestamps and float columns by header name."""
    try:
        with open(path) as f:
            header = f.readline()
        names = [h.strip() for h in header.lstrip("#").split(",")]
        missing = [r for r in required if r not in names]
        if not header.startswith("#") or missing:
            raise ValueError(f"header must start with '#' and name {missing or required}")
        data = np.loadtxt(path, delimiter=",", comments="#", ndmin=2, dtype=float)
        t_ns = np.loadtxt(path, delimiter=",", comments="#", ndmin=1, usecols=0, dtype=np.int64)
        if data.shape[1] != len(names):
            raise ValueError(f"{data.shape[1]} columns but {len(names)} header names")
    except (ValueError, IndexError) as exc:
        raise ValueError(f"{path}: malformed: {exc}") from None
    if len(t_ns) == 0:
        raise ValueError(f"{path}: no data rows")
    if np.any(np.diff(t_ns) < 0):
        raise ValueError(f"{path}: timestamps are not increasing")
    return t_ns, {n: data[:, i] for i, n in enumerate(names)}


def load_estimates(path: Path) -> Estimates:
    qn, pn = ["q0", "q1", "q2", "q3"], ["P00", "P11", "P22", "P33"]
    t_ns, cols = _read_csv(path, qn + pn)
    q = np.stack([cols[n] for n in qn], axis=1)
    if not np.all(np.isfinite(q)) or np.any(np.linalg.norm(q, axis=1) == 0):
        raise ValueError(f"{path}: non-finite or zero quaternion rows")
    return Estimates(path.name, t_ns, q, np.stack([cols[n] for n in pn], axis=1), cols)


def load_tum(path: Path) -> Estimates:
    """TUM ``t tx ty tz qx qy qz qw`` (t in seconds, parsed as text so nanoseconds stay exact)."""
    rows = [ln.split() for ln in Path(path).read_text().splitlines() if ln.strip() and not ln.startswith("#")]
    try:
        if not rows or any(len(r) != 8 for r in rows):
            raise ValueError("expected 8 fields per line: t tx ty tz qx qy qz qw")
        t_ns = np.array([_seconds_to_ns(r[0]) for r in rows], dtype=np.int64)
        xyzw = np.array([[float(v) for v in r[4:8]] for r in rows])
    except ValueError as exc:
        raise ValueError(f"{path}: malformed: {exc}") from None
    return Estimates(path.name, t_ns, xyzw[:, [3, 0, 1, 2]])


def _seconds_to_ns(s: str) -> int:
    whole, _, frac = s.partition(".")
    sign = -1 if whole.startswith("-") else 1
    return int(whole) * 10**9 + sign * int((frac + "000000000")[:9])


def load_visual_yaw(path: Path):
    t_ns, cols = _read_csv(path, ["yaw [rad]", "valid"])
    valid = (cols["valid"] == 1) & np.isfinite(cols["yaw [rad]"])
    return t_ns, cols["yaw [rad]"], valid


def _load_groundtruth(seq: Path):
    """``(t_ns, q, path)`` from an ASL ``state_groundtruth_estimate0`` or ``vicon0`` data.csv.

    ``seq`` may hold ``mav0/``, be ``mav0/`` itself, or be the data.csv. A ``sensor.yaml`` next to it with
    a ``T_BS`` (sensor-to-body, e.g. the Vicon marker frame) is applied: ``q_WB = q_WS ⊗ q_BS*``.
    """
    seq = Path(seq)
    tried = [seq] if seq.is_file() else [seq / mav / s / "data.csv" for s in
                                         ("state_groundtruth_estimate0", "vicon0") for mav in ("mav0", "")]
    path = next((p for p in tried if p.is_file()), None)
    if path is None:
        raise FileNotFoundError(f"no ground truth: tried {', '.join(map(str, tried))}")
    try:
        data = np.loadtxt(path, delimiter=",", comments="#", ndmin=2, usecols=range(8))
        t_ns = np.loadtxt(path, delimiter=",", comments="#", ndmin=1, usecols=0, dtype=np.int64)
    except (ValueError, IndexError) as exc:
        raise ValueError(f"{path}: malformed ground truth: {exc}") from None
    if len(t_ns) < 2 or np.any(np.diff(t_ns) <= 0) or not np.all(np.isfinite(data[:, 4:8])):
        raise ValueError(f"{path}: need >= 2 rows, increasing timestamps and finite quaternions")
    q = m.quat_normalize(data[:, 4:8])
    yml = path.parent / "sensor.yaml"
    if yml.is_file():
        text = "\n".join(ln for ln in yml.read_text().splitlines() if not ln.startswith("%"))
        T = (yaml.safe_load(text) or {}).get("T_BS")
        if T is not None:
            R_BS = np.asarray(T["data"] if isinstance(T, dict) else T, float).reshape(4, 4)[:3, :3]
            q = m.quat_mul(q, m.quat_conj(m.quat_from_rotmat(R_BS)))
    return t_ns, q, path


# --------------------------------------------------------------------------- evaluation


def _stats(e) -> dict:
    return {"rmse": m.rmse(e), "max_abs": m.max_abs(e)}


def _eps(e, N: int):
    r = m.mean_accumulated_error(e, N)
    return r, {"N": N, "mean": r.mean, "max": r.max}


def _secs(t_ns, t_ref: int) -> np.ndarray:
    return (np.asarray(t_ns, dtype=np.int64) - t_ref) / 1e9


def _status_counts(cols: dict | None) -> dict:
    out = {}
    for stage, nis in (("predict", None), ("accel", "nis_a"), ("heading", "nis_h")):
        s = (cols or {}).get(f"status_{stage}")
        if s is None:
            continue
        attempted, accepted = int(np.sum(s != -1)), int(np.sum(s == 0))
        out[stage] = {"attempted": attempted, "accepted": accepted, "rejected": attempted - accepted}
        if nis in cols:
            v = cols[nis][(s == 0) & np.isfinite(cols[nis])]
            out[stage]["nis_mean"] = float(v.mean()) if v.size else float("nan")
    return out


def _evaluate_filter(est: Estimates, t_gt, q_gt, t_ref: int, frame_t_ns):
    q_ref, inside = m.interpolate_groundtruth(t_gt, q_gt, est.t_ns)
    if not inside.any():
        raise ValueError(f"{est.source}: no estimate lies within the ground-truth time span")
    t_ns, q_est = est.t_ns[inside], est.q[inside]
    q_al, dpsi = m.align_yaw(q_est, q_ref)
    err = m.euler_errors(q_al, q_ref)
    eul_gt = m.euler_from_quat(q_ref)
    G = np.stack([np.unwrap(eul_gt[:, 0]), eul_gt[:, 1], np.unwrap(eul_gt[:, 2])], axis=1)
    E = G + err  # the estimate on the same unwrapped branch as the ground truth
    names = ("roll", "pitch", "yaw")
    alpha = {n: m.cosine_similarity(E[:, i], G[:, i]) for i, n in enumerate(names)}
    t = _secs(t_ns, t_ref)
    sec = {
        "source": est.source,
        "samples": {"total": int(len(est.t_ns)), "evaluated": int(inside.sum()),
                    "outside_groundtruth": int((~inside).sum())},
        "time_span": [float(t[0]), float(t[-1])],
        "yaw_offset": dpsi,
        "errors": {n: _stats(err[:, i]) for i, n in enumerate(names)},
        "alpha": alpha,
    }
    eps_s, sec[f"eps{EPS_SAMPLES}_samples"] = _eps(err[:, 2], EPS_SAMPLES)
    series = {"t": t, "q_gt": q_ref, "q_est": q_al, "euler_gt": G, "euler_est": E, "alpha": alpha,
              "yaw_err": err[:, 2], "eps_samples": (t[:len(eps_s.series)], eps_s.series)}
    if frame_t_ns is not None and len(t_ns) >= 2:
        # the filter's yaw error at each camera frame: nearest estimate sample (exact when clocks coincide)
        ft = frame_t_ns[(frame_t_ns >= t_ns[0]) & (frame_t_ns <= t_ns[-1])]
        j = np.clip(np.searchsorted(t_ns, ft), 1, len(t_ns) - 1)
        j = np.where(ft - t_ns[j - 1] <= t_ns[j] - ft, j - 1, j)
        ef, tf = err[j, 2], _secs(ft, t_ref)
        series["eps_frames"] = {}
        for N in EPS_FRAMES:
            r, sec[f"eps{N}"] = _eps(ef, N)
            series["eps_frames"][N] = (tf[:len(r.series)], r.series)
    if est.P is not None:
        qe = m.quat_errors_in_estimate_frame(q_est, q_ref, dpsi)
        P = est.P[inside]
        frac = m.sigma_bound_fraction(qe, P, 3.0)
        sec["sigma3_fraction"] = {f"q{i}": float(frac[i]) for i in range(4)}
        series["q_err"], series["sigma3"] = qe, 3.0 * np.sqrt(np.maximum(P, 0.0))
    if est.columns:
        sec["updates"] = _status_counts(est.columns)
    return sec, series


def _evaluate_visual(source: str, t_ns, yaw, valid, t_gt, q_gt, t_ref: int):
    q_ref, inside = m.interpolate_groundtruth(t_gt, q_gt, t_ns[valid])
    frames = {"total": int(len(t_ns)), "valid": int(valid.sum()), "invalid": int((~valid).sum()),
              "evaluated": int(inside.sum()), "outside_groundtruth": int((~inside).sum())}
    if not inside.any():
        return {"source": source, "frames": frames}, None
    t = _secs(t_ns[valid][inside], t_ref)
    psi_gt = m.euler_from_quat(q_ref)[:, 2]
    psi = yaw[valid][inside]
    dpsi = float(m.wrap_angle(psi_gt[0] - psi[0]))  # initial offset only, as for the filters
    e = m.angle_error(psi + dpsi, psi_gt)
    G = np.unwrap(psi_gt)
    sec = {"source": source, "frames": frames, "time_span": [float(t[0]), float(t[-1])],
           "yaw_offset": dpsi, "errors": {"yaw": _stats(e)},
           "alpha": {"yaw": m.cosine_similarity(G + e, G)}}
    series = {"t": t, "yaw_gt": G, "yaw_est": G + e, "yaw_err": e, "alpha": sec["alpha"]["yaw"], "eps": {}}
    for N in EPS_FRAMES:  # N counts valid frames: invalid ones are dropped before Eq. 37
        r, sec[f"eps{N}"] = _eps(e, N)
        series["eps"][N] = (t[:len(r.series)], r.series)
    return sec, series


def _load_run(run_dir: Path):
    """The run's estimates by filter key, and its visual yaw (t_ns, yaw, valid) or None."""
    if not run_dir.is_dir():
        raise FileNotFoundError(f"run folder not found: {run_dir}")
    estimates = {}
    for key, (csv_name, tum_name, _) in FILTERS.items():
        if (run_dir / csv_name).is_file():
            estimates[key] = load_estimates(run_dir / csv_name)
        elif (run_dir / tum_name).is_file():
            estimates[key] = load_tum(run_dir / tum_name)
    vis_path = run_dir / VISUAL_FILE
    visual = load_visual_yaw(vis_path) if vis_path.is_file() else None
    if not estimates and visual is None:
        raise ValueError(f"{run_dir}: no estimates*.csv, *.tum or visual_yaw.csv to evaluate")
    return estimates, visual


def _peer_estimates(names: list[str], seq_dir: Path, report: dict) -> dict:
    """Each installed peer run on the sequence's IMU samples; a missing one is named in the report."""
    if not names:
        return {}
    from hoverfuse.pyref.datasets import asl

    imu = asl.read_imu(_imu_dir(seq_dir))
    out, report["peers_missing"] = {}, {}
    for name in names:
        install = peers.missing(name)
        if install is not None:
            report["peers_missing"][name] = install
            print(f"hoverfuse evaluate: peer {name} is not installed: {install}", file=sys.stderr)
            continue
        out[name] = Estimates(f"peer {name}", imu.t_ns, peers.run_peer(name, imu.t_ns, imu.gyro, imu.accel))
    return out


def _imu_dir(seq_dir: Path) -> Path:
    seq_dir = Path(seq_dir)
    for root in (seq_dir, *seq_dir.parents[:3]):  # --groundtruth may name the ground truth's data.csv
        for cand in (root / "mav0" / "imu0", root / "imu0"):
            if (cand / "data.csv").is_file():
                return cand
    raise FileNotFoundError(f"--peers needs the sequence's IMU: no imu0/data.csv under {seq_dir}")


def _report_head(run_dir: Path, gt_path, t_gt, estimates: dict, visual) -> dict:
    starts = [e.t_ns[0] for e in estimates.values()] + ([visual[0][0]] if visual else [])
    ends = [e.t_ns[-1] for e in estimates.values()] + ([visual[0][-1]] if visual else [])
    t_ref = int(min(starts))  # report times are seconds since the first run timestamp
    return {
        "run_dir": str(run_dir), "groundtruth": str(gt_path), "t_ref_ns": t_ref,
        "time_span": {"run": [0.0, float(_secs(max(ends), t_ref))],
                      "groundtruth": [float(_secs(t_gt[0], t_ref)), float(_secs(t_gt[-1], t_ref))]},
        "alignment": "initial yaw offset only (q_aligned = q_z(dpsi) * q_est); no best-fit alignment",
    }


def groundtruth_coverage(head: dict) -> float:
    """The fraction of the run's time span (report head's ``time_span``) that the ground truth's covers."""
    (r0, r1), (g0, g1) = head["time_span"]["run"], head["time_span"]["groundtruth"]
    if r1 <= r0:
        return float(g0 <= r0 <= g1)
    return max(0.0, min(r1, g1) - max(r0, g0)) / (r1 - r0)


def _check_coverage(report: dict, allow_partial: bool) -> None:
    """Raise PartialGroundTruth below MIN_GROUNDTRUTH_COVERAGE; with ``allow_partial`` warn on stderr and
    record the coverage in the report instead."""
    c = groundtruth_coverage(report)
    if c >= MIN_GROUNDTRUTH_COVERAGE:
        return
    (_, r1), (g0, g1) = report["time_span"]["run"], report["time_span"]["groundtruth"]
    what = (f"{report['groundtruth']}: the ground truth covers {100 * c:.1f} % of the run (run 0 … {r1:.3f} s, "
            f"ground truth {g0:.3f} … {g1:.3f} s since the run's first timestamp; at least "
            f"{100 * MIN_GROUNDTRUTH_COVERAGE:.0f} % needed)")
    if not allow_partial:
        raise PartialGroundTruth(f"{what}: is it the run's sequence? --allow-partial-groundtruth scores the "
                                 f"covered part only")
    print(f"hoverfuse evaluate: WARNING: {what}; scoring the covered part only (--allow-partial-groundtruth)",
          file=sys.stderr)
    report["groundtruth_coverage"] = c


def evaluate_run(run_dir, seq_dir, out_dir=None, plots: bool = True, peer_names=None,
                 allow_partial_groundtruth: bool = False) -> dict:
    """Evaluate ``run_dir`` against the ground truth of ``seq_dir``; write the report into ``out_dir``.

    ``out_dir`` defaults to ``run_dir/eval``. ``peer_names``: other 6D filters (:mod:`peers`) to run on
    the sequence's IMU samples and score alongside. Returns the report dict (also written as report.json).
    A ground truth covering less than MIN_GROUNDTRUTH_COVERAGE of the run raises PartialGroundTruth,
    unless ``allow_partial_groundtruth`` (then a warning on stderr, and the coverage in the report).
    """
    run_dir = Path(run_dir)
    names = peers.parse(peer_names)
    estimates, visual = _load_run(run_dir)
    out_dir = Path(out_dir) if out_dir is not None else run_dir / "eval"
    t_gt, q_gt, gt_path = _load_groundtruth(Path(seq_dir))
    report = _report_head(run_dir, gt_path, t_gt, estimates, visual)
    _check_coverage(report, allow_partial_groundtruth)
    t_ref = report["t_ref_ns"]
    series = {}
    if visual is not None:
        report["visual"], vis_series = _evaluate_visual(VISUAL_FILE, *visual, t_gt, q_gt, t_ref)
        if vis_series is not None:
            series["visual"] = vis_series
    frame_t = visual[0] if visual else None
    for key, est in estimates.items():
        report[key], series[key] = _evaluate_filter(est, t_gt, q_gt, t_ref, frame_t)
    peer_est = _peer_estimates(names, Path(seq_dir), report)
    if peer_est:
        report["peers"] = {}
        for name, est in peer_est.items():
            report["peers"][name], series[name] = _evaluate_filter(est, t_gt, q_gt, t_ref, frame_t)
    report["consistency"] = consistency.evaluate(run_dir, seq_dir, t_gt, q_gt)  # σ columns and truth/ (issue 11)
    _attach_summary(report, run_dir / "summary.json")
    out_dir.mkdir(parents=True, exist_ok=True)
    tum.write_tum(out_dir / GROUNDTRUTH_TUM, t_gt, q_gt)  # for evo (README); attitude only, as fused.tum
    _write_figures(report, series, out_dir, plots, list(peer_est))
    if report["plots"]:
        report["plots"] += consistency.write_figures(run_dir, seq_dir, out_dir)
    report = _json_clean(report)
    (out_dir / "report.json").write_text(json.dumps(report, indent=2) + "\n")
    (out_dir / "report.md").write_text(render_markdown(report))
    return report


def _attach_summary(report: dict, summary: Path) -> None:
    if summary.is_file():
        try:
            report["run_summary"] = json.loads(summary.read_text())
        except json.JSONDecodeError as exc:
            raise ValueError(f"{summary}: malformed JSON: {exc}") from None


def _write_figures(report: dict, series: dict, out_dir: Path, plots: bool, peer_keys: list[str]) -> None:
    report["plots"], report["plots_skipped"] = [], None
    if not plots:
        report["plots_skipped"] = "disabled (--no-plots)"
        return
    try:
        from hoverfuse.pyref.evaluation import plots as plotting
        report["plots"] = plotting.write_figures(series, out_dir, peer_keys)
    except ImportError as exc:  # an install without matplotlib still gets the numbers
        report["plots_skipped"] = f"matplotlib not available ({exc}): pip install matplotlib"


def _json_clean(x):
    """numpy scalars -> Python, NaN/inf -> null (strict JSON has no NaN)."""
    if isinstance(x, dict):
        return {k: _json_clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json_clean(v) for v in x]
    if isinstance(x, np.generic):
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


# --------------------------------------------------------------------------- markdown


def _f(x, nd=4) -> str:
    return "—" if x is None else f"{x:.{nd}f}"


def _get(d, *keys):
    for k in keys:
        if not isinstance(d, dict) or k not in d:
            return None
        d = d[k]
    return d


def _columns(r: dict) -> list[tuple[str, dict]]:
    """(label, section) of the report's table: the paper's comparison first, then the peers."""
    cols = [("visual yaw", r.get("visual"))] + [(lab, r.get(k)) for k, (_, _, lab) in FILTERS.items()]
    cols += [(f"{name} (peer)", sec) for name, sec in (r.get("peers") or {}).items()]
    return [(lab, sec) for lab, sec in cols if sec is not None]


def _cells() -> list[tuple[str, object]]:
    """(row label, section -> cell text) of the metrics table."""
    def pair(*path, a="mean", b="max"):
        return lambda s: ("—" if _get(s, *path) is None else
                          f"{_f(_get(s, *path, a))} / {_f(_get(s, *path, b))}")

    def one(*path, nd=4):
        return lambda s: _f(_get(s, *path), nd)

    def frac(s):
        f = s.get("sigma3_fraction")
        return "—" if f is None else " ".join(f"{100 * v:.1f}%" if v is not None else "—" for v in f.values())

    def heading(s):
        u = _get(s, "updates", "heading")
        return "—" if u is None else f"{u['accepted']} / {u['attempted']}"

    def count(s):
        n = s.get("samples") or s.get("frames")
        return f"{n['evaluated']} / {n['outside_groundtruth']}"

    return [("yaw max abs error (Fig. 4b / 8a)", one("errors", "yaw", "max_abs")),
            ("yaw RMSE", one("errors", "yaw", "rmse")),
            ("ε10, 10 frames: mean / max (Eq. 37, Fig. 5)", pair("eps10")),
            ("ε100, 100 frames: mean / max (Fig. 5)", pair("eps100")),
            (f"ε, N = {EPS_SAMPLES} IMU samples: mean / max (Fig. 8b)", pair(f"eps{EPS_SAMPLES}_samples")),
            ("α roll (Fig. 7)", one("alpha", "roll", nd=5)),
            ("α pitch (Fig. 7)", one("alpha", "pitch", nd=5)),
            ("α yaw (Fig. 4a / 7)", one("alpha", "yaw", nd=5)),
            ("roll RMSE / max abs", pair("errors", "roll", a="rmse", b="max_abs")),
            ("pitch RMSE / max abs", pair("errors", "pitch", a="rmse", b="max_abs")),
            ("inside ±3σ, q0 q1 q2 q3 (Fig. 9)", frac),
            ("initial yaw offset removed", one("yaw_offset")),
            ("heading updates accepted / attempted", heading),
            ("samples evaluated / outside GT span", count)]


def _md_head(r: dict) -> list[str]:
    lines = ["# hoverfuse evaluation", "",
             f"- run: `{r['run_dir']}`", f"- ground truth: `{r['groundtruth']}`",
             f"- time span [s, since the first run timestamp]: run {_f(r['time_span']['run'][1], 3)} s; "
             f"ground truth {_f(r['time_span']['groundtruth'][0], 3)} … {_f(r['time_span']['groundtruth'][1], 3)}",
             f"- alignment: {r['alignment']}"]
    if "groundtruth_coverage" in r:
        lines.append(f"- **WARNING: the ground truth covers only {100 * r['groundtruth_coverage']:.1f} % of the "
                     f"run** (--allow-partial-groundtruth): the figures are of the covered part only")
    if "visual" in r:
        fr = r["visual"]["frames"]
        lines.append(f"- visual frames: {fr['total']} total, {fr['valid']} valid, {fr['invalid']} invalid")
    for name, install in (r.get("peers_missing") or {}).items():
        lines.append(f"- peer {name} not installed: `{install}`")
    return lines


def _md_table(r: dict) -> list[str]:
    cols = _columns(r)
    lines = ["", "| metric (rad unless noted) | " + " | ".join(lab for lab, _ in cols) + " |",
             "|---" * (len(cols) + 1) + "|"]
    lines += [f"| {label} | " + " | ".join(fn(sec) for _, sec in cols) + " |" for label, fn in _cells()]
    lines += ["", "α ignores scale and rewards a constant offset; ε_N shows local drift that a later "
              "opposite rotation would hide from the absolute error. For reference the paper "
              "(hoveringDown) reports visual α = 0.99558, max abs error ≈ 0.12 rad, ε10 peak ≈ 0.025 rad, "
              "ε100 max ≈ 0.05 rad, and a fused ε (N = 100 samples) mostly below 0.004 rad."]
    if r.get("peers"):
        lines.append("Peers (6D, same IMU samples, their default settings) are aligned by their initial yaw "
                     "offset as well; they see no camera, so their yaw is to be compared with the IMU-only EKF's.")
    return lines


def _md_figures(r: dict) -> list[str]:
    if not r.get("plots"):
        return ["", f"Plots skipped: {r.get('plots_skipped')}."]
    from hoverfuse.pyref.evaluation.plots import CAPTIONS

    lines = ["", "## Figures"]
    for name in r["plots"]:
        lines += ["", f"**{CAPTIONS.get(name, name)}**", "", f"![{name}]({name})"]
    return lines


def render_markdown(r: dict) -> str:
    lines = _md_head(r) + _md_table(r) + [""] + consistency.markdown(r.get("consistency") or {}) + _md_figures(r)
    if "run_summary" in r:
        lines += ["", "## Run summary (summary.json)", "", "```json", json.dumps(r["run_summary"], indent=2), "```"]
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------- CLI


def register(subparsers) -> None:
    p = subparsers.add_parser("evaluate", help="score a run folder against ground truth (paper Section 5)",
                              description="Score a `hoverfuse run` folder against ground truth (paper Section 5).")
    p.add_argument("run_dir", help="output folder of `hoverfuse run`")
    p.add_argument("--groundtruth", required=True, metavar="SEQ",
                   help="ASL sequence folder (containing mav0/, or mav0/ itself) or a ground-truth data.csv")
    p.add_argument("--out", default=None, metavar="OUTDIR", help="report folder (default RUN_DIR/eval)")
    p.add_argument("--no-plots", action="store_true", help="write report.json/report.md only")
    p.add_argument("--peers", default="", metavar="NAMES",
                   help=f"comma-separated 6D filters run on the sequence's IMU samples and scored alongside: "
                        f"{', '.join(peers.PEERS)} (pip install 'hoverfuse[bench]')")
    output_folder.add_overwrite_argument(p, "evaluate")
    p.add_argument("--allow-partial-groundtruth", action="store_true",
                   help=f"score a run whose ground truth covers less than {100 * MIN_GROUNDTRUTH_COVERAGE:.0f} %% "
                        f"of it (a loud warning; without it, an error: most likely the wrong sequence)")
    p.set_defaults(func=_cmd_evaluate)


def _evaluated(entry: Path) -> bool:
    """An entry of OUTDIR that evaluate writes (--overwrite replaces it)."""
    return entry.name in ("report.json", "report.md", GROUNDTRUTH_TUM) or entry.suffix == ".png"


def _cmd_evaluate(args) -> int:
    out = Path(args.out) if args.out else Path(args.run_dir) / "eval"
    if not Path(args.run_dir).is_dir():  # before building OUTDIR inside it
        raise FileNotFoundError(f"run folder not found: {args.run_dir}")
    with output_folder.building(out, args.overwrite, "evaluate", _evaluated) as tmp:
        r = evaluate_run(args.run_dir, args.groundtruth, tmp, plots=not args.no_plots, peer_names=args.peers,
                         allow_partial_groundtruth=args.allow_partial_groundtruth)
    sections = [(key, r.get(key)) for key in ("visual", *FILTERS)] + list((r.get("peers") or {}).items())
    for key, sec in sections:
        if sec is not None and "errors" in sec:
            y = sec["errors"]["yaw"]
            print(f"{key:9s} yaw max abs {_f(y['max_abs'])} rad, RMSE {_f(y['rmse'])} rad")
    for key, entry in (r.get("consistency") or {}).items():
        print(consistency.summary_line(key, entry.get("attitude")))
    print(f"report: {out / 'report.md'}" + (f" (plots skipped: {r['plots_skipped']})" if r["plots_skipped"] else ""))
    return 0
