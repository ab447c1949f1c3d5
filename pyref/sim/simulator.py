"""``hoverfuse simulate``: a synthetic hoveringDown-like flight written as an ASL/EuRoC folder.

OUT/mav0/{imu0, cam0, state_groundtruth_estimate0}, OUT/truth/imu_biases.csv (the true sensor biases per
IMU sample) and OUT/simulation.yaml (what was simulated).

- Motion: ``trajectory.make_trajectory`` (smooth analytic profiles, see there for the scenarios).
- IMU (200 Hz): the gyro sample stamped t_k is the constant body rate over the interval that ENDS
  at t_k (as a real IMU averages over its last period, and as ``pipeline`` integrates: predict from
  t_{k−1} to t_k with sample k): ω_k = Log(q_{k−1}⁻¹ ⊗ q_k)/Δt, so q_k = q_{k−1} ⊗ Exp(ω_k Δt) exactly;
  plus bias (initial value + random walk) and white noise. Accel = R_WBᵀ(a_W + g e_z) at t_k + bias + noise.
  The true biases are written to the ground truth's b_w / b_a columns, and per IMU sample to
  OUT/truth/imu_biases.csv (``truth.py``), beside mav0/, for scoring bias estimates.
- Camera (20 Hz, every 10th IMU timestamp, stamped at mid-exposure): downward-looking, rendered with
  ``render.render_floor``; then blur σ 0.5 px, slow gain drift (±5 %), noise σ 2 grey levels, uint8 PNG.
  The fast-yaw scenario averages sub-frame renders over a 5 ms exposure (motion blur; up to 5, as
  many as the motion during the exposure needs, so hovering frames still cost one render).
- Conditions of a real flight (docs/simulator.md): propeller vibration on the IMU (``vibration.py``),
  a rolling shutter (row r seen at the frame stamp + r · readout / height, rendered per band of rows; the
  per-row time goes into cam0/sensor.yaml as Kalibr's ``line_delay``, as a calibrated camera states it),
  exposure blur, climbs, fast turns and tilts; the scenarios vibration, flight and aggressive set them,
  and --vibration, --rolling-shutter-ms and --exposure-ms set each on any scenario. The ground truth
  stays the true motion.
- Camera–IMU time offset (--cam-time-offset S, Kalibr's t_imu = t_cam + S): the frame rendered at the true
  (IMU-clock) time t is stamped t − S; the truth S goes into OUT/truth/cam_time_offset.yaml and
  simulation.yaml, never into cam0/sensor.yaml (the run must not know it). 0, the default, writes the files
  of a run without the option.
Everything random comes from ``seed``, so the same arguments give byte-identical files.
"""
from __future__ import annotations

import argparse
import os
import shutil
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import yaml

from hoverfuse.pyref import output_folder
from hoverfuse.pyref.datasets import asl
from hoverfuse.pyref.reference import quaternion as quat
from hoverfuse.pyref.vision.camera import CameraModel
from hoverfuse.pyref.sim import truth
from hoverfuse.pyref.sim import vibration as vibration_model
from hoverfuse.pyref.sim.vibration import Vibration
from hoverfuse.pyref.sim.trajectory import G, NOMINAL_DURATION, SCENARIOS, Trajectory, body_rates, make_trajectory, quat_log, specific_force

# Seeds for the condition scenarios: tune on these, and evaluate on the held-out ones, which no tuning,
# threshold or default may look at (docs/simulator.md).
TUNING_SEEDS = (0, 1, 2)
HELD_OUT_SEEDS = (10, 11, 12, 13, 14)

T0_NS = 1_600_000_000_000_000_000  # first IMU timestamp (EuRoC-like epoch ns; exercises int64 handling)

