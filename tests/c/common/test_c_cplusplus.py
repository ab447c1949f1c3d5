"""The C library from C++ and under strict warnings, as a flight controller's build meets it: every public
header (the generated kernels' too) declares its names inside extern "C" and compiles alone with g++
-Wall -Wextra -Werror; a C++ program that takes the address of every public function links against the
objects gcc compiled (without extern "C", g++ would look for mangled names: an undefined reference); and
every runtime and kernel source compiles with -Wpedantic -Wconversion -Wdouble-promotion -Wshadow -Wundef
-Wmissing-prototypes -Werror."""
import re
import subprocess

import pytest

from hoverfuse.firmware_c import manifest
from support.c_headers import declarations, public_headers
from support.tools import require_tools

STRICT = ["-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Wconversion", "-Wdouble-promotion", "-Wshadow", "-Wundef",
          "-Wmissing-prototypes", "-Werror", "-ffp-contract=off"]
CXX = ["g++", "-std=c++11", "-Wall", "-Wextra", "-Werror"]
FILTERS = ("ekf", "bias")


def headers():
    """(module, header) of every public header and every generated kernel header (float)."""
    kernels = [(m, h) for m in FILTERS for h in manifest.headers(m) if "generated" in h.parts]
    return public_headers() + kernels


def include_flags(precision="float"):
    modules = (*FILTERS, "visual") if precision == "float" else FILTERS
    flags = {f for m in modules for f in manifest.include_flags(m, precision)}
    return sorted(flags) + [f"-I{manifest.HERE}"] + (["-DHF_DOUBLE"] if precision == "double" else [])


def run(cmd, **kw):
    result = subprocess.run(list(map(str, cmd)), capture_output=True, text=True, **kw)
    assert result.returncode == 0, f"{' '.join(map(str, cmd))}\n{result.stderr[-3000:]}"
    return result.stdout


@pytest.mark.parametrize("module,header", headers(), ids=lambda x: getattr(x, "name", x))
def test_every_header_declares_inside_extern_c(module, header):
    code = re.sub(r"/\*.*?\*/", "", header.read_text(), flags=re.S)
    opened, closed = code.find('extern "C" {'), code.rfind("#ifdef __cplusplus\n}")
    first = min((code.find(name) for _, name in declarations(code)), default=len(code))
    assert 0 <= opened < first and closed > opened, header.name


@pytest.mark.parametrize("precision", ["float", "double"])
def test_every_header_compiles_alone_as_cplusplus(tmp_path, precision):
    require_tools("g++")
    chosen = [h for m, h in headers() if precision == "float" or m in (*FILTERS, "common")]
    chosen += [manifest.HERE / "hoverfuse.h"]
    for header in chosen:
        tu = tmp_path / f"{header.stem}.cpp"
        tu.write_text(f'#include "{header.name}"\n')
        run([*CXX, "-fsyntax-only", *include_flags(precision), tu])


def public_functions():
    """Every function a public header declares (objects such as hf_ekf_default_settings left out)."""
    names = []
    for _, header in public_headers():
        code = re.sub(r"/\*.*?\*/", "", header.read_text(), flags=re.S)
        names += [n for _, n in declarations(code) if re.search(rf"\b{n}\s*\(", code)]
    return sorted(set(names))


def test_a_cplusplus_program_links_every_public_function(tmp_path):
    require_tools("gcc", "g++")
    objects = []
    for source in sorted({s for m in (*FILTERS, "visual") for s in manifest.sources(m)}):
        obj = tmp_path / f"{source.stem}.o"
        run(["gcc", "-std=c99", "-O1", "-ffp-contract=off", *include_flags(), "-c", source, "-o", obj])
        objects.append(obj)
    names = public_functions()
    table = ",\n".join(f"    reinterpret_cast<void (*)(void)>(&{n})" for n in names)
    includes = "".join(f'#include "{h.name}"\n' for _, h in public_headers())
    (tmp_path / "main.cpp").write_text(
        '#include <cstdio>\n#include "hoverfuse.h"\n' + includes +
        f"static void (*const every[])(void) = {{\n{table}\n}};\n"
        'int main() { std::printf("%u\\n", unsigned(sizeof every / sizeof every[0])); return every[0] ? 0 : 1; }\n')
    run([*CXX, *include_flags(), tmp_path / "main.cpp", *objects, "-lm", "-o", tmp_path / "main"])
    assert int(run([tmp_path / "main"])) == len(names) >= 90  # 100 today: a reader finding none fails


@pytest.mark.parametrize("precision", ["float", "double"])
def test_runtime_and_kernels_compile_with_strict_warnings(precision):
    require_tools("gcc")
    modules = (*FILTERS, "visual") if precision == "float" else FILTERS
    for source in sorted({s for m in modules for s in manifest.sources(m, precision)}):
        run(["gcc", *STRICT, *include_flags(precision), "-c", source, "-o", "/dev/null"])
