"""The visual-yaw estimator of a run: pyref's VisualYaw or the C module (firmware_c/hf_visual.c, mode "paper";
firmware_c/hf_keyframe.c, mode "improved"), both with ``process(image, fallback_yaw=..., attitude=...) ->
YawMeasurement``.

The C has modes "paper" and "improved"; for any other mode the C backend falls back to pyref, and
``backend_used`` says so (the pipeline writes it into summary.json).
"""
from __future__ import annotations

from hoverfuse.pyref.vision.visual_yaw import VisualYaw, VisualYawSettings

VISUAL_BACKENDS = ("c", "python")
C_MODES = ("paper", "improved")


def backend_used(backend: str, mode: str) -> str:
    if backend not in VISUAL_BACKENDS:
        raise ValueError(f"visual backend must be one of {VISUAL_BACKENDS}")
    return "c" if backend == "c" and mode in C_MODES else "python"


def make_visual(camera, mode: str, initial_yaw: float = 0.0, backend: str = "python"):
    """A visual-yaw estimator for ``mode`` ("paper" or "improved") on ``backend`` ("c" or "python")."""
    settings = VisualYawSettings(mode=mode)
    if backend_used(backend, mode) == "c":
        from hoverfuse.firmware_c.visual_binding import CVisualYaw  # built with gcc on first use

        return CVisualYaw(camera, settings, initial_yaw=initial_yaw)
    return VisualYaw(camera, settings, initial_yaw=initial_yaw)