# Scenario defaults; explicit arguments override them.
SCENARIO_DEFAULTS = {
    "hover": {"texture": "brick", "exposure_ms": 0.0},
    "fast-yaw": {"texture": "brick", "exposure_ms": 5.0},
    "low-texture": {"texture": "tiles", "exposure_ms": 0.0},
    "spin": {"texture": "brick", "exposure_ms": 0.0},
    # the conditions of a real flight (docs/simulator.md)
    "vibration": {"texture": "brick", "exposure_ms": 0.0, "vibration": 2.0},
    "flight": {"texture": "brick", "exposure_ms": 8.0, "rolling_shutter_ms": 24.0, "vibration": 2.0,
               "duration_s": 60.0, "max_subframes": 9},
    "aggressive": {"texture": "brick", "exposure_ms": 8.0, "rolling_shutter_ms": 24.0, "vibration": 2.0,
                   "duration_s": 60.0, "max_subframes": 9},
}

# EuRoC cam0 (752x480) intrinsics, no distortion
EUROC_K = {"width": 752, "height": 480, "fu": 458.654, "fv": 457.296, "cu": 367.215, "cv": 248.375}
R_BS_DOWN = np.diag([1.0, -1.0, -1.0])  # camera x = body x, y = body −y, optical axis = body −z
T_BS_LEVER = np.array([0.02, 0.0, -0.03])
TEXTURE_SIZE_M = 1.0  # the 512-texel textures span ~1 m of floor
# Huffman-only deflate (noisy frames gain nothing from LZ matching) and the "up" row filter (no
# per-row filter search): ~2x faster than the defaults and ~10 % smaller files
PNG_FLAGS = [cv2.IMWRITE_PNG_COMPRESSION, 1, cv2.IMWRITE_PNG_STRATEGY, cv2.IMWRITE_PNG_STRATEGY_HUFFMAN_ONLY]
if hasattr(cv2, "IMWRITE_PNG_FILTER"):  # OpenCV >= 4.10
    PNG_FLAGS += [cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_UP]


@dataclass(frozen=True)
class ImuNoise:
    """ADIS16448 / EuRoC densities; biases chosen so IMU-only yaw drifts a few tenths of a rad in 106 s."""
    gyroscope_noise_density: float = 1.6968e-4   # rad/s/√Hz
    gyroscope_random_walk: float = 1.9393e-5     # rad/s²/√Hz
    accelerometer_noise_density: float = 2.0e-3  # m/s²/√Hz
    accelerometer_random_walk: float = 3.0e-3    # m/s³/√Hz
    gyro_bias_sigma: float = 2.0e-3              # rad/s, initial x/y bias std
    gyro_bias_z: tuple[float, float] = (2.0e-3, 3.5e-3)  # rad/s, |initial z bias| ~ U(lo, hi), random sign
    accel_bias_sigma: float = 0.03               # m/s², initial bias std per axis


@dataclass
class ImuSimulation:
    t_ns: np.ndarray
    gyro: np.ndarray        # measured
    accel: np.ndarray
    omega: np.ndarray       # true body rates, row k over (t_{k-1}, t_k]
    force: np.ndarray       # true specific force
    gyro_bias: np.ndarray   # (N, 3) true biases
    accel_bias: np.ndarray
    position: np.ndarray    # ground truth at t_ns
    velocity: np.ndarray
    q: np.ndarray
    vibration_accel: np.ndarray | None = None  # (N, 3) the vibration inside accel/gyro, None without
    vibration_gyro: np.ndarray | None = None


def imu_timestamps(duration: float, rate_hz: float, t0_ns: int = T0_NS) -> np.ndarray:
    n = int(round(duration * rate_hz))
    return t0_ns + np.round(np.arange(n) * (1e9 / rate_hz)).astype(np.int64)


