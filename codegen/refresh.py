"""Regenerate the checked-in kernels under firmware_c/generated/, or check them (``--check``).

Like SymForce's compare_or_update_directory: the test suite runs the check; this rewrites on demand.
"""
from __future__ import annotations

import argparse
import difflib
import sys
from pathlib import Path

from . import generate_bias
from .generate import render

# every generator: the paper's 4-state kernels, and the bias-aware filter's (issue 11)
RENDERERS = (render, generate_bias.render)

GENERATED = Path(__file__).resolve().parent.parent / "firmware_c" / "generated"
PRECISIONS = ("float", "double")


def differences(root: Path | None = None) -> list[str]:
    """Unified diffs from the copies under root (default GENERATED) to fresh output; empty when identical."""
    root = GENERATED if root is None else Path(root)
    diffs = []
    for precision in PRECISIONS:
        for name, text in (kv for r in RENDERERS for kv in r(precision).items()):
            path = root / precision / name
            old = path.read_text() if path.exists() else ""
            if old != text:
                diffs.append("".join(difflib.unified_diff(
                    old.splitlines(True), text.splitlines(True), f"{path} (checked in)",
                    f"{path} (regenerated)")))
    return diffs


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only compare; exit 1 on a difference")
    args = parser.parse_args(argv)
    if args.check:
        diffs = differences(GENERATED)
        sys.stdout.write("".join(diffs) or "firmware_c/generated is up to date\n")
        return 1 if diffs else 0
    for precision in PRECISIONS:
        out = GENERATED / precision
        out.mkdir(parents=True, exist_ok=True)
        for name, text in (kv for r in RENDERERS for kv in r(precision).items()):
            (out / name).write_bytes(text.encode())
        print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
