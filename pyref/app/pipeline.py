"""`hoverfuse run`: the paper's Algorithm 2 over an ASL sequence, with the IMU-only filter alongside.

Per IMU sample k (gyro and accelerometer at t_k): predict over (t_state, t_k] with the sample's rate
(zero-order hold), then the accelerometer update. A camera frame at t_f in (t_{k-1}, t_k] splits that
prediction at t_f, so its heading update is applied at the time it was taken. The visual yaw is
registered frame to frame (Algorithm 1); a frame without a valid yaw gives no heading update and the
gyro carries on.

Bad data never stops the run: a rejected call (NaN sample, implausible value) leaves the filter as it
was and is counted; a gap longer than the filter's dt_max is bridged in dt_max steps; an unreadable
frame is a counted skip.
"""
from __future__ import annotations

import json
import math
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from hoverfuse.pyref.app import bias_model
from hoverfuse.pyref.datasets import asl
from hoverfuse.pyref.datasets import tum
from hoverfuse.pyref.reference.ekf import Ekf, EkfSettings, Status
from hoverfuse.pyref.vision.visual_yaw import VisualYaw, VisualYawSettings

NOT_ATTEMPTED = -1
VISUAL_MODES = ("paper", "improved")


@dataclass
class RunConfig:
    backend: str = "c"              # "c": the generated C through ctypes; "python": pyref
    # "bias-accel" (q, gyro and accel bias), "bias" (q, gyro bias; bias_model.py) or "paper" (the 4-state
    # filter). bias-accel: on the simulated hover it is consistent and better in tilt and IMU-only yaw than
    # bias, whose tilt absorbs the accelerometer bias (bench/bias_filter.py --pipeline)
    model: str = "bias-accel"
    precision: str = "float"        # C build
    visual_mode: str = "paper"
    initial_yaw: float = 0.0
    # The paper's filter has no gyro-bias state, so its process noise must also cover the bias drift
    # between camera frames: per-sample gyro variance = density²·rate + bias_sigma².
    gyro_bias_sigma: float = 0.02   # rad/s
    accel_sigma: float = 0.1        # m/s²: sensor noise plus hover manoeuvres (tuned on the simulator)
    heading_sigma: float = 0.01     # rad
    progress: bool = True
    filter_overrides: dict = field(default_factory=dict)

    def validate(self) -> "RunConfig":
        if self.backend not in ("c", "python"):
            raise ValueError("backend must be 'c' or 'python'")
        if self.model not in bias_model.MODELS:
            raise ValueError(f"model must be one of {bias_model.MODELS}")
        if self.precision not in ("float", "double"):
            raise ValueError("precision must be 'float' or 'double'")
        if self.visual_mode not in VISUAL_MODES:
            raise ValueError(f"visual mode must be one of {VISUAL_MODES}")
        if not math.isfinite(self.initial_yaw):
            raise ValueError("initial yaw must be finite")
        return self


def filter_settings(imu: asl.ImuData, config: RunConfig) -> EkfSettings:
    rate = imu.sensor.rate_hz if imu.sensor.rate_hz > 0 else 200.0
    density = imu.sensor.gyroscope_noise_density
    gyro_sigma = math.sqrt(density * density * rate + config.gyro_bias_sigma ** 2)
    values = dict(gyro_noise_density=max(density, 1e-6), gyro_sigma=gyro_sigma,
                  accel_sigma=config.accel_sigma, heading_sigma=config.heading_sigma)
    values.update(config.filter_overrides)
    return EkfSettings(**values).validate()


def make_filter(settings: EkfSettings, config: RunConfig):
    if config.model != "paper":
        return bias_model.BiasFilter(settings, config.backend, config.precision)
    if config.backend == "python":
        return Ekf(settings)
    from hoverfuse.firmware_c.binding import CEkf  # built with gcc on first use

    return CEkf(settings, precision=config.precision)


def make_visual(camera, mode: str, initial_yaw: float = 0.0) -> VisualYaw:
    """The visual-yaw estimator of a --visual-mode ("paper": Algorithm 1 frame to frame; "improved":
    levelled keyframe registration with a per-frame sigma, pyref/keyframe.py)."""
    return VisualYaw(camera, VisualYawSettings(mode=mode), initial_yaw=initial_yaw)


