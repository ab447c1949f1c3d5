"""The fusion loop of `hoverfuse run`: the paper's Algorithm 2 over an ASL sequence, with the IMU-only
filter alongside. It owns the run's configuration (:class:`RunConfig`), the loop (:class:`Fusion`),
:func:`run` (one sequence in, the output files and summary.json out) and the summary; the estimators come
from estimators.py, the per-sample calls from track.py's steppers, the files from outputs.py.

Per IMU sample k (gyro and accelerometer at t_k): predict over (t_state, t_k] with the sample's rate
(zero-order hold), then the accelerometer update. A camera frame at t_f in (t_{k-1}, t_k] splits that
prediction at t_f, so its heading update is applied at the time it was taken. The visual yaw is
registered frame to frame (Algorithm 1); a frame without a valid yaw gives no heading update and the
gyro carries on.
With ``heading_latency`` S > 0 a frame's heading is fused S after its capture instead, at the first IMU
sample by then, moved to the present or not (``latency_compensation``; heading_latency.py).

Bad samples do not stop the run: a rejected call (NaN sample, implausible value) leaves the filter as it
was and is counted (NaN/Inf IMU rows also get a console warning); a gap longer than the filter's dt_max is
bridged in dt_max steps; a missing or unreadable frame is a counted skip. What would silently make the
"fused" output an IMU-only one is said or stops the run: a sequence without cam0 (or ``imu_only``) runs
IMU-only and says so on the console; a run in which no frame gives a visual yaw raises
:class:`NoVisualYaw` with the counts, before writing anything; a frame of the wrong size raises
:class:`~hoverfuse.pyref.datasets.asl.FrameSizeError`.
"""
from __future__ import annotations

import json
import math
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from hoverfuse.pyref import progress
from hoverfuse.pyref.app import estimators
from hoverfuse.pyref.app import heading_latency
from hoverfuse.pyref.app import heading_weight
from hoverfuse.pyref.app import outputs
from hoverfuse.pyref.app import time_offset
from hoverfuse.pyref.app import yaw_anchor
from hoverfuse.pyref.app.track import Track
from hoverfuse.pyref.datasets import asl
from hoverfuse.pyref.datasets.frames import FramePrefetcher
from hoverfuse.pyref.reference.bias_ekf import BiasEkfSettings
from hoverfuse.pyref.reference.ekf import EkfSettings, Status


class NoVisualYaw(ValueError):
    """No frame of the run gave a visual yaw: its "fused" output would be the IMU-only one."""