def synthesize_imu(traj: Trajectory, t_ns: np.ndarray, rng: np.random.Generator,
                   noise: ImuNoise = ImuNoise(), t0_ns: int = T0_NS, vibration: Vibration | None = None,
                   vibration_rng: np.random.Generator | None = None) -> ImuSimulation:
    """True and measured IMU samples along ``traj`` at ``t_ns`` (trajectory time 0 = ``t0_ns``).

    ``vibration``: propeller vibration added to both sensors (``vibration.py``), drawn from
    ``vibration_rng`` (its own stream: the other draws, and so a run without vibration, do not change).
    """
    t_ns = np.asarray(t_ns, dtype=np.int64)
    step = int(t_ns[1] - t_ns[0]) if len(t_ns) > 1 else 5_000_000
    t_ext = np.insert(t_ns, 0, t_ns[0] - step)  # one earlier pose: sample 0 has a preceding interval too
    t_s = (t_ext - t0_ns).astype(float) * 1e-9
    q = traj.quaternion(t_s)
    omega = body_rates(t_ext, q)  # row k: the interval (t_{k-1}, t_k]
    q, t_s = q[1:], t_s[1:]
    force = specific_force(q, traj.acceleration(t_s), G)

    n = len(t_ns)
    dt = np.diff(t_ext).astype(float) * 1e-9
    rate = 1.0 / float(np.mean(dt))
    bg0 = np.array([*rng.normal(0.0, noise.gyro_bias_sigma, 2),
                    rng.choice([-1.0, 1.0]) * rng.uniform(*noise.gyro_bias_z)])
    ba0 = rng.normal(0.0, noise.accel_bias_sigma, 3)
    # bias random walk: b_{k+1} = b_k + σ_rw √Δt ξ_k
    def walk(b0, sigma):
        steps = sigma * np.sqrt(dt[1:, None]) * rng.standard_normal((n - 1, 3))
        return b0 + np.vstack([np.zeros((1, 3)), np.cumsum(steps, axis=0)])
    bg = walk(bg0, noise.gyroscope_random_walk)
    ba = walk(ba0, noise.accelerometer_random_walk)
    # white noise: per-sample std = density · √rate
    gyro = omega + bg + noise.gyroscope_noise_density * np.sqrt(rate) * rng.standard_normal((n, 3))
    accel = force + ba + noise.accelerometer_noise_density * np.sqrt(rate) * rng.standard_normal((n, 3))
    sim = ImuSimulation(t_ns=t_ns, gyro=gyro, accel=accel, omega=omega, force=force, gyro_bias=bg,
                        accel_bias=ba, position=traj.position(t_s), velocity=traj.velocity(t_s), q=q)
    if vibration is not None:
        va, vg = vibration_model.synthesize(vibration, traj.acceleration, t_s, vibration_rng)
        sim.accel, sim.gyro, sim.vibration_accel, sim.vibration_gyro = accel + va, gyro + vg, va, vg
    return sim


def camera_model(width: int = 752, height: int = 480, roll_deg: float = 0.0, rate_hz: float = 20.0) -> CameraModel:
    """EuRoC intrinsics (scaled for another resolution: same lens, other pixel pitch), looking down.

    ``roll_deg`` turns the camera about its optical axis: R_BS = diag(1, −1, −1) · Rz(roll).
    """
    sx, sy = width / EUROC_K["width"], height / EUROC_K["height"]
    c, s = np.cos(np.radians(roll_deg)), np.sin(np.radians(roll_deg))
    T = np.eye(4)
    T[:3, :3] = R_BS_DOWN @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    T[:3, 3] = T_BS_LEVER
    return CameraModel(width=int(width), height=int(height), fu=EUROC_K["fu"] * sx, fv=EUROC_K["fv"] * sy,
                       cu=EUROC_K["cu"] * sx, cv=EUROC_K["cv"] * sy, T_BS=T, rate_hz=float(rate_hz))


@dataclass(frozen=True)
class ImageEffects:
    blur_sigma_px: float = 0.5
    gain_amplitude: float = 0.05
    noise_sigma: float = 2.0      # grey levels
    exposure_s: float = 0.0       # > 0: average up to ``subframes`` renders over the exposure (motion blur)
    subframes: int = 5
    subframe_step_px: float = 0.5  # sub-frames so the image moves ≤ this between them (1 if it moves less)
    rolling_shutter_s: float = 0.0  # > 0: readout time; row r is exposed around t + r · readout / height
    row_step_px: float = 0.25      # rolling shutter: row bands so the image moves ≤ this across a band


