"""Build the C filter with gcc and drive it from Python through ctypes.

The library is the wheel's prebuilt one when its sources and flags match, else compiled on first use into a
cache folder keyed by the compiler, flags, sources and headers (shared_library.py).
"""
from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np

from hoverfuse.firmware_c import libraries
from hoverfuse.firmware_c.libraries import BASE_CFLAGS, STRICT_CFLAGS  # noqa: F401 (imported from here)
from hoverfuse.firmware_c.shared_library import build_shared_library

HERE = Path(__file__).resolve().parent
SETTINGS_FIELDS = (
    "gyro_noise_density", "gyro_sigma", "accel_sigma", "heading_sigma", "gravity",
    "initial_tilt_sigma", "initial_yaw_sigma", "dt_max", "gyro_max", "accel_max",
    "accel_norm_gate", "accel_innovation_gate", "heading_innovation_gate",
)
# the sources and flags live in libraries.py (numpy-free, for setup.py's prebuilt libraries); kept here by name
c_sources, c_headers, compile_flags = libraries.ekf_sources, libraries.ekf_headers, libraries.ekf_flags


def build(precision: str = "float", generated_dir: Path | None = None, extra_cflags=(),
          out_dir: Path | None = None) -> Path:
    """Runtime + kernels as a shared library: the wheel's prebuilt one when its key matches, else
    shared_library.py's content-keyed cache."""
    return build_shared_library(*libraries.ekf(precision, generated_dir, extra_cflags), out_dir)


def _structs(real):
    class Settings(ctypes.Structure):
        _fields_ = [(name, real) for name in SETTINGS_FIELDS]

    class Ekf(ctypes.Structure):
        _fields_ = [
            # HfEkfState x: q (4), then Σ's upper triangle (6); innovations: y, S's upper triangle, NIS
            ("settings", Settings), ("x", real * 10), ("accel", real * 10), ("heading", real * 6),
            ("flags", ctypes.c_uint32), ("n_accel_skipped", ctypes.c_uint32),
            ("n_accel_rejected", ctypes.c_uint32), ("n_heading_rejected", ctypes.c_uint32),
        ]
    return Settings, Ekf


class CLibrary:
    """A loaded build of the C filter with its ctypes signatures."""

    def __init__(self, precision: str = "float", path: Path | None = None):
        self.precision = precision
        self.real = ctypes.c_double if precision == "double" else ctypes.c_float
        self.dtype = np.float64 if precision == "double" else np.float32
        self.path = Path(path) if path else build(precision)
        self.lib = ctypes.CDLL(str(self.path))
        self.Settings, self.Ekf = _structs(self.real)
        vec = ctypes.POINTER(self.real)
        ekf = ctypes.POINTER(self.Ekf)
        u32 = ctypes.POINTER(ctypes.c_uint32)
        sig = {
            "hf_ekf_settings_check": (ctypes.c_int, [ctypes.POINTER(self.Settings)]),
            "hf_ekf_setup": (ctypes.c_int, [ekf, ctypes.POINTER(self.Settings)]),
            "hf_ekf_init": (ctypes.c_int, [ekf, vec, self.real]),
            "hf_ekf_predict": (ctypes.c_int, [ekf, vec, self.real]),
            "hf_ekf_update_accel": (ctypes.c_int, [ekf, vec]),
            "hf_ekf_update_heading": (ctypes.c_int, [ekf, self.real]),
            "hf_ekf_update_heading_sigma": (ctypes.c_int, [ekf, self.real, self.real]),
            "hf_ekf_get_quaternion": (ctypes.c_int, [ekf, vec]),
            "hf_ekf_get_covariance": (ctypes.c_int, [ekf, vec]),
            "hf_ekf_get_error_covariance": (ctypes.c_int, [ekf, vec]),
            "hf_ekf_get_euler": (ctypes.c_int, [ekf, vec]),
            "hf_ekf_get_accel_innovation": (ctypes.c_int, [ekf, vec, vec, vec]),
            "hf_ekf_get_heading_innovation": (ctypes.c_int, [ekf, vec, vec, vec]),
            "hf_ekf_get_flags": (ctypes.c_int, [ekf, ctypes.POINTER(ctypes.c_uint32)]),
            "hf_ekf_get_counters": (ctypes.c_int, [ekf, u32, u32, u32]),
            "hf_ekf_run_batch": (ctypes.c_int, [ekf, ctypes.c_size_t, vec, vec, vec, vec, vec, vec,
                                            ctypes.POINTER(ctypes.c_uint8)]),
        }
        for name, (restype, argtypes) in sig.items():
            fn = getattr(self.lib, name)
            fn.restype, fn.argtypes = restype, argtypes

    def settings(self, source=None, **overrides):
        """A C settings struct from the library defaults, an object with the same field names, and overrides.

        ``None`` for gyro_sigma (the Python reference's "use the density") maps to the C's 0.
        """
        s = self.Settings.in_dll(self.lib, "hf_ekf_default_settings")
        out = self.Settings()
        ctypes.pointer(out)[0] = s
        for name in SETTINGS_FIELDS:
            value = overrides.get(name, getattr(source, name, None) if source is not None else None)
            if name in overrides or (source is not None and hasattr(source, name)):
                setattr(out, name, 0.0 if value is None else float(value))
        return out