@dataclass
class RunConfig:
    backend: str = "c"              # "c": the generated C through ctypes; "python": pyref
    # "bias" (q, gyro bias: the C library's default), "bias-accel" (q, gyro and accel bias; estimators.py)
    # or "paper" (the 4-state filter). The defaults are the C library's (hf_bias_default_settings, improved
    # visual mode): the best of these on the simulated flights, on a par with VQF on BROAD (docs/figures.md,
    # "robustness"); bias-accel's tilt takes more of a sustained hand-held acceleration (docs/bias_filter.md)
    model: str = "bias"
    precision: str = "float"        # C build
    visual_mode: str = "improved"
    visual_backend: str = "c"       # "c": firmware_c/visual/hf_visual.c / hf_keyframe.c through ctypes; "python": pyref
    initial_yaw: float = 0.0
    # --model paper only. Its filter has no gyro-bias state, so its process noise must also cover the bias
    # drift between camera frames: per-sample gyro variance = density²·rate + bias_sigma².
    gyro_bias_sigma: float = 0.02   # rad/s
    accel_sigma: float = 0.1        # m/s²: sensor noise plus hover manoeuvres (tuned on the simulator)
    # rad: the σ of a heading that comes without its own, i.e. the paper visual mode's (a property of that
    # measurement, not of the filter: improved mode gives every heading its σ)
    heading_sigma: float = 0.01
    # improved mode, bias models: the heading update's σ is the visual's own times √(this / frame interval),
    # one independent measurement per correlation time of the visual error (heading_weight.py)
    visual_correlation_s: float = 0.5
    # paper mode, bias models: the frame-to-frame yaw's random-walk step per frame (rad; measured on the
    # simulated hovers), which sets its heading σ (heading_weight.random_walk_sigma); 0: heading_sigma
    visual_walk: float = 1e-4
    # the bias models' gravity pre-filter time constant, the C library's default (s)
    bias_accel_tau: float = BiasEkfSettings.accel_tau
    progress: bool = True           # a progress bar, on a terminal only
    decode_threads: int = 2         # frames decoded ahead, overlapping the visual yaw and the filter
    # each heading fused this long (s) after its frame's capture, compensated to its capture time
    # (latency_compensation "on") or fused as if current ("off"): heading_latency.py
    heading_latency: float = 0.0
    latency_compensation: str = "on"
    filter_overrides: dict = field(default_factory=dict)
    # s, Kalibr's t_imu = t_cam + S: a frame is used at its stamp + S (time_offset.py); None: the cam0
    # sensor.yaml's timeshift_cam_imu, else 0
    cam_time_offset: float | None = None
    # s, a rolling shutter's readout, first row to last: a frame is used at its middle row's time, stamp + S +
    # readout/2 (time_offset.py); None: the cam0 sensor.yaml's line_delay x rows, else 0 (a global shutter)
    cam_readout: float | None = None
    # improved mode in the M4F's real-time configuration (pyref/vision/keyframe.py M4F_REALTIME): what a
    # 20 Hz, 168 MHz flight controller runs, for a replay that shows its accuracy
    m4f_realtime: bool = False

    def validate(self) -> "RunConfig":
        if self.backend not in ("c", "python"):
            raise ValueError("backend must be 'c' or 'python'")
        if self.model not in estimators.MODELS:
            raise ValueError(f"model must be one of {estimators.MODELS}")
        if self.precision not in ("float", "double"):
            raise ValueError("precision must be 'float' or 'double'")
        if self.visual_mode not in estimators.VISUAL_MODES:
            raise ValueError(f"visual mode must be one of {estimators.VISUAL_MODES}")
        estimators.backend_used(self.visual_backend, self.visual_mode)  # raises if unknown
        if not math.isfinite(self.initial_yaw):
            raise ValueError("initial yaw must be finite")
        if not (math.isfinite(self.visual_correlation_s) and self.visual_correlation_s >= 0):
            raise ValueError("visual correlation time must be finite and >= 0")
        if not (math.isfinite(self.visual_walk) and self.visual_walk >= 0):
            raise ValueError("visual walk must be finite and >= 0")
        if self.decode_threads < 1:
            raise ValueError("decode threads must be at least 1")
        if not (math.isfinite(self.heading_latency) and self.heading_latency >= 0):
            raise ValueError("heading latency must be finite and >= 0")
        if self.latency_compensation not in heading_latency.COMPENSATION:
            raise ValueError(f"latency compensation must be one of {heading_latency.COMPENSATION}")
        time_offset.resolve(None, self.cam_time_offset)  # raises if not finite
        time_offset.resolve_readout(None, self.cam_readout)  # raises if not finite or negative
        return self


@dataclass
class FrameLog:
    """What became of each frame: its visual yaw, why it had none, what the filter made of it."""
    t_ns: np.ndarray
    yaw: np.ndarray = None
    valid: np.ndarray = None
    reasons: dict = field(default_factory=dict)
    headings: dict = field(default_factory=lambda: {"used": 0, "rejected_by_filter": 0, "before_filter_init": 0})

    def __post_init__(self):
        self.yaw = np.full(len(self.t_ns), np.nan)
        self.valid = np.zeros(len(self.t_ns), dtype=bool)

    def record(self, i: int, reason: str, valid: bool = False, yaw: float = math.nan) -> None:
        """Frame i's outcome: its reason counted, and its visual yaw when valid (else NaN)."""
        self.reasons[reason] = self.reasons.get(reason, 0) + 1
        self.valid[i], self.yaw[i] = valid, yaw if valid else math.nan