class FrameRenderer:
    """Renders frame i at time t (s, trajectory time); deterministic per (seed, i)."""

    def __init__(self, traj: Trajectory, camera: CameraModel, texture: np.ndarray, metres_per_texel: float,
                 effects: ImageEffects, seed: int, render_floor):
        self.traj, self.camera, self.texture, self.mpt = traj, camera, texture, metres_per_texel
        self.fx, self.seed, self.render_floor = effects, seed, render_floor
        phase = np.random.default_rng([seed, 3]).uniform(0, 2 * np.pi, 2)
        # slow gain drift, |gain − 1| ≤ amplitude (periods ~48 s and ~15 s)
        self.gain = lambda t: 1.0 + effects.gain_amplitude * (0.6 * np.sin(2 * np.pi * 0.021 * t + phase[0])
                                                              + 0.4 * np.sin(2 * np.pi * 0.067 * t + phase[1]))

    def subframes(self, t: float) -> int:
        """Renders to average for the frame at t: enough that the image moves ≤ subframe_step_px between
        them (rotation angle × focal length bounds the pixel motion), so slow frames cost one render."""
        fx = self.fx
        if not (fx.exposure_s > 0 and fx.subframes > 1):
            return 1
        t = t + fx.rolling_shutter_s / 2  # the middle row's exposure (t itself without rolling shutter)
        motion_px = self.motion_px(t - fx.exposure_s / 2, t + fx.exposure_s / 2)
        if motion_px < fx.subframe_step_px:
            return 1  # blur below the step is invisible
        return int(min(fx.subframes, 1 + np.ceil(motion_px / fx.subframe_step_px)))

    def motion_px(self, ta: float, tb: float) -> float:
        """Bound on how far the image moves from ta to tb (px): the rotation angle × the focal length,
        plus the translation seen from ≥ 0.5 m."""
        qa, qb = self.traj.quaternion(ta), self.traj.quaternion(tb)
        angle = float(np.linalg.norm(quat_log(quat.multiply(quat.conjugate(qa), qb))))
        shift = float(np.linalg.norm(self.traj.position(tb) - self.traj.position(ta)))
        focal = max(self.camera.fu, self.camera.fv, 0.5 * np.hypot(self.camera.width, self.camera.height))
        return angle * focal + shift * self.camera.fu / 0.5  # translation seen from ≥ 0.5 m

    def band_rows(self, t: float) -> int:
        """Rolling shutter: rows per band, so the image moves ≤ row_step_px across a band (each band is
        rendered at its middle row's time: the geometric error is ≤ row_step_px / 2)."""
        height, readout = self.camera.height, self.fx.rolling_shutter_s
        per_row = self.motion_px(t, t + readout) / height
        if per_row * height <= self.fx.row_step_px:
            return height  # too little motion: one render at the middle row's time
        return int(max(1, np.floor(self.fx.row_step_px / per_row)))

    def _pose(self, t):
        """Camera pose(s) (R_WC, p_WC) at time(s) t."""
        R_WB = quat.to_rotation_matrix(self.traj.quaternion(t))
        p_WB = self.traj.position(t)
        R_WC = R_WB @ self.camera.R_BS
        p_WC = p_WB + R_WB @ self.camera.T_BS[:3, 3]
        return R_WC, p_WC

    def _render_at(self, t: float) -> np.ndarray:
        if self.fx.rolling_shutter_s > 0:
            return self._render_rolling(t)
        R_WC, p_WC = self._pose(t)
        return self.render_floor(self.texture, self.camera, R_WC, p_WC, self.mpt, supersample=2)

    def _render_rolling(self, t: float) -> np.ndarray:
        """Row r seen at t + r · line_time (line_time = readout / height, sensor.yaml's line_delay), rendered
        per band of rows."""
        height = self.camera.height
        line_time = line_delay(self.fx, self.camera)
        band = self.band_rows(t)
        starts = np.arange(0, height, band)
        ends = np.minimum(starts + band, height)
        times = t + 0.5 * (starts + ends - 1) * line_time
        R_WC, p_WC = self._pose(times)
        if len(starts) == 1:
            return self.render_floor(self.texture, self.camera, R_WC[0], p_WC[0], self.mpt, supersample=2)
        out = np.empty((height, self.camera.width), np.float32)
        for r0, r1, R, p in zip(starts, ends, R_WC, p_WC):
            out[r0:r1] = self.render_floor(self.texture, self.camera, R, p, self.mpt, supersample=2,
                                           rows=(int(r0), int(r1)))
        return out

    def __call__(self, i: int, t: float) -> np.ndarray:
        fx = self.fx
        n = self.subframes(t)
        if n > 1:
            offsets = (np.arange(n) / (n - 1) - 0.5) * fx.exposure_s
            img = sum(self._render_at(t + dt) for dt in offsets) / np.float32(n)
        else:
            img = self._render_at(t)
        img = np.asarray(img, dtype=np.float32)
        if fx.blur_sigma_px > 0:
            img = cv2.GaussianBlur(img, (0, 0), fx.blur_sigma_px)
        img = img * np.float32(self.gain(t))
        if fx.noise_sigma > 0:
            # OpenCV's generator is ~8x faster than numpy's here; its state is per thread, so seeding it
            # per frame keeps the output independent of which worker thread renders which frame
            cv2.setRNGSeed(int(np.random.SeedSequence([self.seed, 2, i]).generate_state(1)[0] & 0x7FFFFFFF))
            noise = np.empty_like(img)
            cv2.randn(noise, 0.0, float(fx.noise_sigma))
            img += noise
        return np.clip(np.rint(img), 0, 255).astype(np.uint8)


