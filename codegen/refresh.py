"""Regenerate the checked-in kernels under firmware_c/{ekf,bias}/generated/, or check them (``--check``).

Like SymForce's compare_or_update_directory: the test suite runs the check; this rewrites on demand.
"""
from __future__ import annotations

import argparse
import difflib
import sys
from pathlib import Path

from . import generate_bias
from .generate import render

# every generator and the firmware module it writes into: the paper's 4-state kernels, the bias-aware filter's
RENDERERS = (("ekf", render), ("bias", generate_bias.render))

# the firmware folder: each module's kernels go to GENERATED/<module>/generated/<precision>/
GENERATED = Path(__file__).resolve().parent.parent / "firmware_c"
PRECISIONS = ("float", "double")


def _outputs(precision: str):
    """(module, file name, text) of every generated file of one precision."""
    return [(module, name, text) for module, r in RENDERERS for name, text in r(precision).items()]


def differences(root: Path | None = None) -> list[str]:
    """Unified diffs from the copies under root (default GENERATED) to fresh output; empty when identical."""
    root = GENERATED if root is None else Path(root)
    diffs = []
    for precision in PRECISIONS:
        for module, name, text in _outputs(precision):
            path = root / module / "generated" / precision / name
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
        sys.stdout.write("".join(diffs) or "firmware_c/{ekf,bias}/generated is up to date\n")
        return 1 if diffs else 0
    for precision in PRECISIONS:
        for module, name, text in _outputs(precision):
            out = GENERATED / module / "generated" / precision
            out.mkdir(parents=True, exist_ok=True)
            (out / name).write_bytes(text.encode())
            print(f"wrote {out / name}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
