"""Compile C sources into a shared library for ctypes, or find it prebuilt or cached, without a compiler
when it is found.

Every library has a content key: the sha256 of its flags and of each source's and header's name and bytes,
with this folder's path written as <firmware_c>, so the key is the same wherever the package is installed.
Every binding (filter, bias filter, visual yaw) and the QEMU plugin build through build_shared_library,
which looks in this order:

1. prebuilt/<key>/ beside this file: what setup.py compiled into the wheel (libraries.prebuilt()), used
   when the key written beside it (lib<name>.key) is this library's. Like the package's Python files, it
   is trusted as installed (no owner check: a system-wide install belongs to root).
2. the per-user cache, $XDG_CACHE_HOME/hoverfuse (else ~/.cache/hoverfuse), created 0700, in the folder
   <key>-<compiler>, the second part a hash of the compiler's command, resolved path and --version: an
   edited source, a regenerated kernel, other flags or another compiler is always a new folder.
3. when the compiler ($CC, else gcc) is not found on PATH, the newest cached build of the same key by any
   compiler: the same sources and flags, only the compiler that built it may differ from the configured one. A
   stale cache entry, one whose sources or flags changed, can never be found (its key is another); a
   build by an older compiler is reused only when there is none to build with. Else NoCompiler, one line
   that names the Python backends.

Loading a library runs its code, so a cache folder or library that another user could have written (not
ours, writable by group or others, or a symbolic link) is refused before use, and a library is compiled
under a unique temporary name and renamed into place, so a concurrent build of the same library never
exposes a half-written file.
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


HERE = Path(__file__).resolve().parent
PREBUILT = HERE / "prebuilt"
PORTABLE_ROOT = "<firmware_c>"


class NoCompiler(RuntimeError):
    """A library neither prebuilt nor cached for its key, and no C compiler to build it (one line)."""


def compiler() -> list[str]:
    """The C compiler command: $CC (which may carry arguments, e.g. "ccache gcc") or gcc."""
    return shlex.split(os.environ.get("CC", "")) or ["gcc"]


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


def _portable(text: str) -> str:
    return text.replace(str(HERE), PORTABLE_ROOT)


def content_key(sources: list[Path], headers: list[Path], flags: list[str]) -> str:
    """The sha256 of the flags and of each file's name and bytes, this folder's path as <firmware_c>."""
    h = hashlib.sha256(_portable(" ".join(flags)).encode() + b"\n")
    for path in [*sources, *headers]:
        h.update(_portable(str(path)).encode() + b"\0")
        h.update(hashlib.sha256(Path(path).read_bytes()).digest())
    return h.hexdigest()


def key_description(sources: list[Path], headers: list[Path], flags: list[str]) -> str:
    """What content_key hashes, for people: the flags, then each file's sha256 and name."""
    files = [f"{hashlib.sha256(Path(p).read_bytes()).hexdigest()}  {_portable(str(p))}"
             for p in [*sources, *headers]]
    return "\n".join([_portable(" ".join(flags)), *files]) + "\n"


def prebuilt_library(name: str, key: str) -> Path | None:
    """PREBUILT/<key[:16]>/lib{name}.so when lib{name}.key beside it starts with the whole key, else None."""
    folder = PREBUILT / key[:16]
    try:
        written = (folder / f"lib{name}.key").read_text().split("\n", 1)[0]
    except OSError:
        return None
    lib = folder / f"lib{name}.so"
    return lib if written == key and lib.is_file() else None


def write_key(lib: Path, key: str, description: str = "") -> Path:
    """lib{name}.key beside lib: the whole key on its first line, then what it was made of (for people)."""
    stamp = lib.with_suffix(".key")
    stamp.write_text(f"{key}\n{description}")
    return stamp


def cached_by_any_compiler(name: str, key: str) -> Path | None:
    """The newest cached lib{name}.so of this key, whichever compiler built it (checked as private)."""
    root = cache_root()
    if not root.is_dir():
        return None
    check_private(root)
    libs = sorted(root.glob(f"{key[:16]}-*/lib{name}.so"), key=lambda p: os.lstat(p).st_mtime_ns)
    if not libs:
        return None
    check_private(libs[-1].parent)
    check_private(libs[-1])
    return libs[-1]


def _no_compiler(name: str, cc: list[str]) -> NoCompiler:
    return NoCompiler(f"lib{name}.so is not prebuilt for these sources and flags, and there is no C compiler "
                      f"{cc[0]!r} to build it: install gcc or set CC, or run with "
                      f"--backend python --visual-backend python")


def build_shared_library(name: str, sources: list[Path], headers: list[Path], flags: list[str],
                         out_dir: Path | None = None) -> Path:
    """lib{name}.so from the sources: prebuilt, cached or compiled now (the module's docstring has the order).

    out_dir: where to build instead of the per-user cache (checked the same way; never the prebuilt one)."""
    key = content_key(sources, headers, flags)
    found = prebuilt_library(name, key) if out_dir is None else None
    if found:
        return found
    cc = compiler()
    if shutil.which(cc[0]) is None:  # what is already built, without asking the compiler anything
        lib = Path(out_dir or ".") / f"lib{name}.so"
        found = cached_by_any_compiler(name, key) if out_dir is None else lib if lib.is_file() else None
        if found is None:
            raise _no_compiler(name, cc)
        check_private(found.parent)
        check_private(found)
        return found
    if out_dir is None:
        ident = hashlib.sha256(compiler_identity(cc).encode()).hexdigest()
        out = private_folder(private_folder(cache_root()) / f"{key[:16]}-{ident[:16]}")
    else:
        out = private_folder(Path(out_dir))
    lib = out / f"lib{name}.so"
    if lib.exists() or lib.is_symlink():
        check_private(lib)
        return lib
    _compile(cc, name, sources, flags, out, lib)
    return lib


def _compile(cc: list[str], name: str, sources: list[Path], flags: list[str], out: Path, lib: Path) -> None:
    """cc -shared into a unique temporary file of out, renamed to lib once whole."""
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
