"""The `hoverfuse` command line: one entry point, one subcommand per job.

Each subcommand lives next to the code it drives and registers itself here via ``register(subparsers)``;
modules are imported lazily so that, e.g., ``hoverfuse simulate`` does not need CasADi.

A mistyped subcommand or option ends as argparse ends (exit 2), with the usage of the subcommand it was
given to and a "did you mean" when a name is close (difflib).
"""
from __future__ import annotations

import argparse
import difflib
import importlib
import sys

from hoverfuse.firmware_c.shared_library import NoCompiler  # a C build with no compiler: one line, as below

# subcommand -> module that provides register(subparsers) and sets args.func
SUBCOMMANDS = {
    "generate": "hoverfuse.codegen.cli",
    "simulate": "hoverfuse.pyref.sim.simulator",
    "run": "hoverfuse.pyref.app.run_command",
    "evaluate": "hoverfuse.pyref.evaluation.evaluate",
    "convert": "hoverfuse.pyref.datasets.rosbag",
    "demo": "hoverfuse.pyref.app.demo",
    "export-c-input": "hoverfuse.pyref.app.c_input",
    "calibrate-time": "hoverfuse.pyref.app.time_offset",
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


def did_you_mean(word: str, choices) -> str:
    """word, with ' (did you mean X?)' for the closest of choices when one is close (difflib's 0.6)."""
    close = difflib.get_close_matches(word, list(choices), n=1)
    return f"{word} (did you mean {close[0]}?)" if close else word


def subcommand_parser(parser: argparse.ArgumentParser, command: str) -> argparse.ArgumentParser:
    """The parser build_parser registered for command."""
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return action.choices[command]


def _is_number(arg: str) -> bool:
    try:
        float(arg)
    except ValueError:
        return False
    return True


def unknown_options(sub: argparse.ArgumentParser, args: list[str]) -> list[str]:
    """The options among args (those after the subcommand) that sub does not know, as argparse reads them:
    a long option or a unique prefix of one (with or without =VALUE), a short option with its value
    attached; nothing after "--". A number (-0.5, -1e-3) is left to argparse, which says what it takes."""
    known = [s for a in sub._actions for s in a.option_strings]
    unknown = []
    for arg in args:
        if arg == "--":
            break
        if not arg.startswith("-") or arg == "-" or _is_number(arg):
            continue
        name = arg.split("=", 1)[0]
        if name in known or (name.startswith("--") and any(k.startswith(name) for k in known)):
            continue
        if not arg.startswith("--") and arg[:2] in known:
            continue
        unknown.append(name)
    return unknown


def parse(argv: list[str]) -> argparse.Namespace:
    """argv's namespace; a mistyped name exits 2 with its subcommand's usage and a suggestion."""
    command = next((a for a in argv if not a.startswith("-")), None)
    parser = build_parser(command if command in SUBCOMMANDS else None)
    if command is not None and command not in SUBCOMMANDS:
        parser.error(f"unknown command {did_you_mean(command, SUBCOMMANDS)}; the commands: {', '.join(SUBCOMMANDS)}")
    if command is None:
        return parser.parse_args(argv)
    sub = subcommand_parser(parser, command)
    typos = unknown_options(sub, argv[argv.index(command) + 1:])
    if typos:
        known = [s for a in sub._actions for s in a.option_strings]
        sub.error(f"unrecognized option{'s' if len(typos) > 1 else ''}: "
                  + ", ".join(did_you_mean(t, known) for t in typos))
    args, extra = parser.parse_known_args(argv)
    if extra:
        sub.error(f"unrecognized arguments: {' '.join(extra)}")
    return args


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parse(argv)
    try:
        return int(args.func(args) or 0)
    except (ValueError, FileNotFoundError, OSError, NoCompiler) as exc:
        print(f"hoverfuse {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
