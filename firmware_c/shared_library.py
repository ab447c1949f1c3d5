"""Compile C sources into a shared library for ctypes, cached by content.

The cache folder is keyed by a hash of the compiler (its command, resolved path and --version), the
flags, the sources and the headers, so an edited source, a regenerated kernel or another compiler is
always rebuilt. Every binding (filter, bias filter, visual yaw) builds through here.
"""
from __future__ import annotations

import hashlib
import os
import shlex
import shutil
import subprocess
import tempfile
from pathlib import Path


def compiler() -> list[str]:
    """The C compiler command: $CC (which may carry arguments, e.g. "ccache gcc") or gcc."""
    return shlex.split(os.environ.get("CC") or "gcc")


def compiler_identity(cc: list[str]) -> str:
    """What tells two compilers apart for the cache: the command, its resolved path and its --version
    (asked every time, a few ms: an in-place upgrade keeps the path)."""
    path = shutil.which(cc[0])
    if path is None:
        raise RuntimeError(f"no C compiler {cc[0]!r} (set CC or install gcc)")
    version = subprocess.run([*cc, "--version"], capture_output=True, text=True).stdout
    return f"{' '.join(cc)}\n{os.path.realpath(path)}\n{version}"


def build_shared_library(name: str, sources: list[Path], headers: list[Path], flags: list[str],
                         out_dir: Path | None = None) -> Path:
    """lib{name}.so from the sources; returns its path, reused while nothing in its key changed."""
    cc = compiler()
    h = hashlib.sha256(compiler_identity(cc).encode())
    h.update(" ".join(flags).encode())
    for src in [*sources, *headers]:
        h.update(Path(src).read_bytes())
    out = Path(out_dir) if out_dir else Path(tempfile.gettempdir()) / f"hoverfuse-{h.hexdigest()[:16]}"
    lib = out / f"lib{name}.so"
    if not lib.exists():
        out.mkdir(parents=True, exist_ok=True)
        tmp = lib.with_suffix(f".{os.getpid()}.tmp")
        cmd = [*cc, *flags, "-shared", "-o", str(tmp), *map(str, sources), "-lm"]
        result = subprocess.run(cmd, capture_output=True, text=True)
        if result.returncode != 0:
            raise RuntimeError(f"building lib{name}.so failed:\n{' '.join(cmd)}\n{result.stderr}")
        tmp.replace(lib)  # atomic, so parallel test workers never load a half-written library
    return lib
