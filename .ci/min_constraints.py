"""Print a pip constraints file that pins every dependency of pyproject.toml to its declared minimum.

    python .ci/min_constraints.py [--pyproject FILE] [--extra test ...] > constraints.txt

Reads [project] dependencies and the named extras (default: test). Each requirement becomes
``name==X``: X is its ``>=X`` or ``~=X`` lower bound, and an ``==X`` pin stays as it is. A package named
twice (say in dependencies and in an extra) gets the highest of its lower bounds, since both must hold.
A requirement without a lower bound is an error: the minimum leg of .ci/run could not test it.
Only the standard library is used (tomllib, or tomli on Python 3.10), so it runs before anything is installed.
"""
from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

REQUIREMENT = re.compile(r"^\s*([A-Za-z0-9][A-Za-z0-9._-]*)\s*(?:\[[^\]]*\])?\s*([^;]*?)\s*(?:;\s*(.*))?$")
CLAUSE = re.compile(r"^(===|==|~=|>=|<=|!=|>|<)\s*(\S+)$")


def normalized(name: str) -> str:
    """PEP 503: the same project however its name is spelled."""
    return re.sub(r"[-_.]+", "-", name).lower()


def version_key(version: str) -> tuple:
    """Enough of PEP 440 ordering for release numbers like 1.24, 4.8.0.74, 6.0.1."""
    return tuple(int(p) if p.isdigit() else -1 for p in re.split(r"[.+-]", version))


def lower_bound(requirement: str) -> tuple[str, str, str | None]:
    """(name, minimum version, marker) of one PEP 508 requirement string."""
    m = REQUIREMENT.match(requirement)
    if not m:
        raise ValueError(f"cannot parse requirement {requirement!r}")
    name, spec, marker = m.groups()
    pins, lows = [], []
    for clause in filter(None, (c.strip() for c in spec.split(","))):
        c = CLAUSE.match(clause)
        if not c:
            raise ValueError(f"cannot parse {clause!r} in {requirement!r}")
        op, version = c.groups()
        if op in ("==", "==="):
            pins.append(version)
        elif op in (">=", "~="):
            lows.append(version)
    if pins:
        return name, pins[0], marker
    if not lows:
        raise ValueError(f"{requirement!r} declares no lower bound (>=X, ~=X or ==X): "
                         "the minimum-version leg cannot test it")
    return name, max(lows, key=version_key), marker


def constraints(pyproject: Path, extras: list[str]) -> list[str]:
    project = tomllib.loads(pyproject.read_text())["project"]
    requirements = list(project.get("dependencies", []))
    optional = project.get("optional-dependencies", {})
    for extra in extras:
        if extra not in optional:
            raise ValueError(f"pyproject.toml has no extra {extra!r}")
        requirements += optional[extra]
    best: dict[tuple[str, str | None], tuple[str, str]] = {}
    for req in requirements:
        name, version, marker = lower_bound(req)
        key = (normalized(name), marker)
        if key not in best or version_key(version) > version_key(best[key][1]):
            best[key] = (name, version)
    return [f"{name}=={version}" + (f"; {marker}" if marker else "")
            for (_, marker), (name, version) in sorted(best.items(), key=lambda kv: (kv[0][0], kv[0][1] or ""))]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pyproject", type=Path, default=Path(__file__).resolve().parent.parent / "pyproject.toml")
    ap.add_argument("--extra", action="append", help="extra whose requirements to pin (default: test)")
    args = ap.parse_args(argv)
    try:
        lines = constraints(args.pyproject, args.extra or ["test"])
    except ValueError as e:
        print(f"min_constraints: {e}", file=sys.stderr)
        return 1
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
