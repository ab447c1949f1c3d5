"""The camera–IMU time offset: the one a run applies, and `hoverfuse calibrate-time`, which estimates it.

Convention (Kalibr's ``timeshift_cam_imu``): ``t_imu = t_cam + S``. A frame stamped ``t_cam`` by the camera
was taken at ``t_cam + S`` on the IMU's clock, so a run places it there (:func:`frame_times`): the frame ->
IMU-sample association, the visual_yaw.csv times and so the evaluation of the visual yaw against the ground
truth (whose clock is the IMU's) all use the shifted time. S comes from ``hoverfuse run --cam-time-offset S``,
else from the cam0 sensor.yaml's ``timeshift_cam_imu``, else 0 (:func:`resolve`). A rolling shutter's frame
is used at its middle row's time, readout/2 later (``--readout``, else the sensor.yaml's ``line_delay`` x
rows, Kalibr's per-row key, else 0: :func:`resolve_readout`).

The estimate (:func:`estimate`): the paper-mode visual yaw (Algorithm 1, the C backend by default) gives each
frame's body-yaw change since its reference frame, dψ_i over the camera interval (t_a, t_b]. The gyro gives
the same change over the shifted interval: G(t_b + S) − G(t_a + S), G the integral of the body rate about
the axis the visual yaw measures (ω · R_BS e_z / (R_BS e_z)_z: body z for a camera looking down). G is
exactly piecewise linear, since a gyro sample is the mean rate over its interval. The shift minimises

    J(S) = Σ_i (G(t_b,i + S) − G(t_a,i + S) − dψ_i − b (t_b,i − t_a,i))²

with b a constant gyro-minus-visual rate (the gyro's bias) solved in closed form at each S: first on a grid of GRID_STEP_S over
[−range, +range] (default ±100 ms), then by golden-section search within one grid step of the best node,
then once more after dropping the increments whose residual exceeds OUTLIER_MADS robust sigmas.

A rolling shutter reads the rows one after another from the stamp on; the visual yaw, from patches all
over the image, is then that of the middle rows, and the fit gives the middle row's offset, S + readout/2.
Given the readout (``--readout``, else the cam0 sensor.yaml's ``line_delay`` x rows: :func:`resolve_readout`),
calibrate-time subtracts readout/2 and reports the stamp's offset S, the first row's: the offset on top of
the readout, which is what the simulator's truth states and what a run given the same readout needs, since
the run itself adds readout/2 to every frame time (:func:`frame_times`; docs/time_offset.md).

Only the rate's changes carry the shift (a constant rate turns every interval by the same angle, whatever
S): the estimate needs turns of 0.5 rad/s that start and stop. A sequence whose fastest frame-interval
rate is below MIN_TURN_RATE (0.45 rad/s: 0.5 less a margin for the gyro's bias and noise) is refused
with an error, as is a minimum on the search range's edge.
"""
from __future__ import annotations

import math
import sys
from dataclasses import dataclass, replace

import numpy as np

from hoverfuse.pyref.datasets import asl

SEARCH_S = 0.1          # ± search range (s)
GRID_STEP_S = 1e-3      # the grid's step (s); the refinement goes below it
REFINE_TOL_S = 1e-7     # golden-section stop (s)
# rad/s: the fastest mean rate over a frame interval must reach it: turns of 0.5 rad/s, less 10 % for a
# 0.5 rad/s turn seen through the gyro's bias and noise (a sequence turning at exactly 0.5 rad/s passes)
MIN_TURN_RATE = 0.45
OUTLIER_MADS = 5.0      # residuals beyond this many robust sigmas (1.4826 MAD) are dropped once
# neighbouring frames' visual errors are correlated (the paper-mode yaw's error follows the motion: lag-1
# correlation 0.56-0.61 on the aggressive flights, docs/time_offset.md); the correlated standard error
# sums the score's autocovariances up to this many frames, with Bartlett weights (Newey-West)
CORRELATION_LAGS = 3
# frame gates that keep the reference frame (the frame is not registered and does not become one)
GATE_REASONS = ("no_image", "dark", "saturated", "textureless")


