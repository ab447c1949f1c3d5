"""The ctypes build cache (firmware_c/shared_library.py, behind every binding's build()) is keyed by the
compiler too: a library built by another CC, or by the same path after a compiler upgrade, is never
silently reused."""
import os
import shutil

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


def test_a_missing_compiler_is_a_clear_error(monkeypatch):
    monkeypatch.setenv("CC", "no-such-compiler-hoverfuse")
    assert shutil.which("no-such-compiler-hoverfuse") is None
    with pytest.raises(RuntimeError, match="no C compiler"):
        binding.build("float")