class Fusion:
    """Algorithm 2 over one sequence: the IMU+camera track, the IMU-only track and the visual yaw."""

    def __init__(self, seq: asl.Sequence, config: RunConfig, settings: EkfSettings, frames):
        imu = seq.imu
        self.seq, self.config, self.frames = seq, config, frames

        def track() -> Track:
            f = estimators.make_filter(config.model, settings, config.backend, config.precision)
            return Track(f, imu.gyro, imu.accel, settings.dt_max)

        self.fused, self.imu_only = track(), track()
        self.tracks = (self.fused, self.imu_only)
        # every frame time below (association, visual_yaw.csv, the evaluation) is on the IMU's clock
        self.cam_offset = time_offset.resolve(seq.cam, config.cam_time_offset)
        self.cam_readout = time_offset.resolve_readout(seq.cam, config.cam_readout)
        self.log = FrameLog(time_offset.frame_times(seq.cam.t_ns, self.cam_offset[0], self.cam_readout[0])
                            if seq.cam is not None else np.zeros(0, np.int64))
        self.visual = None  # made at the first frame, from the filter's yaw then
        self.visual_s = 0.0
        self.anchor = yaw_anchor.YawAnchor(getattr(settings, "gyro_noise_density", 0.0))
        self.anchor_sigma = 0.0  # rad: the anchor's σ at the first heading, set when the run is written
        self.sigma_scale = heading_weight.sigma_scale_for(config.model, self.log.t_ns, config.visual_correlation_s)
        self.walk_sigma = heading_weight.paper_sigma_for(config.model, config.visual_mode, self.log.t_ns,
                                                         config.visual_walk, settings)
        self.delayed = None if config.heading_latency == 0 else heading_latency.DelayedHeadings(
            self.fused, config.heading_latency, config.latency_compensation, settings, config.backend,
            config.precision, imu.t_ns, self.log.headings)

    def run(self, show_progress: bool) -> None:
        """Every IMU sample in order, each frame at its own time, then the frames after the last sample."""
        t_ns, frames_t = self.seq.imu.t_ns, self.log.t_ns
        j = 0  # next frame
        with progress.bar(len(t_ns), "sample", show_progress) as bar:
            for k, t_k in enumerate(t_ns.tolist()):
                for track in self.tracks:
                    if not track.initialized:
                        track.try_init(k, t_k, self.config.initial_yaw)
                        if track is self.fused and track.initialized:
                            self.anchor.at_init(track.f, t_k)
                while j < len(frames_t) and frames_t[j] < t_k:  # inside (t_{k-1}, t_k): split the prediction
                    self.fuse_frame(j, k)
                    j += 1
                for track in self.tracks:
                    if track.initialized and t_k > track.t_state:
                        track.imu_step(k, t_k)
                while j < len(frames_t) and frames_t[j] == t_k:  # with this sample: after its accel update
                    self.fuse_frame(j, k)
                    j += 1
                if self.delayed is not None:  # late headings available by now, after the accel update
                    self.delayed.fuse_due(k, t_k)
                for track in self.tracks:
                    if track.initialized:
                        track.steps.record(k)
                if k % 2000 == 1999:
                    bar.update(2000)
            bar.update(len(t_ns) % 2000)
        if self.delayed is not None:
            self.delayed.finish()
        for i in range(j, len(frames_t)):  # frames after the last IMU sample: measured, not fused
            self.frame_yaw(i)

    def frame_yaw(self, i: int) -> tuple[float, float | None]:
        """(visual yaw, its sigma or None for the filter's own) of frame i; yaw NaN when not valid."""
        image, _ = self.frames.get(i)
        first_keyframe = image is not None and self.visual is None and self.config.visual_mode == "improved"
        if first_keyframe and not self._tilt_known():
            return self._skipped(i, "tilt_unknown")  # a first keyframe levelled with a wrong tilt keeps its error
        t0 = time.perf_counter()
        steps = self.fused.steps
        current_yaw = steps.yaw() if self.fused.initialized else self.config.initial_yaw
        if self.visual is None:  # the world's yaw reference is the filter's: start the chain there
            self.visual = estimators.make_visual(self.seq.cam.camera, self.config.visual_mode, current_yaw,
                                                 self.config.visual_backend,
                                                 time_offset.readout_frames(self.seq.cam, self.cam_readout[0]),
                                                 self.config.m4f_realtime)
            self.anchor.start(self.fused.f if self.fused.initialized else None, self.fused.t_state)
        # improved mode levels with the filter's roll/pitch and predicts with its yaw change
        attitude = steps.quaternion() if self.config.visual_mode == "improved" and self.fused.initialized else None
        m = self.visual.process(image, fallback_yaw=current_yaw, attitude=attitude)
        self.visual_s += time.perf_counter() - t0
        self.log.record(i, m.reason, m.valid, m.yaw)
        if not m.valid:
            return math.nan, None
        return m.yaw, (m.sigma * self.sigma_scale if math.isfinite(m.sigma) else self.walk_sigma)

    def _tilt_known(self) -> bool:
        return self.fused.initialized and estimators.tilt_sigma(self.fused.f) <= LEVEL_TILT_SIGMA

    def _skipped(self, i: int, reason: str) -> tuple[float, None]:
        self.log.record(i, reason)
        return math.nan, None

    def fuse_frame(self, i: int, k: int) -> None:
        """Visual yaw of frame i, and its heading update at the frame's own time (IMU sample k's interval)."""
        t_f = int(self.log.t_ns[i])
        yaw, sigma = self.frame_yaw(i)
        headings = self.log.headings
        if not self.fused.initialized or t_f < self.fused.t_state:
            headings["before_filter_init"] += int(not math.isnan(yaw))
            return
        for track in self.tracks:
            track.first_failure(k, 0, track.predict_to(k, t_f))
        if not math.isnan(yaw):  # the chain's anchor offset known by now (yaw_anchor.py)
            yaw = self.anchor.heading(self.fused.f, k, yaw)
        if not math.isnan(yaw) and self.delayed is not None:  # fused later, when it becomes available
            self.delayed.capture(t_f, yaw, sigma)
        elif not math.isnan(yaw):
            status = self.fused.heading(k, yaw, sigma)
            headings["used" if status == Status.OK else "rejected_by_filter"] += 1