def to_ns(offset_s: float) -> int:
    """The offset in whole nanoseconds (the timestamps' unit)."""
    return int(round(float(offset_s) * 1e9))


def frame_times(t_cam_ns: np.ndarray, offset_s: float, readout_s: float = 0.0) -> np.ndarray:
    """The times the frames were seen, on the IMU's clock (int64 ns): t_cam + S, and with a rolling shutter
    whose rows are read over ``readout_s`` from the stamp on, the middle row's, t_cam + S + readout/2."""
    return np.asarray(t_cam_ns, dtype=np.int64) + np.int64(to_ns(offset_s + readout_s / 2))


def resolve(cam: asl.CameraData | None, override: float | None) -> tuple[float, str]:
    """(S in s, where it came from): ``override`` (--cam-time-offset), else the cam0 sensor.yaml's
    timeshift_cam_imu, else 0."""
    if override is not None:
        if not math.isfinite(override):
            raise ValueError("--cam-time-offset must be a finite number of seconds")
        return float(override), "--cam-time-offset"
    if cam is not None and cam.timeshift_cam_imu is not None:
        return float(cam.timeshift_cam_imu), "cam0/sensor.yaml timeshift_cam_imu"
    return 0.0, "none (0)"


def resolve_readout(cam: asl.CameraData | None, override: float | None) -> tuple[float, str]:
    """(the rolling shutter's readout in s, where it came from): ``override`` (--readout), else the cam0
    sensor.yaml's line_delay × rows, else 0 (a global shutter). An override is checked as the file's field
    is (asl.check_readout: finite, ≥ 0, shorter than the frame interval)."""
    if override is not None:
        interval = math.inf if cam is None or cam.camera is None else asl.frame_interval(cam.t_ns, cam.camera.rate_hz)
        try:
            return asl.check_readout(float(override), interval), "--readout"
        except ValueError as exc:
            raise ValueError(f"--readout {override}: {exc}") from None
    if cam is not None and cam.line_delay:
        return cam.readout_s, f"cam0/sensor.yaml line_delay x {cam.camera.height} rows"
    return 0.0, "none (0: global shutter)"


def readout_frames(cam: asl.CameraData, readout_s: float) -> float:
    """The readout in frame intervals, as improved mode takes it (KeyframeSettings.readout_frames): below 1,
    since resolve_readout and asl.camera_timing keep it shorter than the interval; 0 without an interval."""
    interval = asl.frame_interval(cam.t_ns, cam.camera.rate_hz)
    return readout_s / interval if interval > 0 else 0.0


# ------------------------------------------------------------------------------------------ estimate

@dataclass
class Increments:
    """Frame-to-reference visual yaw changes: dψ (rad) over the camera-clock interval (t_a, t_b] (ns)."""
    t_a: np.ndarray
    t_b: np.ndarray
    dpsi: np.ndarray
    frames: int = 0
    reasons: dict | None = None


def visual_increments(seq: asl.Sequence, backend: str = "c", decode_threads: int = 2) -> Increments:
    """The paper-mode visual yaw over every frame of seq: each valid frame's yaw change and its interval
    from its reference frame (the last frame that passed the frame gates)."""
    from hoverfuse.pyref.app import estimators
    from hoverfuse.pyref.datasets.frames import FramePrefetcher

    cam = seq.cam
    visual = estimators.make_visual(cam.camera, "paper", 0.0, backend)
    t_a, t_b, d, reasons, ref = [], [], [], {}, None
    with FramePrefetcher(cam, decode_threads) as frames:
        for i, t in enumerate(cam.t_ns.tolist()):
            image, _ = frames.get(i)
            m = visual.process(image, fallback_yaw=None)
            reasons[m.reason] = reasons.get(m.reason, 0) + 1
            if m.valid and ref is not None and math.isfinite(m.delta):
                t_a.append(ref)
                t_b.append(t)
                d.append(m.delta)
            if m.reason not in GATE_REASONS:
                ref = t
    return Increments(np.array(t_a, np.int64), np.array(t_b, np.int64), np.array(d, float), len(cam.t_ns),
                      reasons)