def line_delay(effects: ImageEffects, camera: CameraModel) -> float | None:
    """cam0/sensor.yaml's line_delay (Kalibr's rolling-shutter key, s per row): the renderer's line time,
    readout / height, with which row r is seen at the stamp + r · line_delay; None (not written) for a global
    shutter, so those sensor.yaml files stay as they were."""
    return effects.rolling_shutter_s / camera.height if effects.rolling_shutter_s > 0 else None


def _load_render():
    from hoverfuse.pyref.sim import render  # a separate module: rendering needs only OpenCV
    return render


def simulate(out_dir, duration: float | None = None, seed: int = 0, texture: str | os.PathLike | None = None,
             scenario: str = "hover", imu_rate: float = 200.0, cam_rate: float = 20.0, width: int = 752,
             height: int = 480, camera_roll_deg: float = 0.0, exposure_ms: float | None = None,
             noise: ImuNoise = ImuNoise(), overwrite: bool = False, workers: int | None = None,
             vibration: Vibration | float | None = None, rolling_shutter_ms: float | None = None,
             cam_time_offset: float = 0.0) -> Path:
    """Simulate a flight into ``out_dir`` (an ASL sequence root) and return it.

    ``duration``, ``texture``, ``exposure_ms``, ``vibration`` and ``rolling_shutter_ms`` default to the
    scenario's (SCENARIO_DEFAULTS; duration: 106 s, or the scenario's ``duration_s``).
    ``vibration``: a ``Vibration``, or its accel RMS in m/s² (the default spectrum scaled; 0 = none).
    ``cam_time_offset``: S in s (t_imu = t_cam + S): frames rendered at t are stamped t − S.
    An existing ``out_dir/mav0`` is an error unless ``overwrite`` (which deletes it first).
    """
    defaults = SCENARIO_DEFAULTS.get(scenario, {})
    duration = float(defaults.get("duration_s", NOMINAL_DURATION) if duration is None else duration)
    every = _check_arguments(scenario, duration, imu_rate, cam_rate)
    shift_ns = truth.offset_ns(cam_time_offset)
    texture = defaults["texture"] if texture is None else texture
    exposure_ms = defaults["exposure_ms"] if exposure_ms is None else float(exposure_ms)
    vibration = _vibration(defaults.get("vibration") if vibration is None else vibration)
    effects = _effects(defaults, exposure_ms, rolling_shutter_ms)
    out = _prepare_output(Path(out_dir), overwrite)

    motion_rng, imu_rng = (np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(2))
    traj = make_trajectory(scenario, duration, motion_rng)
    t_ns = imu_timestamps(duration, imu_rate)
    if len(t_ns) < 2:
        raise ValueError("duration too short for two IMU samples")
    sim = synthesize_imu(traj, t_ns, imu_rng, noise, vibration=vibration,
                         vibration_rng=np.random.default_rng([seed, 5]))
    _write_imu_and_truth(out, sim, imu_rate, noise)
    mpt = _render_frames(out, traj, t_ns[::every], texture, width, height, camera_roll_deg, cam_rate,
                         effects, seed, workers, shift_ns)
    meta = {
        "generator": "hoverfuse simulate", "scenario": scenario, "seed": int(seed), "duration_s": float(duration),
        "imu_rate_hz": float(imu_rate), "cam_rate_hz": float(cam_rate), "t0_ns": T0_NS,
        "texture": str(texture), "metres_per_texel": float(mpt), "camera_roll_deg": float(camera_roll_deg),
        "exposure_ms": float(exposure_ms), "gravity": G,
        "initial_gyro_bias": [float(v) for v in sim.gyro_bias[0]],
        "initial_accel_bias": [float(v) for v in sim.accel_bias[0]],
        "yaw_segments": [{"t_start": s.t_start, "t_end": s.t_end, "rate": s.rate, "corner": s.corner}
                         for s in traj.yaw_segments],
        "images": {"blur_sigma_px": effects.blur_sigma_px, "gain_amplitude": effects.gain_amplitude,
                   "noise_sigma": effects.noise_sigma, "max_subframes": effects.subframes,
                   "subframe_step_px": effects.subframe_step_px},
    }
    _add_conditions(meta, traj, vibration, effects)
    if shift_ns:
        meta["cam_time_offset_s"] = shift_ns * 1e-9  # the truth; cam0/sensor.yaml does not state it
        truth.write_time_offset(out, shift_ns * 1e-9)
    (out / "simulation.yaml").write_text(yaml.safe_dump(meta, sort_keys=False), encoding="utf-8")
    return out


