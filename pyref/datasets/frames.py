"""Camera frames decoded ahead of use in a thread pool, handed out in order.

Decoding is the one part of a run that depends on nothing else, so it overlaps the visual yaw and the
filter: libdeflate and OpenCV release the GIL while they work. A frame that is missing or unreadable comes
back as None with the reason, exactly as :func:`asl.load_frame` reports it; a frame of the wrong size
raises its :class:`asl.FrameSizeError` from ``get`` (the calibration does not fit it: the run stops).
"""
from __future__ import annotations

import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from hoverfuse.pyref.datasets import asl, png

AHEAD = 16  # frames decoded in advance: enough to hide a slow one, little memory (16 × 361 kB at 752×480)


def read_frame(cam: asl.CameraData, i: int) -> np.ndarray:
    """Frame ``i`` as uint8 grey, as :func:`asl.load_frame` gives it, through the fast PNG path when it applies."""
    f = cam.files[i]
    try:
        data = f.read_bytes()
    except OSError:
        return asl.load_frame(cam, i)  # raises its FrameError, with the file and the frame time
    img = png.decode_grey8(data)
    if img is None or img.shape != (cam.camera.height, cam.camera.width):
        return asl.load_frame(cam, i)  # anything unusual: cv2 decides, and words the error, as before
    return img


def _decode(cam, i) -> tuple[np.ndarray | None, str | None, float]:
    t0 = time.perf_counter()
    try:
        image, error = read_frame(cam, i), None
    except asl.FrameSizeError:
        raise  # not a skip: get() raises it in the caller's thread
    except asl.FrameError as exc:
        image, error = None, str(exc)
    return image, error, time.perf_counter() - t0


class FramePrefetcher:
    """``get(i)`` for i = 0, 1, …: (image or None, error or None); decoded by ``workers`` threads ahead.

    ``decode_s`` sums the decoding time of the frames handed out (work, whichever thread did it);
    ``wait_s`` is the time the caller spent waiting for them.
    """

    def __init__(self, cam: asl.CameraData, workers: int = 2, ahead: int = AHEAD):
        if workers < 1:
            raise ValueError("decode workers must be at least 1")
        self.cam = cam
        self.n = len(cam.t_ns)
        self.ahead = max(1, ahead)
        self._pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="hoverfuse-decode")
        self._futures = {}
        self._next = 0  # next frame to submit
        self.decode_s = 0.0
        self.wait_s = 0.0

    def __enter__(self) -> "FramePrefetcher":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        for fut in self._futures.values():
            fut.cancel()
        self._futures.clear()
        self._pool.shutdown(wait=True)

    def get(self, i: int) -> tuple[np.ndarray | None, str | None]:
        if not 0 <= i < self.n:
            raise IndexError(f"frame {i} of {self.n}")
        while self._next < min(self.n, i + 1 + self.ahead):
            self._futures[self._next] = self._pool.submit(_decode, self.cam, self._next)
            self._next += 1
        fut = self._futures.pop(i, None)
        if fut is None:  # asked again, or out of order: decode it here
            fut = self._pool.submit(_decode, self.cam, i)
        t0 = time.perf_counter()
        image, error, seconds = fut.result()
        self.wait_s += time.perf_counter() - t0
        self.decode_s += seconds
        return image, error
