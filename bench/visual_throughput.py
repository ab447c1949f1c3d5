"""Visual-yaw throughput at 752x480 with 9 patches of 64^2 on one thread, pyref and the C module.

    python bench/visual_throughput.py [--frames 200]

Frames per CPU-second of ``process`` on rendered uint8 frames (rendering not timed; best of 3).
Figures, not pass/fail.
"""
from __future__ import annotations

import argparse
import math
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from hoverfuse.pyref.vision.camera import CameraModel  # noqa: E402
from hoverfuse.pyref.vision.visual_yaw import VisualYaw, VisualYawSettings  # noqa: E402


def frames(texture: str = "brick"):
    """8 rendered 752x480 frames of a back-and-forth turn, 0.01 rad per frame, and their camera."""
    from hoverfuse.pyref.sim.render import load_texture, render_floor

    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])
    cam = CameraModel(752, 480, 458.0, 458.0, 367.0, 248.0, T_BS=T)
    tex = load_texture(texture)
    out = []
    for k in range(8):
        a = 0.01 * (k if k < 5 else 8 - k)
        R_WB = np.array([[math.cos(a), -math.sin(a), 0.0], [math.sin(a), math.cos(a), 0.0], [0.0, 0.0, 1.0]])
        out.append(render_floor(tex, cam, R_WB @ cam.R_BS, [0.0, 0.0, 1.0], 0.002).astype(np.uint8))
    return cam, out


def throughput(make, images, n_frames: int = 200, repeats: int = 3) -> float:
    """Frames per CPU-second of ``make().process`` cycling over ``images``."""
    import time

    vy = make()
    vy.process(images[0])
    best = math.inf
    for _ in range(repeats):
        t0 = time.process_time()
        for i in range(n_frames):
            vy.process(images[(i + 1) % len(images)])
        best = min(best, time.process_time() - t0)
    return n_frames / best


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=200)
    args = ap.parse_args(argv)
    cam, images = frames()
    py = throughput(lambda: VisualYaw(cam, VisualYawSettings()), images, args.frames)
    print(f"pyref visual yaw (paper): {py:.0f} frames/s (CPU time, one thread)")
    try:
        from hoverfuse.firmware_c.visual_binding import CVisualYaw
    except ImportError as e:  # pragma: no cover
        print(f"C visual yaw: not available ({e})")
        return 0
    c = throughput(lambda: CVisualYaw(cam, VisualYawSettings()), images, args.frames * 5)
    print(f"C visual yaw (paper, float): {c:.0f} frames/s (CPU time, one thread)")
    return 0


if __name__ == "__main__":
    from figures import run_and_record  # records the output in docs/figures.md; --no-record: print only
    raise SystemExit(run_and_record(main, __file__))