def _effects(defaults: dict, exposure_ms: float, rolling_shutter_ms: float | None) -> ImageEffects:
    rs_ms = defaults.get("rolling_shutter_ms", 0.0) if rolling_shutter_ms is None else float(rolling_shutter_ms)
    if not (rs_ms >= 0 and exposure_ms >= 0):
        raise ValueError("exposure_ms and rolling_shutter_ms must be >= 0")
    return ImageEffects(exposure_s=exposure_ms * 1e-3, rolling_shutter_s=rs_ms * 1e-3,
                        subframes=int(defaults.get("max_subframes", ImageEffects.subframes)))


def _add_conditions(meta: dict, traj: Trajectory, vibration: Vibration | None, effects: ImageEffects) -> None:
    """The conditions a run has beyond the original scenarios' (only then: their files stay as they were)."""
    if effects.rolling_shutter_s > 0:
        meta["images"].update(rolling_shutter_ms=effects.rolling_shutter_s * 1e3, row_step_px=effects.row_step_px,
                              row_time="frame stamp + row * rolling_shutter_ms / height")
    if vibration is not None:
        meta["vibration"] = vibration.as_dict()
    if traj.climbs:
        meta["climbs"] = [{"t_start": c.t_start, "t_end": c.t_end, "height_change": c.delta} for c in traj.climbs]