def gyro_integral(imu: asl.ImuData, camera) -> tuple[np.ndarray, np.ndarray]:
    """(t in s since the first sample, G): the integral of the rate about the visual yaw's axis at every
    IMU stamp, the sample k's rate held over (t_{k-1}, t_k]; non-finite samples count as 0."""
    axis = np.asarray(camera.R_BS, dtype=float)[:, 2]
    rate = imu.gyro @ axis / axis[2]
    rate = np.where(np.isfinite(rate), rate, 0.0)
    t = (imu.t_ns - imu.t_ns[0]).astype(float) * 1e-9
    G = np.concatenate([[0.0], np.cumsum(rate[1:] * np.diff(t))])
    return t, G


@dataclass
class Fit:
    offset_s: float
    sigma_s: float          # its standard error, from J's curvature and the residuals
    bias: float             # the fitted constant rate (rad/s) the gyro adds to the visual yaw's
    rms: float              # residual rms (rad)
    used: int               # increments in the final fit
    dropped: int            # outliers dropped
    peak_rate: float        # the fastest mean rate over a frame interval (rad/s)
    readout_s: float = 0.0  # the rolling shutter's readout given: offset_s is then the first row's
    # the standard error allowing for residuals correlated over CORRELATION_LAGS neighbouring frames
    sigma_corr_s: float = math.nan

    @property
    def mid_row_s(self) -> float:
        """The middle row's offset, which the fit measures: offset_s + readout_s / 2."""
        return self.offset_s + self.readout_s / 2


class TooLittleRotation(ValueError):
    """The sequence turns too slowly for the shift to show in the visual yaw."""


class _Problem:
    """J(S) over the increments kept (``mask``)."""

    def __init__(self, inc: Increments, t: np.ndarray, G: np.ndarray, t0_ns: int):
        self.a = (inc.t_a - t0_ns).astype(float) * 1e-9
        self.b = (inc.t_b - t0_ns).astype(float) * 1e-9
        self.d = inc.dpsi
        self.dt = self.b - self.a
        self.t, self.G = t, G
        self.mask = np.ones(len(self.d), bool)

    def predicted(self, s: float) -> np.ndarray:
        return np.interp(self.b + s, self.t, self.G) - np.interp(self.a + s, self.t, self.G)

    def residual(self, s: float) -> tuple[np.ndarray, float]:
        """(gyro-minus-visual residuals of every increment, the bias rate fitted on the kept ones) at shift s."""
        r = self.predicted(s) - self.d
        m = self.mask
        bias = float(np.dot(r[m], self.dt[m]) / np.dot(self.dt[m], self.dt[m]))
        return r - bias * self.dt, bias

    def cost(self, s: float) -> float:
        r, _ = self.residual(s)
        return float(np.dot(r[self.mask], r[self.mask]))


def _golden(f, lo: float, hi: float, tol: float) -> float:
    g = (math.sqrt(5.0) - 1.0) / 2.0
    c, d = hi - g * (hi - lo), lo + g * (hi - lo)
    fc, fd = f(c), f(d)
    while hi - lo > tol:
        if fc <= fd:
            hi, d, fd = d, c, fc
            c = hi - g * (hi - lo)
            fc = f(c)
        else:
            lo, c, fc = c, d, fd
            d = lo + g * (hi - lo)
            fd = f(d)
    return 0.5 * (lo + hi)


def _minimise(p: _Problem, search_s: float, step_s: float) -> float:
    grid = np.arange(-search_s, search_s + step_s / 2, step_s)
    costs = np.array([p.cost(float(s)) for s in grid])
    k = int(np.argmin(costs))
    if k in (0, len(grid) - 1):
        raise ValueError(f"the best shift lies on the search range's edge ({grid[k] * 1e3:+.1f} ms): the offset "
                         f"is larger than ±{search_s * 1e3:.0f} ms, or the visual yaw does not follow the gyro; "
                         f"widen --range")
    return _golden(p.cost, float(grid[k] - step_s), float(grid[k] + step_s), REFINE_TOL_S)


