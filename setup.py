"""The wheel's compiled part (the rest of the packaging is pyproject.toml): setuptools' build_ext step also
compiles the C libraries that `hoverfuse run` loads by default (firmware_c/libraries.py's prebuilt()) into
hoverfuse/firmware_c/prebuilt/<key>/, each with its content key beside it, through the same
shared_library.build_shared_library and the same Specs as the bindings, so an installed package loads them
with no compiler. docs/install.md says why setuptools and what an editable install does.
"""
from __future__ import annotations

import importlib
import shutil
import sys
import tempfile
import types
from pathlib import Path

from setuptools import Distribution, setup
from setuptools.command.bdist_wheel import bdist_wheel
from setuptools.command.build_ext import build_ext
from setuptools.errors import SetupError

ROOT = Path(__file__).resolve().parent


def firmware_module(name: str):
    """hoverfuse.firmware_c.<name> from this tree's firmware_c/ (never an installed hoverfuse), imported
    without the rest of the package: libraries.py and shared_library.py need only the standard library."""
    for package, path in (("hoverfuse", []), ("hoverfuse.firmware_c", [str(ROOT / "firmware_c")])):
        stub = types.ModuleType(package)
        stub.__path__ = path
        sys.modules[package] = stub
    return importlib.import_module(f"hoverfuse.firmware_c.{name}")


def compile_prebuilt(dest: Path) -> list[Path]:
    """Every library of libraries.prebuilt() as dest/<key[:16]>/lib<name>.so plus lib<name>.key."""
    libraries, shared = firmware_module("libraries"), firmware_module("shared_library")
    shutil.rmtree(dest, ignore_errors=True)  # a reused build/ folder keeps no library of an older key
    made = []
    with tempfile.TemporaryDirectory() as tmp:
        for i, spec in enumerate(libraries.prebuilt()):
            key = shared.content_key(spec.sources, spec.headers, spec.flags)
            try:
                built = shared.build_shared_library(*spec, out_dir=Path(tmp) / str(i))
            except shared.NoCompiler as exc:
                raise SetupError(f"building the wheel's C libraries needs a C compiler (gcc, or $CC): {exc}")
            lib = dest / key[:16] / built.name
            lib.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(built, lib)
            lib.chmod(0o755)
            shared.write_key(lib, key, shared.key_description(spec.sources, spec.headers, spec.flags))
            made.append(lib)
    return made


class BuildPrebuilt(build_ext):
    """build_ext (the package has no extension module) plus compile_prebuilt into the build folder. An
    editable install compiles nothing: its bindings build into the per-user cache on first use."""

    def run(self):
        super().run()
        if self.inplace or getattr(self, "editable_mode", False):
            return
        for lib in compile_prebuilt(Path(self.build_lib) / "hoverfuse" / "firmware_c" / "prebuilt"):
            print(f"prebuilt {lib.relative_to(self.build_lib)}")


class PlatformWheel(bdist_wheel):
    """Tagged py3-none-<platform>: machine code for this platform that ctypes loads, no CPython ABI."""

    def get_tag(self):
        return "py3", "none", super().get_tag()[2]


class BinaryDistribution(Distribution):
    def has_ext_modules(self):
        return True  # runs build_ext and makes the wheel platform-specific


setup(distclass=BinaryDistribution, cmdclass={"build_ext": BuildPrebuilt, "bdist_wheel": PlatformWheel})
