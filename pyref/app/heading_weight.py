"""How the visual yaw is weighted in a bias model's heading update: its σ matched to the error structure of
each visual mode (docs/bias_filter.md, "Hover").

Improved mode: the σ of a frame is sqrt(key_var + σ_fit² + σ_model²) (pyref/vision/keyframe.py). Per frame it
is about right, but most of it is the *same* error for every frame of a keyframe (the chain's variance,
and a registration error that drifts slowly within a key), so the filter, taking each heading as
independent, would count it n times. The standard remedy for a measurement with correlated noise: count
one independent measurement per correlation time T_c, i.e. inflate σ by √(T_c · frame rate). T_c = 0.5 s
is measured (`bench/bias_filter.py --pipeline`): the fused yaw max is lowest at ≥ 99 % inside ±3σ; 0.25 s
leaves the fast-yaw scenario's yaw at 96 %, 1 s raises the max error on all four.

Paper mode: the yaw is accumulated frame to frame, so its error is a random walk (white steps of ~1e-4 rad
a frame on the simulator): no averaging removes it. It is worth more than the gyro only at the frequencies
where its error spectrum q_v/ω² lies below the gyro's, q_g/ω² + q_b/ω⁴ (angle random walk and bias random
walk): below ω_c = sqrt(q_b / (q_v − q_g)). A white heading of variance R every Δ gives the (yaw, bias)
filter the natural frequency (q_b / (R Δ))^¼; equating it to ω_c gives σ = (q_v − q_g) / sqrt(q_b Δ).

Only the bias models: the paper's 4-state filter has no gyro-bias state, so its process noise carries the
bias drift (0.02 rad/s: ~1 mrad of yaw per 50 ms frame interval, above the visual σ) and it forgets each
heading within a frame or two; it never averages a key's frames, and inflating its σ only makes its yaw
follow the gyro's bias (measured: the low-texture fused yaw max 0.0045 -> 0.0124 rad).
"""
from __future__ import annotations

import math

import numpy as np


def frame_interval_s(frame_t_ns) -> float:
    """The median frame interval in s; NaN with fewer than two frames or no positive interval."""
    t = np.asarray(frame_t_ns, dtype=np.int64)
    if len(t) < 2:
        return math.nan
    interval_s = float(np.median(np.diff(t))) * 1e-9
    return interval_s if interval_s > 0 else math.nan


def visual_sigma_scale(frame_t_ns, correlation_s: float) -> float:
    """√(frames per correlation time), at least 1; 1 with fewer than two frames (no rate to measure)."""
    interval_s = frame_interval_s(frame_t_ns)
    if not interval_s > 0 or correlation_s <= 0:
        return 1.0
    return math.sqrt(max(1.0, correlation_s / interval_s))


def sigma_scale_for(model: str, frame_t_ns, correlation_s: float) -> float:
    """The pipeline's scale of a --model: visual_sigma_scale for the bias models, 1 for the paper filter."""
    return 1.0 if model == "paper" else visual_sigma_scale(frame_t_ns, correlation_s)


def random_walk_sigma(frame_t_ns, step_sigma: float, gyro_noise_density: float, gyro_random_walk: float) -> float:
    """σ = (q_v − q_g) / sqrt(q_b Δ) of a heading whose error random-walks by ``step_sigma`` a frame
    (q_v = step²/Δ, q_g = density², q_b = bias walk²); NaN when there is no crossover (no step, no bias
    walk, no frame rate, or a visual walk no worse than the gyro's: then the heading σ stands)."""
    interval_s = frame_interval_s(frame_t_ns)
    q_v = step_sigma ** 2 / interval_s if interval_s > 0 else math.nan
    q_g, q_b = gyro_noise_density ** 2, gyro_random_walk ** 2
    if not (q_v > q_g and q_b > 0):
        return math.nan
    return (q_v - q_g) / math.sqrt(q_b * interval_s)


def paper_sigma_for(model: str, visual_mode: str, frame_t_ns, step_sigma: float, settings):
    """The heading σ of a frame without its own σ (paper mode), or None for the filter's heading_sigma:
    random_walk_sigma, at least heading_sigma, for the bias models in paper mode."""
    if model == "paper" or visual_mode != "paper":
        return None
    sigma = random_walk_sigma(frame_t_ns, step_sigma, settings.gyro_noise_density, settings.gyro_random_walk)
    return max(sigma, settings.heading_sigma) if math.isfinite(sigma) else None