def _vibration(v) -> Vibration | None:
    """None (no vibration) for None or an amplitude of 0; a number scales the default spectrum."""
    if v is None or isinstance(v, Vibration):
        return v
    if not float(v) >= 0:
        raise ValueError(f"vibration amplitude must be >= 0 m/s² (got {v})")
    return Vibration().scaled(float(v)) if float(v) > 0 else None


def _check_arguments(scenario: str, duration: float, imu_rate: float, cam_rate: float) -> int:
    """Validate the run's shape; returns the number of IMU samples per frame."""
    if scenario not in SCENARIOS:
        raise ValueError(f"unknown scenario '{scenario}' (one of: {', '.join(SCENARIOS)})")
    if not duration > 0 or not imu_rate > 0 or not cam_rate > 0:
        raise ValueError("duration, imu_rate and cam_rate must be > 0")
    every = imu_rate / cam_rate
    if abs(every - round(every)) > 1e-9 or round(every) < 1:
        raise ValueError(f"imu_rate / cam_rate must be a whole number (got {every:g}): frames sit on the IMU grid")
    return int(round(every))


def _prepare_output(out: Path, overwrite: bool) -> Path:
    for sub in ("mav0", truth.FOLDER):
        if (out / sub).exists():
            if not overwrite:
                raise ValueError(f"{out / sub} already exists (use --overwrite to replace it)")
            shutil.rmtree(out / sub)
    out.mkdir(parents=True, exist_ok=True)
    return out


def _write_imu_and_truth(out: Path, sim: ImuSimulation, imu_rate: float, noise: ImuNoise) -> None:
    """mav0/imu0 (with its sensor.yaml), the ground truth, and truth/ (the true biases per IMU sample)."""
    sensor = asl.ImuSensor(rate_hz=float(imu_rate), gyroscope_noise_density=noise.gyroscope_noise_density,
                           gyroscope_random_walk=noise.gyroscope_random_walk,
                           accelerometer_noise_density=noise.accelerometer_noise_density,
                           accelerometer_random_walk=noise.accelerometer_random_walk)
    asl.write_imu(out, asl.ImuData(t_ns=sim.t_ns, gyro=sim.gyro, accel=sim.accel, sensor=sensor))
    asl.write_groundtruth(out, asl.GroundTruth(t_ns=sim.t_ns, position=sim.position, q=sim.q, velocity=sim.velocity,
                                               gyro_bias=sim.gyro_bias, accel_bias=sim.accel_bias))
    truth.write_biases(out, sim.t_ns, sim.gyro_bias, sim.accel_bias)


def _render_frames(out: Path, traj: Trajectory, cam_t: np.ndarray, texture, width: int, height: int,
                   camera_roll_deg: float, cam_rate: float, effects: ImageEffects, seed: int, workers: int | None,
                   shift_ns: int = 0):
    """mav0/cam0: one PNG per frame time, rendered on up to 4 threads; returns the metres per texel.

    ``cam_t``: the true (IMU-clock) times the frames are rendered at; they are stamped ``cam_t − shift_ns``."""
    render = _load_render()
    camera = camera_model(width, height, camera_roll_deg, cam_rate)
    mpt = TEXTURE_SIZE_M / 512.0
    tex = render.load_texture(texture, mpt)  # (only the procedural "tiles" uses mpt)
    if str(texture) not in render.NAMED_TEXTURES:
        mpt = TEXTURE_SIZE_M / max(tex.shape)  # an image file also spans ~1 m
    stamps = cam_t - np.int64(shift_ns)
    names = [f"{int(t)}.png" for t in stamps]
    cam_dir = asl.write_camera_index(out, stamps, names, camera, {"line_delay": line_delay(effects, camera)})
    renderer = FrameRenderer(traj, camera, tex, mpt, effects, seed, render.render_floor)

    def one(i: int) -> None:
        img = renderer(i, float(cam_t[i] - T0_NS) * 1e-9)
        if not cv2.imwrite(str(cam_dir / "data" / names[i]), img, PNG_FLAGS):
            raise OSError(f"cannot write {cam_dir / 'data' / names[i]}")

    one(0)  # first frame alone: fills the renderer's texture caches before threads share them
    n_workers = workers or min(4, os.cpu_count() or 1)
    with ThreadPoolExecutor(max_workers=n_workers) as pool:
        list(pool.map(one, range(1, len(cam_t))))
    return mpt