def estimate(seq: asl.Sequence, inc: Increments, search_s: float = SEARCH_S, step_s: float = GRID_STEP_S,
             min_turn_rate: float = MIN_TURN_RATE) -> Fit:
    """The shift S (t_imu = t_cam + S) that best matches the visual yaw increments to the gyro's."""
    if not (search_s > 0 and 0 < step_s <= search_s):
        raise ValueError("the search range and step must be > 0, the step at most the range")
    if len(inc.dpsi) < 10:
        raise ValueError(f"{seq.root}: only {len(inc.dpsi)} frames gave a visual yaw change; at least 10 needed "
                         f"({inc.frames} frames: {inc.reasons})")
    t, G = gyro_integral(seq.imu, seq.cam.camera)
    p = _Problem(inc, t, G, int(seq.imu.t_ns[0]))
    peak = float(np.max(np.abs(p.predicted(0.0)) / p.dt))
    if not peak >= min_turn_rate:
        raise TooLittleRotation(
            f"{seq.root}: too little rotation to estimate the time offset: the fastest turn is {peak:.3f} rad/s "
            f"(mean over a frame interval), below {min_turn_rate:g} rad/s; it needs turns of 0.5 rad/s that "
            f"start and stop")
    s = _minimise(p, search_s, step_s)
    r, _ = p.residual(s)
    scale = 1.4826 * float(np.median(np.abs(r - np.median(r))))
    p.mask = np.abs(r) <= OUTLIER_MADS * max(scale, 1e-12)
    s = _minimise(p, search_s, step_s)
    r, bias = p.residual(s)
    return _fit(p, s, r, bias, peak)


def _fit(p: _Problem, s: float, r: np.ndarray, bias: float, peak: float) -> Fit:
    """The Fit at s, with the standard error σ_S = σ_r / √(Σ (∂r/∂S)²) from the residuals' scatter."""
    m = p.mask
    n = int(m.sum())
    h = 1e-4
    slope = (p.predicted(s + h) - p.predicted(s - h)) / (2 * h)  # ∂(predicted)/∂S: the rate's change
    sigma_r = math.sqrt(float(np.dot(r[m], r[m])) / max(n - 2, 1))
    info = float(np.dot(slope[m], slope[m]))
    return Fit(offset_s=s, sigma_s=sigma_r / math.sqrt(info) if info > 0 else math.inf, bias=bias,
               rms=math.sqrt(float(np.mean(r[m] ** 2))), used=n, dropped=int((~m).sum()), peak_rate=peak,
               sigma_corr_s=_correlated_sigma(slope[m] * r[m], info))


def _correlated_sigma(score: np.ndarray, info: float) -> float:
    """Newey-West standard error of S: √(Σ_l w_l Σ_i u_i u_{i+l}) / Σ g², u = g·r the increments' scores
    (g = ∂predicted/∂S), w_0 = 1 and w_l = 2 (1 − l / (L + 1)) for l = 1..L. Equal to σ_S's white-noise
    form, up to the scatter's estimate, when the residuals are independent."""
    if not info > 0:
        return math.inf
    var = float(np.dot(score, score))
    for lag in range(1, CORRELATION_LAGS + 1):
        var += 2.0 * (1.0 - lag / (CORRELATION_LAGS + 1)) * float(np.dot(score[:-lag], score[lag:]))
    return math.sqrt(max(var, 0.0)) / info