def _innovation(f, kind: str):
    """(y, nis) of the filter's last update of that kind, for either backend."""
    if isinstance(f, Ekf):
        y = getattr(f, f"last_{kind}_innovation")
        return (None, math.nan) if y is None else (y, getattr(f, f"last_{kind}_nis"))
    y, _, nis = getattr(f, f"{kind}_innovation")
    return y, nis


class _Track:
    """One filter and the per-sample record of what happened to it."""

    def __init__(self, f, n: int, dt_max: float):
        self.f = f
        self.dt_max = dt_max
        self.t_state = None
        self.q = np.full((n, 4), np.nan)
        self.euler = np.full((n, 3), np.nan)
        self.P_diag = np.full((n, 4), np.nan)
        self.innov_a = np.full((n, 4), np.nan)  # y (3), nis
        self.innov_h = np.full((n, 3), np.nan)  # y (2), nis
        self.status = np.full((n, 3), NOT_ATTEMPTED, dtype=np.int64)  # predict, accel, heading
        self.extra = np.full((n, len(bias_model.EXTRA_COLUMNS)), np.nan)
        self.rejections = {"predict": {}, "accel": {}, "heading": {}}

    def count(self, kind, status):
        if status != Status.OK:
            name = Status(status).name
            self.rejections[kind][name] = self.rejections[kind].get(name, 0) + 1

    def predict_to(self, gyro, t_ns: int) -> int:
        """Propagate to t_ns; returns the (last) predict status."""
        dt = (t_ns - self.t_state) * 1e-9
        if dt <= 0:
            return Status.OK
        status = Status.OK
        if dt > self.dt_max:  # a gap in the IMU stream: bridge it with the new rate held constant
            steps = math.ceil(dt / self.dt_max)
            for _ in range(steps):
                status = self.f.predict(gyro, dt / steps)
                if status != Status.OK:
                    break
        else:
            status = self.f.predict(gyro, dt)
        if status == Status.OK:
            self.t_state = t_ns
        return int(status)

    def record(self, k: int) -> None:
        self.q[k] = self.f.q
        self.euler[k] = self.f.euler
        self.P_diag[k] = np.diag(self.f.P)
        self.extra[k] = bias_model.extra_columns(self.f)


def _first_failure(status: np.ndarray, k: int, col: int, value: int) -> None:
    """Record a call's status, keeping an earlier failure of the same sample if there was one."""
    if status[k, col] in (NOT_ATTEMPTED, Status.OK):
        status[k, col] = value


def _progress(done: int, total: int, t0: float) -> None:
    pct = 100.0 * done / max(total, 1)
    sys.stderr.write(f"\r  {pct:5.1f}%  {done}/{total} IMU samples  {time.perf_counter() - t0:6.1f} s")
    if done == total:
        sys.stderr.write("\n")
    sys.stderr.flush()