# ------------------------------------------------------------------------------------------- CLI

def register(subparsers) -> None:
    p = subparsers.add_parser("simulate", help="write a synthetic hovering flight as an ASL/EuRoC folder",
                              description=__doc__.splitlines()[0])
    p.add_argument("out", metavar="OUT", help="sequence folder to create (gets OUT/mav0/...)")
    p.add_argument("--duration", type=float, default=None,
                   help="seconds (default: 106, like hoveringDown; 60 for flight and aggressive)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--scenario", choices=SCENARIOS, default="hover")
    p.add_argument("--texture", default=None, metavar="NAME|PATH",
                   help="brick, grass, gravel, tiles or an image file (default: the scenario's)")
    p.add_argument("--imu-rate", type=float, default=200.0, help="Hz")
    p.add_argument("--cam-rate", type=float, default=20.0, help="Hz (must divide the IMU rate)")
    p.add_argument("--width", type=int, default=752)
    p.add_argument("--height", type=int, default=480)
    p.add_argument("--camera-roll-deg", type=float, default=0.0, help="camera rotation about its optical axis")
    p.add_argument("--exposure-ms", type=float, default=None,
                   help="motion-blur exposure (default: 5 for fast-yaw, else 0 = none)")
    p.add_argument("--vibration", type=float, default=None, metavar="AMPL",
                   help="propeller vibration, accel RMS per axis in m/s² (gyro 0.015 rad/s per m/s²; "
                        "0 = none; default: the scenario's)")
    p.add_argument("--rolling-shutter-ms", type=float, default=None, metavar="MS",
                   help="readout time first to last row; row r is seen at stamp + r·MS/height "
                        "(default: 24 for flight and aggressive, else 0 = global shutter)")
    p.add_argument("--cam-time-offset", type=float, default=0.0, metavar="S",
                   help="camera-IMU time offset in s, Kalibr's t_imu = t_cam + S: the frame seen at t is stamped "
                        "t - S; recorded in OUT/truth/cam_time_offset.yaml, not in cam0/sensor.yaml (default 0)")
    output_folder.add_overwrite_argument(p, "simulate")
    p.set_defaults(func=_run)


def _simulated(entry: Path) -> bool:
    """An entry of OUT that simulate writes (--overwrite replaces it)."""
    return entry.name in ("mav0", truth.FOLDER, "simulation.yaml")


def _run(args: argparse.Namespace) -> int:
    start = time.perf_counter()
    with output_folder.building(args.out, args.overwrite, "simulate", _simulated) as tmp:
        simulate(tmp, duration=args.duration, seed=args.seed, texture=args.texture, scenario=args.scenario,
                 imu_rate=args.imu_rate, cam_rate=args.cam_rate, width=args.width, height=args.height,
                 camera_roll_deg=args.camera_roll_deg, exposure_ms=args.exposure_ms,
                 vibration=args.vibration, rolling_shutter_ms=args.rolling_shutter_ms,
                 cam_time_offset=args.cam_time_offset)
    out = Path(args.out)
    seq = asl.read_sequence(out)
    print(f"hoverfuse simulate: {args.scenario}, {len(seq.imu.t_ns)} IMU samples, {len(seq.cam.t_ns)} frames "
          f"-> {out} ({time.perf_counter() - start:.1f} s)")
    return 0
