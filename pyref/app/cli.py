"""The `hoverfuse` command line: one entry point, one subcommand per job.

Each subcommand lives next to the code it drives and registers itself here via ``register(subparsers)``;
modules are imported lazily so that, e.g., ``hoverfuse simulate`` does not need CasADi.
"""
from __future__ import annotations

import argparse
import importlib
import sys

# subcommand -> module that provides register(subparsers) and sets args.func
SUBCOMMANDS = {
    "generate": "hoverfuse.codegen.cli",
    "simulate": "hoverfuse.pyref.sim.simulator",
    "run": "hoverfuse.pyref.app.run_command",
    "evaluate": "hoverfuse.pyref.evaluation.evaluate",
    "convert": "hoverfuse.pyref.datasets.rosbag",
    "demo": "hoverfuse.pyref.app.demo",
}


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="hoverfuse", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, module in SUBCOMMANDS.items():
        if only is not None and name != only:
            sub.add_parser(name, help=f"(see hoverfuse {name} --help)")
            continue
        importlib.import_module(module).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    command = next((a for a in argv if not a.startswith("-")), None)
    parser = build_parser(command if command in SUBCOMMANDS else None)
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ValueError, FileNotFoundError, OSError) as exc:
        print(f"hoverfuse {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
