"""One output rule for every command that writes a folder (`simulate`, `run`, `convert`, `evaluate`,
`export-c-input`).

- OUT naming an existing file is an error saying so.
- A non-empty OUT is refused unless ``--overwrite``.
- ``--overwrite`` clears what that command writes (the entries its ``owned`` test accepts: a previous
  output of the same command, a run's stale ``eval/``); anything else in OUT is left as it is.
- Nothing is half-written: the command builds in a temporary folder next to OUT (``.OUT.partial-…``),
  which becomes OUT on success (one rename when OUT did not exist; else its old entries move aside and the
  new ones move in, rename by rename) and is removed on failure, leaving OUT as it was.

Usage: ``add_overwrite_argument(parser, "run")`` in a subcommand's register(), and
``with building(out, args.overwrite, "run", owned) as tmp:`` around the work, which writes into ``tmp``.
"""
from __future__ import annotations

import os
import secrets
import shutil
from contextlib import contextmanager
from pathlib import Path
from typing import Callable, Iterator


class OutputError(ValueError):
    """OUT cannot take the command's output (a file, or a non-empty folder without --overwrite)."""


def add_overwrite_argument(parser, command: str) -> None:
    parser.add_argument("--overwrite", action="store_true",
                        help=f"write into a non-empty output folder, replacing what `hoverfuse {command}` "
                             f"wrote there before (anything else is kept)")


def check(out: Path, overwrite: bool, command: str) -> None:
    """Raise OutputError when ``hoverfuse COMMAND`` may not write into ``out``."""
    if out.exists() and not out.is_dir():
        raise OutputError(f"{out} is a file, not a folder: give a folder for the output of hoverfuse {command}")
    if out.is_dir() and any(out.iterdir()) and not overwrite:
        raise OutputError(f"{out} already exists and is not empty: give --overwrite to replace what "
                          f"hoverfuse {command} wrote there, or choose another folder")


def _sibling(out: Path, kind: str) -> Path:
    return out.parent / f".{out.name}.{kind}-{os.getpid()}-{secrets.token_hex(4)}"


@contextmanager
def building(out, overwrite: bool, command: str, owned: Callable[[Path], bool]) -> Iterator[Path]:
    """A fresh temporary folder next to ``out`` to write the output into; on success it becomes ``out``
    (``owned(entry)``: the entries of an existing ``out`` that the command wrote, replaced), on an
    exception it is removed and ``out`` is left as it was."""
    check(Path(out), overwrite, command)
    out = Path(os.path.abspath(out))
    made = [p for p in out.parents if not p.exists()]  # parents made here, removed again on failure
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = _sibling(out, "partial")
    tmp.mkdir()  # mode from the umask, as the folder it becomes
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        for p in made:  # innermost first
            try:
                p.rmdir()
            except OSError:  # no longer empty: someone else's now
                break
        raise
    commit(tmp, out, owned)


def commit(tmp: Path, out: Path, owned: Callable[[Path], bool]) -> None:
    """Make the built folder ``tmp`` the output ``out``: the owned old entries go, the rest stay."""
    if not out.exists():
        os.rename(tmp, out)
        return
    trash = _sibling(out, "old")
    trash.mkdir()
    for entry in list(out.iterdir()):
        if owned(entry) or (tmp / entry.name).exists():
            os.rename(entry, trash / entry.name)
    for entry in list(tmp.iterdir()):
        os.rename(entry, out / entry.name)
    tmp.rmdir()
    shutil.rmtree(trash, ignore_errors=True)