# rad: improved mode's first keyframe waits until the filter's tilt sigma is below this. A first vibrating
# sample's tilt is 0.15-0.3 rad off, and a keyframe levelled with it kept 0.007 rad of yaw error in the
# vibrating hover; a clean start is below it from the second sample on (docs/visual_yaw.md)
LEVEL_TILT_SIGMA = 0.02


class _NoFrames:
    """The frame source of a sequence without a camera."""
    decode_s = wait_s = 0.0

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return None


def say(line: str) -> None:
    """A console line of `hoverfuse run` (stderr: stdout keeps the result line)."""
    print(f"hoverfuse run: {line}", file=sys.stderr)


def _read(seq_path, imu_only: bool) -> asl.Sequence:
    """The sequence, with the console lines for what degrades it: NaN/Inf IMU rows, no camera."""
    seq = asl.read_sequence(seq_path, groundtruth=False)  # the run uses none (evaluate reads it): 0.3 s saved
    if len(seq.imu.t_ns) < 2:
        raise ValueError(f"{seq_path}: the IMU stream needs at least 2 samples")
    imu = seq.imu
    if imu.n_nan:
        say(f"warning: {imu.n_nan} IMU row(s) hold NaN or Inf, the first at line {imu.first_nan_line} of "
            f"{imu.source}; the filters reject those samples (counted in summary.json)")
    if imu_only:
        say(f"IMU-only run (--imu-only): the camera of {seq.root} is not used; fused = IMU-only")
        seq.cam = None
    elif seq.cam is None:
        say(f"IMU-only run: {seq.root} has no mav0/cam0, so no heading update; fused = IMU-only")
    return seq


