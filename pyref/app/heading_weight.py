"""The weight of the improved visual yaw in the heading update: its σ inflated for the frames that share
one keyframe's error.

The improved mode's σ of a frame is sqrt(key_var + σ_fit² + σ_model²) (pyref/vision/keyframe.py). Per frame it
is about right (on the four simulated 106 s scenarios the 95th percentile of |error|/σ is 0.9-1.5), but most
of it, the keyframe chain's variance, is the *same* error for every frame registered to that key: the error's
autocorrelation is 0.5-0.96 after 1 s (`bench/bias_filter.py --diagnose`). The filter takes each heading
update as independent, so n frames would count that variance n times: its yaw σ fell √n below its error
(52-92 % of the samples inside ±3σ) while averaging removed nothing of it.

The standard remedy for a measurement with correlated noise: count one independent measurement per
correlation time T_c, i.e. inflate σ by √(T_c · frame rate) (R by the number of frames in T_c). T_c = 1 s
is the short end of what the error's autocorrelation shows, so it errs on the side of trusting the camera.

Only the bias models: the paper's 4-state filter has no gyro-bias state, so its process noise carries the
bias drift (0.02 rad/s: ~1 mrad of yaw per 50 ms frame interval, above the visual σ) and it forgets each
heading within a frame or two; it never averages a key's frames, and inflating its σ only makes its yaw
follow the gyro's bias (measured: the low-texture fused yaw max 0.0045 -> 0.0124 rad).
"""
from __future__ import annotations

import math

import numpy as np


def visual_sigma_scale(frame_t_ns, correlation_s: float) -> float:
    """√(frames per correlation time), at least 1; 1 with fewer than two frames (no rate to measure)."""
    t = np.asarray(frame_t_ns, dtype=np.int64)
    if len(t) < 2 or correlation_s <= 0:
        return 1.0
    interval_s = float(np.median(np.diff(t))) * 1e-9
    if not interval_s > 0:
        return 1.0
    return math.sqrt(max(1.0, correlation_s / interval_s))


def sigma_scale_for(model: str, frame_t_ns, correlation_s: float) -> float:
    """The pipeline's scale of a --model: visual_sigma_scale for the bias models, 1 for the paper filter."""
    return 1.0 if model == "paper" else visual_sigma_scale(frame_t_ns, correlation_s)
