"""The ctypes build cache (firmware_c/shared_library.py, behind every binding's build()) is keyed by the
compiler too: a library built by another CC, or by the same path after a compiler upgrade, is never
silently reused. It is private to the user: what another user could have written is refused, and
concurrent or failed builds never leave a half-written library."""
import ctypes
import os
import shutil
import stat
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from support.tools import require_tools
from hoverfuse.firmware_c import bias_binding, binding, shared_library, visual_binding


def _wrapper(path, version=None):
    """A CC that runs gcc; with `version`, its --version prints that instead of gcc's."""
    fake = f'if [ "$1" = --version ]; then echo "{version}"; exit 0; fi\n' if version else ""
    path.write_text(f"#!/bin/sh\n{fake}exec gcc \"$@\"\n")
    path.chmod(0o755)
    return path


def test_another_compiler_gets_another_cache_folder(tmp_path, monkeypatch):
    require_tools("gcc")
    monkeypatch.setenv("CC", "gcc")
    plain = binding.build("double")
    assert binding.build("double") == plain  # the cache is reused for the same compiler
    monkeypatch.setenv("CC", str(_wrapper(tmp_path / "cc-wrapper")))
    wrapped = binding.build("double")
    assert wrapped.parent != plain.parent and wrapped.exists()
    binding.CLibrary("double", path=wrapped)  # and it is a working build


@pytest.mark.parametrize("build", [lambda: bias_binding.build("float"), lambda: visual_binding.build()],
                         ids=["bias", "visual"])
def test_every_binding_keys_its_cache_by_the_compiler(tmp_path, monkeypatch, build):
    require_tools("gcc")
    monkeypatch.setenv("CC", "gcc")
    plain = build()
    monkeypatch.setenv("CC", str(_wrapper(tmp_path / "cc-wrapper")))
    assert build().parent != plain.parent


def test_the_key_changes_with_the_version_alone(tmp_path):
    require_tools("gcc")
    cc = _wrapper(tmp_path / "cc", version="cc 1.0")
    stamp = os.stat(cc).st_mtime_ns
    one = shared_library.compiler_identity([str(cc)])
    _wrapper(cc, version="cc 2.0")
    os.utime(cc, ns=(stamp, stamp))  # same path, same mtime: only --version differs
    two = shared_library.compiler_identity([str(cc)])
    assert one != two and "cc 1.0" in one and "cc 2.0" in two


def test_a_missing_compiler_is_a_clear_error(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))  # an empty cache: a cached build would load without one
    monkeypatch.setenv("CC", "no-such-compiler-hoverfuse")
    assert shutil.which("no-such-compiler-hoverfuse") is None
    with pytest.raises(RuntimeError, match="no C compiler"):
        binding.build("float")


def _tiny_source(folder):
    src = folder / "tiny.c"
    src.write_text("int tiny_answer(void) { return 42; }\n")
    return src


def _build_tiny(folder, out_dir=None):
    return shared_library.build_shared_library("tiny", [_tiny_source(folder)], [], ["-fPIC", "-O1"], out_dir)


def test_the_cache_is_per_user_and_created_private(tmp_path, monkeypatch):
    """$XDG_CACHE_HOME/hoverfuse/<key>/, both folders 0700, and the library loads (never /tmp/hoverfuse-*)."""
    require_tools("gcc")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    lib = _build_tiny(tmp_path)
    root = tmp_path / "xdg" / "hoverfuse"
    assert lib.parent.parent == root
    assert [stat.S_IMODE(os.stat(p).st_mode) for p in (root, lib.parent)] == [0o700, 0o700]
    assert ctypes.CDLL(str(lib)).tiny_answer() == 42
    monkeypatch.delenv("XDG_CACHE_HOME")
    assert shared_library.cache_root() == Path(os.path.expanduser("~")) / ".cache" / "hoverfuse"


@pytest.mark.parametrize("plant", ["writable folder", "writable library", "symlink", "other owner"])
def test_what_another_user_could_have_written_is_refused(tmp_path, monkeypatch, plant):
    """A cache entry another local user could have planted is refused before it is loaded."""
    require_tools("gcc")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    lib = _build_tiny(tmp_path)
    if plant == "writable folder":
        lib.parent.chmod(0o777)
    elif plant == "writable library":
        lib.chmod(0o666)
    elif plant == "symlink":
        elsewhere = tmp_path / "planted.so"
        lib.rename(elsewhere)
        lib.symlink_to(elsewhere)
    else:
        real_uid = os.getuid()
        monkeypatch.setattr(shared_library.os, "getuid", lambda: real_uid + 1)
    with pytest.raises(RuntimeError, match="refusing the build cache"):
        _build_tiny(tmp_path)


def test_concurrent_builds_of_one_library_give_one_whole_file(tmp_path, monkeypatch):
    """Four threads build the same library at once: one path, a library that loads, no temporary left."""
    require_tools("gcc")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    src = _tiny_source(tmp_path)
    with ThreadPoolExecutor(4) as pool:
        paths = set(pool.map(lambda _: shared_library.build_shared_library("tiny", [src], [], ["-fPIC"]), range(4)))
    (lib,) = paths
    assert ctypes.CDLL(str(lib)).tiny_answer() == 42
    assert sorted(p.name for p in lib.parent.iterdir()) == ["libtiny.so"]


def test_a_failed_build_leaves_nothing_behind(tmp_path, monkeypatch):
    require_tools("gcc")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    bad = tmp_path / "bad.c"
    bad.write_text("this is not C\n")
    with pytest.raises(RuntimeError, match="building libbad.so failed"):
        shared_library.build_shared_library("bad", [bad], [], ["-fPIC"])
    (entry,) = (tmp_path / "xdg" / "hoverfuse").iterdir()
    assert list(entry.iterdir()) == []
