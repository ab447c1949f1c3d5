"""Build the C visual yaw (float) with gcc and drive it from Python through ctypes.

Built like binding.py's filter library: compiled on first use into a cache folder keyed by a hash of
the sources and flags, so an edited source is always rebuilt.
"""
from __future__ import annotations

import ctypes
import hashlib
import os
import subprocess
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
VISUAL_SOURCES = ("hf_fft.c", "hf_trig.c")
VISUAL_HEADERS = ("hf_fft.h", "hf_trig.h", "hf_real.h")
BASE_CFLAGS = ("-std=c99", "-O2", "-fPIC", "-ffp-contract=off")
STRICT_CFLAGS = ("-Wall", "-Wextra", "-Wpedantic", "-Wconversion", "-Wdouble-promotion", "-Werror")


def build(extra_cflags=(), out_dir: Path | None = None) -> Path:
    """Compile the visual module into a shared library; return its path (cached by content hash)."""
    sources = [HERE / s for s in VISUAL_SOURCES]
    flags = [*BASE_CFLAGS, *STRICT_CFLAGS, f"-I{HERE}", *extra_cflags]
    h = hashlib.sha256(" ".join(flags).encode())
    for src in sources + [HERE / s for s in VISUAL_HEADERS]:
        h.update(src.read_bytes())
    out = Path(out_dir) if out_dir else Path(tempfile.gettempdir()) / f"hoverfuse-visual-{h.hexdigest()[:16]}"
    lib = out / "libhfvisual.so"
    if not lib.exists():
        out.mkdir(parents=True, exist_ok=True)
        tmp = lib.with_suffix(f".{os.getpid()}.tmp")
        cmd = [os.environ.get("CC", "gcc"), *flags, "-shared", "-o", str(tmp), *map(str, sources), "-lm"]
        result = subprocess.run(cmd, capture_output=True, text=True)
        if result.returncode != 0:
            raise RuntimeError(f"building the C visual yaw failed:\n{' '.join(cmd)}\n{result.stderr}")
        tmp.replace(lib)
    return lib


class CFft:
    """hf_fft.h through ctypes: rfft2 / irfft2 of one 2^n x 2^n array (float32 / complex64)."""

    def __init__(self, log2n: int, path: Path | None = None):
        self.lib = ctypes.CDLL(str(path or build()))
        self.n = 1 << int(log2n)
        size = self.lib.hf_fft_sizeof()
        self._f = ctypes.create_string_buffer(size)
        if self.lib.hf_fft_setup(self._f, int(log2n)) != 0:
            raise ValueError(f"hf_fft_setup rejected log2n = {log2n}")

    def rfft2(self, a) -> np.ndarray:
        x = np.ascontiguousarray(a, dtype=np.float32)
        if x.shape != (self.n, self.n):
            raise ValueError(f"expected {self.n}x{self.n}, got {x.shape}")
        out = np.empty((self.n, self.n // 2 + 1), np.complex64)
        self.lib.hf_rfft2(self._f, x.ctypes.data_as(ctypes.c_void_p), out.ctypes.data_as(ctypes.c_void_p))
        return out

    def irfft2(self, spec) -> np.ndarray:
        s = np.array(spec, dtype=np.complex64, order="C")  # a copy: the C destroys it
        if s.shape != (self.n, self.n // 2 + 1):
            raise ValueError(f"expected {self.n}x{self.n // 2 + 1}, got {s.shape}")
        out = np.empty((self.n, self.n), np.float32)
        self.lib.hf_irfft2(self._f, s.ctypes.data_as(ctypes.c_void_p), out.ctypes.data_as(ctypes.c_void_p))
        return out
