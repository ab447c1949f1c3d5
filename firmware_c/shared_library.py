"""Compile C sources into a shared library for ctypes, cached by content in a private per-user folder.

The cache folder is keyed by a hash of the compiler (its command, resolved path and --version), the
flags, the sources and the headers, so an edited source, a regenerated kernel or another compiler is
always rebuilt. Every binding (filter, bias filter, visual yaw) and the QEMU plugin build through here.

The cache is $XDG_CACHE_HOME/hoverfuse (else ~/.cache/hoverfuse), created 0700. Loading a library runs its
code, so a folder or library that another user could have written (not ours, writable by group or others,
or a symbolic link) is refused before use, and a library is compiled under a unique temporary name and
renamed into place, so a concurrent build of the same library never exposes a half-written file.
"""
from __future__ import annotations

import hashlib
import os
import shlex
import shutil
import stat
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


def cache_root() -> Path:
    """$XDG_CACHE_HOME/hoverfuse, else ~/.cache/hoverfuse: per user, never a shared /tmp path."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "hoverfuse"


def check_private(path: Path) -> None:
    """Refuse what another user could have written: a symbolic link, another owner, group/other-writable."""
    st = os.lstat(path)  # lstat: a link planted in place of the file is refused, not followed
    problem = ("a symbolic link" if stat.S_ISLNK(st.st_mode) else
               f"owned by uid {st.st_uid}, not {os.getuid()}" if st.st_uid != os.getuid() else
               f"writable by others (mode {stat.S_IMODE(st.st_mode):03o})" if st.st_mode & 0o022 else None)
    if problem:
        raise RuntimeError(f"refusing the build cache's {path}: it is {problem}; remove it, or set "
                           f"XDG_CACHE_HOME to a folder of your own")


def private_folder(path: Path) -> Path:
    """path, created 0700 when missing, checked by check_private."""
    path.mkdir(mode=0o700, parents=True, exist_ok=True)
    check_private(path)
    return path


def build_shared_library(name: str, sources: list[Path], headers: list[Path], flags: list[str],
                         out_dir: Path | None = None) -> Path:
    """lib{name}.so from the sources; returns its path, reused while nothing in its key changed.

    out_dir: where to build instead of the per-user cache (checked the same way)."""
    cc = compiler()
    h = hashlib.sha256(compiler_identity(cc).encode())
    h.update(" ".join(flags).encode())
    for src in [*sources, *headers]:
        h.update(Path(src).read_bytes())
    if out_dir is None:
        out = private_folder(private_folder(cache_root()) / h.hexdigest()[:16])
    else:
        out = private_folder(Path(out_dir))
    lib = out / f"lib{name}.so"
    if lib.exists() or lib.is_symlink():
        check_private(lib)
        return lib
    fd, tmp = tempfile.mkstemp(prefix=f".lib{name}.", suffix=".tmp", dir=out)  # unique, 0600, ours
    os.close(fd)
    try:
        cmd = [*cc, *flags, "-shared", "-o", tmp, *map(str, sources), "-lm"]
        result = subprocess.run(cmd, capture_output=True, text=True)
        if result.returncode != 0:
            raise RuntimeError(f"building lib{name}.so failed:\n{' '.join(cmd)}\n{result.stderr}")
        os.chmod(tmp, 0o700)
        os.replace(tmp, lib)  # atomic: a concurrent build or load never sees a half-written library
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return lib