def run(seq_path, out_dir, config: RunConfig | None = None) -> dict:
    """Run both filters over the sequence, write the outputs into out_dir, return the summary."""
    config = (config or RunConfig()).validate()
    t_start = time.perf_counter()
    seq = asl.read_sequence(seq_path)
    imu = seq.imu
    n = len(imu.t_ns)
    if n < 2:
        raise ValueError(f"{seq_path}: the IMU stream needs at least 2 samples")
    settings = filter_settings(imu, config) if config.model == "paper" else bias_model.settings_for(imu, config)
    fused = _Track(make_filter(settings, config), n, settings.dt_max)
    imu_only = _Track(make_filter(settings, config), n, settings.dt_max)

    frames_t = seq.cam.t_ns if seq.cam is not None else np.zeros(0, np.int64)
    n_frames = len(frames_t)
    visual = None
    visual_yaw = np.full(n_frames, np.nan)
    visual_valid = np.zeros(n_frames, dtype=bool)
    frame_reasons: dict[str, int] = {}
    heading_counts = {"used": 0, "rejected_by_filter": 0, "before_filter_init": 0}
    timing = {"png_decode_s": 0.0, "visual_yaw_s": 0.0, "filter_s": 0.0}

    def process_frame(i: int) -> tuple[float, float | None]:
        """(visual yaw, its sigma or None for the filter's own) of frame i; yaw NaN when not valid."""
        nonlocal visual
        t0 = time.perf_counter()
        try:
            image = asl.load_frame(seq.cam, i)
        except asl.FrameError:
            image = None
        t1 = time.perf_counter()
        current_yaw = float(fused.f.euler[2]) if fused.f.initialized else config.initial_yaw
        if visual is None:  # the world's yaw reference is the filter's: start the chain there
            visual = make_visual(seq.cam.camera, config.visual_mode, current_yaw)
        # improved mode levels with the filter's roll/pitch and predicts with its yaw change
        attitude = fused.f.q if config.visual_mode == "improved" and fused.f.initialized else None
        m = visual.process(image, fallback_yaw=current_yaw, attitude=attitude)
        timing["png_decode_s"] += t1 - t0
        timing["visual_yaw_s"] += time.perf_counter() - t1
        frame_reasons[m.reason] = frame_reasons.get(m.reason, 0) + 1
        visual_valid[i] = m.valid
        visual_yaw[i] = m.yaw if m.valid else np.nan
        if not m.valid:
            return math.nan, None
        return m.yaw, (m.sigma if math.isfinite(m.sigma) else None)

    def fuse_frame(i: int, k: int, gyro) -> None:
        """Visual yaw of frame i, and its heading update at the frame's own time (IMU sample k's interval)."""
        t_f = int(frames_t[i])
        yaw, sigma = process_frame(i)
        if fused.t_state is None or t_f < fused.t_state:
            heading_counts["before_filter_init"] += int(not math.isnan(yaw))
            return
        for track in (fused, imu_only):
            _first_failure(track.status, k, 0, track.predict_to(gyro, t_f))
        if not math.isnan(yaw):
            status = int(fused.f.update_heading(yaw, sigma))
            fused.status[k, 2] = status
            fused.count("heading", status)
            heading_counts["used" if status == Status.OK else "rejected_by_filter"] += 1
            y, nis = _innovation(fused.f, "heading")
            if y is not None and status in (Status.OK, Status.REJECTED_GATE):
                fused.innov_h[k] = [*y, nis]

    j = 0  # next frame
    progress = config.progress and sys.stderr.isatty()
    t_loop = time.perf_counter()
    for k in range(n):
        t_k = int(imu.t_ns[k])
        gyro, acc = imu.gyro[k], imu.accel[k]
        for track in (fused, imu_only):
            if not track.f.initialized:
                status = int(track.f.init(acc, config.initial_yaw))
                track.status[k, 1] = status
                if status == Status.OK:
                    track.t_state = t_k
        # frames inside (t_{k-1}, t_k): split the prediction there (Algorithm 2 order otherwise)
        while j < n_frames and frames_t[j] < t_k:
            fuse_frame(j, k, gyro)
            j += 1
        for track in (fused, imu_only):
            if track.t_state is not None and t_k > track.t_state:
                status = track.predict_to(gyro, t_k)
                _first_failure(track.status, k, 0, status)
                track.count("predict", status)
                status = int(track.f.update_accel(acc))
                track.status[k, 1] = status
                track.count("accel", status)
                y, nis = _innovation(track.f, "accel")
                if y is not None and status in (Status.OK, Status.REJECTED_GATE):
                    track.innov_a[k] = [*y, nis]
        # a frame taken with this IMU sample: after its prediction and accelerometer update
        while j < n_frames and frames_t[j] == t_k:
            fuse_frame(j, k, gyro)
            j += 1
        for track in (fused, imu_only):
            if track.f.initialized:
                track.record(k)
        if progress and (k % 2000 == 0 or k == n - 1):
            _progress(k + 1, n, t_loop)
    while j < n_frames:  # frames after the last IMU sample: measured, not fused
        process_frame(j)
        j += 1
    timing["filter_s"] = time.perf_counter() - t_loop - timing["png_decode_s"] - timing["visual_yaw_s"]

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    for name, track in (("fused", fused), ("imu_only", imu_only)):
        ok = ~np.isnan(track.q[:, 0])
        tum.write_tum(out / f"{name}.tum", imu.t_ns[ok], track.q[ok])
    _write_estimates(out / "estimates.csv", imu.t_ns, fused)
    _write_estimates(out / "estimates_imu_only.csv", imu.t_ns, imu_only)
    _write_visual(out / "visual_yaw.csv", frames_t, visual_yaw, visual_valid)
    timing["total_s"] = time.perf_counter() - t_start
    summary = {
        "sequence": str(seq.root),
        "config": asdict(config),
        "filter_settings": asdict(settings),
        "imu_samples": n,
        "frames": {"total": n_frames, "valid_visual_yaw": int(visual_valid.sum()),
                   "skipped": {r: c for r, c in sorted(frame_reasons.items()) if r != "ok"}},
        "heading_updates": heading_counts,
        "rejected_calls": {"fused": fused.rejections, "imu_only": imu_only.rejections},
        "imu_gaps_bridged": int(np.count_nonzero(np.diff(imu.t_ns) > settings.dt_max * 1e9)),
        "timing": {**{k: round(v, 4) for k, v in timing.items()},
                   "visual_yaw_ms_per_frame": round(1e3 * timing["visual_yaw_s"] / max(n_frames, 1), 4),
                   "png_decode_ms_per_frame": round(1e3 * timing["png_decode_s"] / max(n_frames, 1), 4)},
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary


ESTIMATE_HEADER = ("#timestamp [ns],q0,q1,q2,q3,roll,pitch,yaw,P00,P11,P22,P33,innov_ax,innov_ay,innov_az,nis_a,"
                   "innov_hc,innov_hs,nis_h,status_predict,status_accel,status_heading,"
                   + ",".join(bias_model.EXTRA_COLUMNS))


def _write_estimates(path: Path, t_ns, track: _Track) -> None:
    floats = np.hstack([track.q, track.euler, track.P_diag, track.innov_a, track.innov_h])
    with open(path, "w") as fh:
        fh.write(ESTIMATE_HEADER + "\n")
        for t, row, st, extra in zip(t_ns, floats, track.status, track.extra):
            fh.write(f"{int(t)}," + ",".join(f"{v:.10g}" for v in row) + "," + ",".join(str(int(s)) for s in st)
                     + "," + ",".join(f"{v:.10g}" for v in extra) + "\n")


def _write_visual(path: Path, t_ns, yaw, valid) -> None:
    with open(path, "w") as fh:
        fh.write("#timestamp [ns],yaw [rad],valid\n")
        for t, y, v in zip(t_ns, yaw, valid):
            fh.write(f"{int(t)},{y:.12g},{int(v)}\n")


def register(subparsers) -> None:
    p = subparsers.add_parser("run", help="run the IMU+camera EKF and the IMU-only EKF over an ASL sequence")
    p.add_argument("sequence", help="ASL/EuRoC folder (containing mav0/)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--backend", choices=("c", "python"), default="c",
                   help="c: the generated C filter via ctypes (default); python: the numpy reference")
    p.add_argument("--precision", choices=("float", "double"), default="float", help="C build (default float)")
    p.add_argument("--model", choices=bias_model.MODELS, default=RunConfig.model,
                   help="bias-accel: q, gyro and accelerometer bias (default); bias: q and gyro bias "
                        "(the C library's default, best on real IMU data with sustained accelerations); "
                        "paper: the 4-state filter")
    p.add_argument("--visual-mode", choices=VISUAL_MODES, default="paper",
                   help="paper: frame-to-frame homography with sub-pixel peaks (Algorithm 1); "
                        "improved: keyframe registration levelled with the filter's roll/pitch, patches re-sampled "
                        "by the predicted motion, texture-aware windows, per-frame sigma for the heading update")
    p.add_argument("--initial-yaw", type=float, default=0.0, help="initial yaw in rad (no compass: default 0)")
    p.add_argument("--heading-sigma", type=float, default=RunConfig.heading_sigma, help="rad")
    p.add_argument("--accel-sigma", type=float, default=RunConfig.accel_sigma, help="m/s^2")
    p.add_argument("--gyro-bias-sigma", type=float, default=RunConfig.gyro_bias_sigma,
                   help="rad/s of unmodelled gyro bias added to the process noise")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=_main)


def _main(args) -> int:
    config = RunConfig(backend=args.backend, precision=args.precision, model=args.model, visual_mode=args.visual_mode,
                       initial_yaw=args.initial_yaw, heading_sigma=args.heading_sigma,
                       accel_sigma=args.accel_sigma, gyro_bias_sigma=args.gyro_bias_sigma,
                       progress=not args.no_progress)
    summary = run(args.sequence, args.out, config)
    f = summary["frames"]
    print(f"{summary['imu_samples']} IMU samples, {f['total']} frames ({f['valid_visual_yaw']} with a visual yaw, "
          f"skipped: {f['skipped'] or 'none'}), {summary['heading_updates']['used']} heading updates; "
          f"{summary['timing']['total_s']:.1f} s -> {args.out}")
    return 0
