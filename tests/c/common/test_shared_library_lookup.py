"""Where shared_library.build_shared_library finds a library before it asks for a compiler: the wheel's
prebuilt one (its key written beside it compared with the sources' and flags' key), then the per-user cache
(a build by any compiler when none is on PATH). Each case compares the path it returns, or the one-line
NoCompiler, with what was built or planted beforehand; a missing compiler is CC naming no program."""
import ctypes
import shutil

import pytest

from support.tools import require_tools
from hoverfuse.firmware_c import libraries, shared_library

NO_CC = "no-such-compiler-hoverfuse"


def _tiny(folder, answer=42):
    src = folder / "tiny.c"
    src.write_text(f"int tiny_answer(void) {{ return {answer}; }}\n")
    return [src], [], ["-fPIC", "-O1"]


@pytest.fixture
def private_cache(tmp_path, monkeypatch):
    """An empty per-user cache and the default compiler (gcc)."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    monkeypatch.delenv("CC", raising=False)
    return tmp_path / "xdg" / "hoverfuse"


def test_a_cached_build_loads_without_a_compiler(tmp_path, monkeypatch, private_cache):
    """Built with gcc, then found with CC naming no program: the same file, and it loads."""
    require_tools("gcc")
    built = shared_library.build_shared_library("tiny", *_tiny(tmp_path))
    assert built.parent.parent == private_cache
    monkeypatch.setenv("CC", NO_CC)
    assert shutil.which(NO_CC) is None
    assert shared_library.build_shared_library("tiny", *_tiny(tmp_path)) == built
    assert ctypes.CDLL(str(built)).tiny_answer() == 42


def test_an_edited_source_is_never_found_in_the_cache(tmp_path, monkeypatch, private_cache):
    """A stale cache entry (the source changed since) is another key: with no compiler, the one-line error."""
    require_tools("gcc")
    shared_library.build_shared_library("tiny", *_tiny(tmp_path))
    monkeypatch.setenv("CC", NO_CC)
    with pytest.raises(shared_library.NoCompiler) as err:
        shared_library.build_shared_library("tiny", *_tiny(tmp_path, answer=43))
    message = str(err.value)
    assert "\n" not in message and "--backend python --visual-backend python" in message
    assert f"no C compiler {NO_CC!r}" in message and "libtiny.so" in message


def test_a_planted_cache_entry_is_refused_without_a_compiler_too(tmp_path, monkeypatch, private_cache):
    require_tools("gcc")
    built = shared_library.build_shared_library("tiny", *_tiny(tmp_path))
    built.chmod(0o666)
    monkeypatch.setenv("CC", NO_CC)
    with pytest.raises(RuntimeError, match="refusing the build cache"):
        shared_library.build_shared_library("tiny", *_tiny(tmp_path))


def _plant_prebuilt(tmp_path, monkeypatch, key_line=None):
    """libtiny.so built into tmp_path/built, copied to a prebuilt folder (shared_library.PREBUILT patched)
    as setup.py lays it out, with key_line (default: the right key) written beside it."""
    sources, headers, flags = _tiny(tmp_path)
    built = shared_library.build_shared_library("tiny", sources, headers, flags, out_dir=tmp_path / "built")
    key = shared_library.content_key(sources, headers, flags)
    lib = tmp_path / "prebuilt" / key[:16] / "libtiny.so"
    lib.parent.mkdir(parents=True)
    shutil.copyfile(built, lib)
    shared_library.write_key(lib, key_line or key, shared_library.key_description(sources, headers, flags))
    monkeypatch.setattr(shared_library, "PREBUILT", tmp_path / "prebuilt")
    return lib


def test_a_prebuilt_library_is_found_by_its_key(tmp_path, monkeypatch, private_cache):
    """With the key beside it: found, with no compiler and an empty cache, and nothing is built."""
    require_tools("gcc")
    lib = _plant_prebuilt(tmp_path, monkeypatch)
    monkeypatch.setenv("CC", NO_CC)
    assert shared_library.build_shared_library("tiny", *_tiny(tmp_path)) == lib
    assert ctypes.CDLL(str(lib)).tiny_answer() == 42
    assert not private_cache.exists()
    with pytest.raises(shared_library.NoCompiler):  # another source: not the prebuilt one
        shared_library.build_shared_library("tiny", *_tiny(tmp_path, answer=7))


def test_a_prebuilt_library_with_another_key_is_not_used(tmp_path, monkeypatch, private_cache):
    """The folder name matches but the whole key written beside it does not: built as without one."""
    require_tools("gcc")
    lib = _plant_prebuilt(tmp_path, monkeypatch, key_line="0" * 64)
    got = shared_library.build_shared_library("tiny", *_tiny(tmp_path))
    assert got != lib and got.parent.parent == private_cache


def test_the_key_is_the_same_wherever_firmware_c_is(tmp_path, monkeypatch):
    """The bias filter's key computed with firmware_c at another path (its -I flags and file names moved
    there, and shared_library.HERE with them) is the key here: a wheel's key holds once installed."""
    spec = libraries.bias("float")
    here = str(shared_library.HERE)
    moved = tmp_path / "site-packages" / "hoverfuse" / "firmware_c"
    shutil.copytree(here, moved, ignore=shutil.ignore_patterns("build", "__pycache__"))
    key = shared_library.content_key(spec.sources, spec.headers, spec.flags)
    monkeypatch.setattr(shared_library, "HERE", moved)

    def moved_key():
        paths = [[str(p).replace(here, str(moved)) for p in files] for files in (spec.sources, spec.headers)]
        return shared_library.content_key(*paths, [f.replace(here, str(moved)) for f in spec.flags])

    assert moved_key() == key
    (moved / "bias" / "hf_bias.c").write_text("/* edited */\n")
    assert moved_key() != key  # and the key does read the moved files