def calibrate(seq_path, search_s: float = SEARCH_S, backend: str = "c", min_turn_rate: float = MIN_TURN_RATE,
              decode_threads: int = 2, readout_s: float | None = None) -> tuple[Fit, Increments, asl.Sequence]:
    """Read the sequence, run the visual yaw and fit the shift. With a rolling shutter's readout
    (``readout_s``, else the cam0 sensor.yaml's line_delay x rows: :func:`resolve_readout`), the Fit's offset
    is the first row's (the stamp's), the fitted middle row's less readout / 2: the offset on top of the
    readout, the one a run given the same readout needs."""
    seq = asl.read_sequence(seq_path, groundtruth=False)
    if seq.cam is None:
        raise ValueError(f"{seq_path}: no mav0/cam0: nothing to calibrate against the IMU")
    readout, _ = resolve_readout(seq.cam, readout_s)
    inc = visual_increments(seq, backend, decode_threads)
    fit = estimate(seq, inc, search_s, GRID_STEP_S, min_turn_rate)
    return replace(fit, offset_s=fit.offset_s - readout / 2, readout_s=readout), inc, seq


# ------------------------------------------------------------------------------------------ CLI

def register(subparsers) -> None:
    p = subparsers.add_parser(
        "calibrate-time", help="estimate the camera-IMU time offset (Kalibr's timeshift_cam_imu) of a sequence",
        description="Estimate S in t_imu = t_cam + S from the paper-mode visual yaw and the gyro; needs turns "
                    "of 0.5 rad/s that start and stop. The last line reads "
                    "'timeshift_cam_imu: <seconds>'.")
    p.add_argument("sequence", help="ASL/EuRoC folder (containing mav0/ with imu0 and cam0)")
    p.add_argument("--range", type=float, default=SEARCH_S, metavar="S",
                   help="search the offset in [-S, +S] seconds (default %(default)s)")
    p.add_argument("--visual-backend", choices=("c", "python"), default="c",
                   help="the paper-mode visual yaw's implementation (default c, fast)")
    readout = p.add_mutually_exclusive_group()
    readout.add_argument("--readout", type=float, default=None, metavar="S",
                         help="s, a rolling shutter's readout, first row to last; the result is then the stamp's "
                              "(first row's) offset, on top of the readout: the fitted middle row's less S/2 "
                              "(default: the cam0 sensor.yaml's line_delay x rows, else 0: a global shutter)")
    readout.add_argument("--readout-ms", type=float, default=None, metavar="MS", help="--readout in ms")
    p.add_argument("--min-turn-rate", type=float, default=MIN_TURN_RATE, metavar="RAD_S",
                   help="refuse a sequence whose fastest turn is slower (rad/s, default %(default)s)")
    p.set_defaults(func=_main)


def _main(args) -> int:
    readout = args.readout if args.readout_ms is None else args.readout_ms * 1e-3
    fit, inc, seq = calibrate(args.sequence, args.range, args.visual_backend, args.min_turn_rate,
                              readout_s=readout)
    stated = seq.cam.timeshift_cam_imu
    print(f"hoverfuse calibrate-time: {inc.frames} frames, {fit.used} visual yaw changes fitted "
          f"({fit.dropped} outliers dropped), fastest turn {fit.peak_rate:.2f} rad/s, search ±{args.range * 1e3:.0f} ms",
          file=sys.stderr)
    print(f"hoverfuse calibrate-time: residual rms {fit.rms:.2e} rad, gyro-minus-visual rate {fit.bias:+.2e} "
          f"rad/s, standard error {fit.sigma_s * 1e3:.3f} ms ({fit.sigma_corr_s * 1e3:.3f} ms allowing for errors "
          f"correlated over {CORRELATION_LAGS} frames)"
          + (f"; sensor.yaml states {stated:.6f} s" if stated is not None else ""), file=sys.stderr)
    source = resolve_readout(seq.cam, readout)[1]
    if fit.readout_s > 0:
        print(f"hoverfuse calibrate-time: rolling shutter, readout {fit.readout_s * 1e3:g} ms ({source}): the "
              f"result is the stamp's (first row's) offset, on top of the readout: the middle row's fitted "
              f"{fit.mid_row_s:.6f} s less half the readout", file=sys.stderr)
    else:
        print(f"hoverfuse calibrate-time: global shutter (readout {source}): the result is the frames' "
              f"offset", file=sys.stderr)
    print(f"timeshift_cam_imu: {fit.offset_s:.6f}")
    return 0