def _check_visual(seq_path, log: FrameLog) -> None:
    """Raise NoVisualYaw when frames were given and none had a visual yaw."""
    if len(log.t_ns) and not log.valid.any():
        counts = ", ".join(f"{r} {c}" for r, c in sorted(log.reasons.items())) or "none processed"
        raise NoVisualYaw(f"{seq_path}: no frame gave a visual yaw ({len(log.t_ns)} frames: {counts}), so the "
                          f"fused output would be IMU-only; nothing written (give --imu-only to run "
                          f"without the camera on purpose)")


def run(seq_path, out_dir, config: RunConfig | None = None, imu_only: bool = False) -> dict:
    """Run both filters over the sequence, write the outputs into out_dir, return the summary.

    ``imu_only``: leave the camera out on purpose (said on the console). Without it, a sequence whose
    frames give no visual yaw raises :class:`NoVisualYaw` before anything is written."""
    config = (config or RunConfig()).validate()
    t_start = time.perf_counter()
    seq = _read(seq_path, imu_only)
    settings = estimators.model_settings(seq.imu, config)
    frames = FramePrefetcher(seq.cam, config.decode_threads) if seq.cam is not None else _NoFrames()
    with frames:
        fusion = Fusion(seq, config, settings, frames)
        t_loop = time.perf_counter()
        fusion.run(show_progress=config.progress)
        loop_s = time.perf_counter() - t_loop
    _check_visual(seq_path, fusion.log)
    timing = {"png_decode_s": frames.decode_s, "frame_wait_s": frames.wait_s, "visual_yaw_s": fusion.visual_s,
              "filter_s": loop_s - frames.wait_s - fusion.visual_s}
    out = Path(out_dir)
    tracks = {"fused": fusion.fused, "imu_only": fusion.imu_only}
    records = {name: (track.steps.columns(), track.status) for name, track in tracks.items()}
    fusion.anchor_sigma = fusion.anchor.widen(records["fused"][0]["extra"])  # its σ_z: yaw_anchor.py
    log = fusion.log
    outputs.write_run(out, seq.imu.t_ns, records, (log.t_ns, log.yaw, log.valid) if seq.cam is not None else None)
    timing["total_s"] = time.perf_counter() - t_start
    summary = run_summary(seq, config, settings, fusion, timing)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary


def run_summary(seq: asl.Sequence, config: RunConfig, settings: EkfSettings, fusion: Fusion, timing: dict) -> dict:
    log, n_frames = fusion.log, len(fusion.log.t_ns)
    return {
        "sequence": str(seq.root),
        "config": asdict(config),
        "filter_settings": asdict(settings),
        "visual_backend": estimators.backend_used(config.visual_backend, config.visual_mode),
        "imu_samples": len(seq.imu.t_ns),
        "frames": {"total": n_frames, "valid_visual_yaw": int(log.valid.sum()),
                   "skipped": {r: c for r, c in sorted(log.reasons.items()) if r != "ok"}},
        "heading_updates": log.headings,
        "yaw_anchor_sigma": fusion.anchor_sigma,
        "cam_time_offset": {"s": fusion.cam_offset[0], "source": fusion.cam_offset[1]},
        "cam_readout": {"s": fusion.cam_readout[0], "source": fusion.cam_readout[1]},
        "rejected_calls": {"fused": fusion.fused.rejections, "imu_only": fusion.imu_only.rejections},
        "imu_gaps_bridged": int(np.count_nonzero(np.diff(seq.imu.t_ns) > settings.dt_max * 1e9)),
        "timing": {**{k: round(v, 4) for k, v in timing.items()},
                   "visual_yaw_ms_per_frame": round(1e3 * timing["visual_yaw_s"] / max(n_frames, 1), 4),
                   "png_decode_ms_per_frame": round(1e3 * timing["png_decode_s"] / max(n_frames, 1), 4)},
    }
