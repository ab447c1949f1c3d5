"""The C delayed headings (common/hf_heading_delay.c) from Python through ctypes, built on first use from
common/sources.mk (shared_library.py's content-keyed cache), in either precision and at any capacity
(-DHF_HEADING_DELAY_CAPACITY, a compile-time size)."""
from __future__ import annotations

import ctypes
from functools import lru_cache
from pathlib import Path

from hoverfuse.firmware_c import manifest
from hoverfuse.firmware_c.binding import BASE_CFLAGS, STRICT_CFLAGS
from hoverfuse.firmware_c.shared_library import build_shared_library

HERE = Path(__file__).resolve().parent
DEFAULT_CAPACITY = 64  # hf_heading_delay.h's HF_HEADING_DELAY_CAPACITY


def build(precision: str = "float", capacity: int = DEFAULT_CAPACITY, out_dir: Path | None = None) -> Path:
    if precision not in ("float", "double"):
        raise ValueError("precision must be 'float' or 'double'")
    if capacity < 1:
        raise ValueError("capacity must be at least 1")
    flags = [*BASE_CFLAGS, *STRICT_CFLAGS, *manifest.include_flags("common", precision),
             f"-DHF_HEADING_DELAY_CAPACITY={int(capacity)}"] + (["-DHF_DOUBLE"] if precision == "double" else [])
    return build_shared_library(f"hoverfuse_heading_delay_{precision}_{int(capacity)}", manifest.sources("common"),
                                manifest.headers("common"), flags, out_dir)


@lru_cache(maxsize=None)
def library(precision: str = "float", capacity: int = DEFAULT_CAPACITY):
    """(the loaded library with its prototypes, the HfHeadingDelay struct type, the scalar type)."""
    real = ctypes.c_float if precision == "float" else ctypes.c_double

    class HeadingDelay(ctypes.Structure):
        _fields_ = [("increment", real * capacity), ("dt", real * capacity), ("t_us", ctypes.c_uint32 * capacity),
                    ("next", ctypes.c_uint32), ("count", ctypes.c_uint32), ("gyro_noise", real)]

    lib = ctypes.CDLL(str(build(precision, capacity)))
    P, u32, PR, PU = ctypes.POINTER(HeadingDelay), ctypes.c_uint32, ctypes.POINTER(real), ctypes.POINTER(ctypes.c_uint32)
    for name, args in (("hf_heading_delay_setup", [P, real]), ("hf_heading_delay_reset", [P]),
                       ("hf_heading_delay_push", [P, u32, real, real, real]),
                       ("hf_heading_delay_age", [P, u32, PU]),
                       ("hf_heading_delay_compensate", [P, u32, real, real, PR, PR]),
                       ("hf_heading_delay_get_count", [P, PU])):
        fn = getattr(lib, name)
        fn.restype, fn.argtypes = ctypes.c_int, args
    return lib, HeadingDelay, real


class CHeadingDelay:
    """HfHeadingDelay with pyref.reference.heading_delay.HeadingDelay's methods (statuses as ints)."""

    def __init__(self, gyro_noise: float, precision: str = "float", capacity: int = DEFAULT_CAPACITY):
        self.lib, struct, self.real = library(precision, int(capacity))
        self.capacity = int(capacity)
        self.h = struct()
        status = self.lib.hf_heading_delay_setup(ctypes.byref(self.h), gyro_noise)
        if status != 0:
            raise ValueError(f"hf_heading_delay_setup returned {status}")

    @property
    def count(self) -> int:
        n = ctypes.c_uint32()
        self.lib.hf_heading_delay_get_count(ctypes.byref(self.h), ctypes.byref(n))
        return n.value

    def reset(self) -> None:
        self.lib.hf_heading_delay_reset(ctypes.byref(self.h))

    def push(self, t_us: int, dt: float, yaw_before: float, yaw_after: float) -> int:
        return self.lib.hf_heading_delay_push(ctypes.byref(self.h), int(t_us) % 2 ** 32, dt, yaw_before, yaw_after)

    def age(self, t_capture_us: int) -> tuple[int, int | None]:
        n = ctypes.c_uint32()
        status = self.lib.hf_heading_delay_age(ctypes.byref(self.h), int(t_capture_us) % 2 ** 32, ctypes.byref(n))
        return status, (n.value if status == 0 else None)

    def compensate(self, age: int, yaw: float, sigma: float) -> tuple[int, float | None, float | None]:
        if age < 0:
            return 1, None, None  # HF_ERR_ARG: the C takes an unsigned age
        y, s = self.real(), self.real()
        status = self.lib.hf_heading_delay_compensate(ctypes.byref(self.h), int(age), yaw, sigma, ctypes.byref(y),
                                                      ctypes.byref(s))
        return (status, y.value, s.value) if status == 0 else (status, None, None)
