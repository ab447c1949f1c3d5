"""One source list per C module: each module's sources.mk (common/, ekf/, bias/, visual/) against the files on
disk, and against what the Makefile (make -n), CMake (its compile_commands.json) and the Python bindings
build; and a .c added with one manifest line reaches all three."""
import json
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from hoverfuse.firmware_c import binding, bias_binding, manifest, visual_binding
from support.tools import copy_firmware, require_tools

FIRMWARE = manifest.HERE
PRECISIONS = ("float", "double")


def listed(root=FIRMWARE):
    """Every file the manifests name (absolute), parsed here with a regex of its own, not manifest.read."""
    files = []
    for module in manifest.MODULES:
        for line in (root / module / "sources.mk").read_text().splitlines():
            m = re.match(r"^([A-Z_]+)\s*[:+]=\s*([^#]*)", line)
            if not m:
                continue
            bases = ([root / module / "generated" / p for p in PRECISIONS] if "_GENERATED" in m.group(1)
                     else [root / module])
            files += [base / f for base in bases for f in m.group(2).split()]
    return files


def test_every_c_and_header_of_the_modules_is_in_exactly_one_manifest():
    on_disk = sorted(p for m in manifest.MODULES for ext in ("*.c", "*.h") for p in (FIRMWARE / m).rglob(ext))
    names = listed()
    assert sorted(names) == on_disk, set(names) ^ set(on_disk)
    assert len(names) == len(set(names)), "a file is listed twice"


def _make_sources(root, target):
    """The .c files `make -n` compiles for a target (nothing is built)."""
    out = subprocess.run(["make", "-n", "-B", "-C", str(root), target], capture_output=True, text=True, check=True)
    return sorted(root / src for src in re.findall(r" -c (\S+\.c) -o ", out.stdout))


def _expected(modules, precision, root=FIRMWARE):
    return sorted(set(p for m in modules for p in manifest.sources(m, precision, root)))


def test_the_makefile_compiles_the_manifests_sources():
    require_tools("make")
    assert _make_sources(FIRMWARE, "build/float/libhoverfuse.a") == _expected(manifest.MODULES, "float")
    assert _make_sources(FIRMWARE, "PRECISION=double") == _expected(("ekf", "bias"), "double")
    assert _make_sources(FIRMWARE, "build/arm/libhoverfuse.a") == _expected(manifest.MODULES, "float")


def _cmake_sources(root, build, *options):
    subprocess.run(["cmake", "-S", str(root), "-B", str(build), "-DCMAKE_EXPORT_COMPILE_COMMANDS=ON",
                    "-DHOVERFUSE_EXAMPLES=OFF", *options], capture_output=True, text=True, check=True)
    return sorted(Path(c["file"]) for c in json.loads((build / "compile_commands.json").read_text()))


def test_cmake_compiles_the_manifests_sources(tmp_path):
    require_tools("cmake")
    assert _cmake_sources(FIRMWARE, tmp_path / "f") == _expected(manifest.MODULES, "float")
    assert _cmake_sources(FIRMWARE, tmp_path / "d", "-DHOVERFUSE_DOUBLE=ON") == _expected(("ekf", "bias"), "double")


def test_the_bindings_build_the_manifests_sources():
    for precision in PRECISIONS:
        assert sorted(binding.c_sources(precision)) == _expected(("ekf",), precision)
        assert sorted(manifest.sources("bias", precision)) == _expected(("bias",), precision)
    assert sorted(visual_binding.VISUAL_SOURCES) == _expected(("visual",), "float")
    assert all(p.exists() for m in manifest.MODULES for p in manifest.headers(m))
    assert bias_binding.manifest is manifest  # bias_binding.build reads the same lists


def test_a_new_source_is_one_manifest_line(tmp_path):
    """Copy the firmware, add visual/hf_extra.c and one VISUAL_SOURCES line: Make, CMake and the bindings'
    manifest reader all pick it up."""
    require_tools("make")
    work = tmp_path / "firmware_c"
    copy_firmware(work)
    (work / "visual" / "hf_extra.c").write_text("int hf_extra_answer(void);\nint hf_extra_answer(void) { return 42; }\n")
    with open(work / "visual" / "sources.mk", "a") as f:
        f.write("VISUAL_SOURCES += hf_extra.c\n")
    extra = work / "visual" / "hf_extra.c"
    assert extra in manifest.sources("visual", root=work)
    assert extra in _make_sources(work, "build/float/libhoverfuse.a")
    if shutil.which("cmake"):
        assert extra in _cmake_sources(work, tmp_path / "cm")
