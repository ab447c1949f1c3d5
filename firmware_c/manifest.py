"""The C modules' source lists, read from each module's sources.mk (the Makefile includes the same files,
CMakeLists.txt parses them): one list per module, so a new .c is one edit.

A manifest holds only ``NAME := files`` and ``NAME += files`` lines (and comments); paths are relative to
the module folder, and those of a ``*_GENERATED*`` name to the module's generated/<precision>/.
"""
from __future__ import annotations

import re
from pathlib import Path

HERE = Path(__file__).resolve().parent
MODULES = ("common", "ekf", "bias", "visual")
# what each module needs besides itself
REQUIRES = {"common": (), "ekf": ("common",), "bias": ("common",), "visual": ("common",)}
LINE = re.compile(r"^([A-Z_]+)\s*([:+])=\s*(.*)$")


def read(module: str, root: Path = HERE) -> dict[str, list[str]]:
    """NAME -> files of root/module/sources.mk, as written (relative paths)."""
    values: dict[str, list[str]] = {}
    for raw in (Path(root) / module / "sources.mk").read_text().splitlines():
        m = LINE.match(raw.split("#", 1)[0].strip())
        if m:
            name, op, files = m.groups()
            values[name] = (values.get(name, []) if op == "+" else []) + files.split()
    return values


def _files(module: str, kind: str, precision: str, root: Path) -> list[Path]:
    values, base, prefix = read(module, root), Path(root) / module, module.upper()
    own = [base / f for f in values.get(f"{prefix}_{kind}", [])]
    gen = [base / "generated" / precision / f for f in values.get(f"{prefix}_GENERATED" + ("" if kind == "SOURCES"
                                                                                         else "_HEADERS"), [])]
    return own + gen


def sources(module: str, precision: str = "float", root: Path = HERE) -> list[Path]:
    """The module's .c files and those of the modules it needs (common first)."""
    return [p for m in (*REQUIRES[module], module) for p in _files(m, "SOURCES", precision, root)]


def headers(module: str, precision: str = "float", root: Path = HERE) -> list[Path]:
    """The module's headers and those of the modules it needs."""
    return [p for m in (*REQUIRES[module], module) for p in _files(m, "HEADERS", precision, root)]


def include_dirs(module: str, precision: str = "float", root: Path = HERE) -> list[Path]:
    """-I folders for the module: its own and its requirements', and its generated kernels'."""
    dirs = [Path(root) / m for m in (*REQUIRES[module], module)]
    return dirs + [d / "generated" / precision for d in dirs if (d / "generated" / precision).is_dir()]


def include_flags(module: str, precision: str = "float", root: Path = HERE) -> list[str]:
    return [f"-I{d}" for d in include_dirs(module, precision, root)]