class CEkf:
    """The C filter with the same calls and properties as ``hoverfuse.pyref.reference.ekf.Ekf``."""

    def __init__(self, settings=None, precision: str = "float", library: CLibrary | None = None, **overrides):
        self.c = library or CLibrary(precision)
        self._ekf = self.c.Ekf()
        self._ptr = ctypes.byref(self._ekf)
        status = self.c.lib.hf_ekf_setup(self._ptr, ctypes.byref(self.c.settings(settings, **overrides)))
        if status != 0:
            raise ValueError(f"the C filter rejected the settings (status {status})")

    def _vec(self, values, n):
        a = np.ascontiguousarray(values, dtype=self.c.dtype)
        if a.shape != (n,):
            raise ValueError(f"expected {n} values, got shape {a.shape}")
        return a, a.ctypes.data_as(ctypes.POINTER(self.c.real))

    def _out(self, n):
        a = np.empty(n, dtype=self.c.dtype)
        return a, a.ctypes.data_as(ctypes.POINTER(self.c.real))

    def _call_getter(self, getter, *outputs) -> None:
        """An hf_ekf_get_* call on this filter; its status is 0 unless the binding itself is broken."""
        status = getter(self._ptr, *outputs)
        if status != 0:
            raise RuntimeError(f"{getter.__name__} returned status {status}")

    def _get(self, getter, n):
        a, p = self._out(n)
        self._call_getter(getter, p)
        return a.astype(np.float64)

    def init(self, acc, yaw=0.0) -> int:
        _, p = self._vec(acc, 3)
        return self.c.lib.hf_ekf_init(self._ptr, p, yaw)

    def predict(self, gyro, dt) -> int:
        _, p = self._vec(gyro, 3)
        return self.c.lib.hf_ekf_predict(self._ptr, p, dt)

    def update_accel(self, acc) -> int:
        _, p = self._vec(acc, 3)
        return self.c.lib.hf_ekf_update_accel(self._ptr, p)

    def update_heading(self, yaw, sigma=None) -> int:
        """Heading update with the settings' sigma, or this measurement's own (rad)."""
        if sigma is None:
            return self.c.lib.hf_ekf_update_heading(self._ptr, yaw)
        return self.c.lib.hf_ekf_update_heading_sigma(self._ptr, yaw, sigma)

    def run_batch(self, gyro, acc, dt, yaw=None, with_P: bool = False):
        """Run n samples in C (hf_ekf_run_batch): predict, accel update, heading update where yaw is not NaN.

        gyro, acc: (n, 3); dt: (n,); yaw: (n,) or None. Returns (q (n, 4), status (n,) uint8), plus the
        upper triangles of P (n, 10) when with_P. Arrays are in the build's precision.
        """
        real = ctypes.POINTER(self.c.real)
        gyro = np.ascontiguousarray(gyro, dtype=self.c.dtype)
        n = gyro.shape[0]
        acc = np.ascontiguousarray(acc, dtype=self.c.dtype)
        dt = np.ascontiguousarray(dt, dtype=self.c.dtype)
        if gyro.shape != (n, 3) or acc.shape != (n, 3) or dt.shape != (n,):
            raise ValueError("gyro and acc must be (n, 3) and dt (n,)")
        if yaw is not None:
            yaw = np.ascontiguousarray(yaw, dtype=self.c.dtype)
            if yaw.shape != (n,):
                raise ValueError("yaw must be (n,)")
        q = np.empty((n, 4), dtype=self.c.dtype)
        P = np.empty((n, 10), dtype=self.c.dtype) if with_P else None
        status = np.empty(n, dtype=np.uint8)
        ptr = (lambda a: None if a is None else a.ctypes.data_as(real))
        self.c.lib.hf_ekf_run_batch(self._ptr, n, ptr(gyro), ptr(acc), ptr(dt), ptr(yaw), ptr(q), ptr(P),
                                status.ctypes.data_as(ctypes.POINTER(ctypes.c_uint8)))
        return (q, status, P) if with_P else (q, status)

    @property
    def q(self) -> np.ndarray:
        return self._get(self.c.lib.hf_ekf_get_quaternion, 4)

    @property
    def P(self) -> np.ndarray:
        return self._get(self.c.lib.hf_ekf_get_covariance, 16).reshape(4, 4)

    @property
    def Sigma(self) -> np.ndarray:
        """The state's 3×3 world-frame error covariance (P = E Σ Eᵀ + NORM_VAR q qᵀ)."""
        return self._get(self.c.lib.hf_ekf_get_error_covariance, 9).reshape(3, 3)

    @property
    def euler(self) -> np.ndarray:
        return self._get(self.c.lib.hf_ekf_get_euler, 3)

    def _innovation(self, getter, n):
        y, py = self._out(n)
        S, pS = self._out(n * n)
        nis, pn = self._out(1)
        self._call_getter(getter, py, pS, pn)
        return y.astype(np.float64), S.reshape(n, n).astype(np.float64), float(nis[0])

    @property
    def accel_innovation(self):
        """(y, S, nis) of the last accelerometer update."""
        return self._innovation(self.c.lib.hf_ekf_get_accel_innovation, 3)

    @property
    def heading_innovation(self):
        return self._innovation(self.c.lib.hf_ekf_get_heading_innovation, 2)

    @property
    def flags(self) -> int:
        flags = ctypes.c_uint32(0)
        self.c.lib.hf_ekf_get_flags(self._ptr, ctypes.byref(flags))
        return int(flags.value)

    @property
    def initialized(self) -> bool:
        return bool(self.flags & 0x01)

    @property
    def counters(self) -> tuple[int, int, int]:
        """(accel skipped as dynamic, accel rejected by the gate, heading rejected by the gate)."""
        a, b, c = ctypes.c_uint32(), ctypes.c_uint32(), ctypes.c_uint32()
        self._call_getter(self.c.lib.hf_ekf_get_counters, ctypes.byref(a), ctypes.byref(b), ctypes.byref(c))
        return a.value, b.value, c.value

    def state_bytes(self) -> bytes:
        """The whole filter struct, for bit-exact comparisons and save/restore."""
        return ctypes.string_at(self._ptr, ctypes.sizeof(self._ekf))

    def restore(self, state: bytes) -> None:
        if len(state) != ctypes.sizeof(self._ekf):
            raise ValueError("state of the wrong size for this build")
        ctypes.memmove(self._ptr, state, len(state))
