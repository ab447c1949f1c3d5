"""docs/figures.md, the one generated file of measured figures: what the benches print, recorded.

Every bench in bench/ ends with

    if __name__ == "__main__":
        from figures import run_and_record
        sys.exit(run_and_record(main, __file__))

``run_and_record`` takes its own options off the command line (``--no-record``: print only; ``--section
NAME``: the section's name, by default the script's name and its arguments), runs the bench's ``main`` with
its standard output copied, and when ``main`` returns 0 replaces that section of docs/figures.md, and only
it, with what was printed, the exact command, the date, the machine and the git commit. A bench that fails
or is interrupted records nothing. The file is rewritten whole, through a temporary file renamed over it
(atomic on POSIX), under a lock, so two benches finishing together cannot lose each other's section.

What is printed is kept as printed: markdown table rows (lines starting with ``|``) verbatim, ``## Title``
lines as sub-headings with their own anchor, every other run of lines in a text block.
"""
from __future__ import annotations

import contextlib
import datetime
import hashlib
import io
import os
import platform
import re
import shlex
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
FIGURES = REPO / "docs" / "figures.md"
TITLE = "# Figures measured by the benches"
BEGIN, END = "<!-- begin section: {} -->", "<!-- end section: {} -->"
SECTION_RE = re.compile(r"^<!-- begin section: (.+?) -->\n(.*?)^<!-- end section: \1 -->\n", re.M | re.S)
MARKER_RE = re.compile(r"^<!-- (begin|end) section: (.+?) -->$", re.M)
OWN_FLAGS = "--no-record: print only, leave docs/figures.md as it is; --section NAME: record under NAME"


@dataclass(frozen=True)
class Run:
    """One bench run: its section's name, the command that reproduces it, where and when it ran."""
    key: str
    command: str
    date: str
    seconds: float
    commit: str
    machine: str


def anchor(text: str) -> str:
    """A link anchor: lower case, every run of other characters than letters and digits one '-'."""
    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-")


def table_anchor(key: str, title: str) -> str:
    """The anchor of a table titled ``title``: the title up to its first '(', ',' or ':' (the rest carries
    figures that change with the arguments), after the section's anchor."""
    return f"{anchor(key)}--{anchor(re.split(r'[(,:]', title, maxsplit=1)[0])}"


# ------------------------------------------------------------------------------------------ rendering

def _blocks(lines: list[str]):
    """(kind, lines) runs of the printed lines: 'table' rows, 'heading' titles, 'text', 'blank'."""
    def kind(line: str) -> str:
        if not line.strip():
            return "blank"
        if line.startswith("## "):
            return "heading"
        return "table" if line.lstrip().startswith("|") else "text"
    run: list[str] = []
    for line in lines:
        k = kind(line)
        if run and (k != kind(run[-1]) or k == "heading"):
            yield kind(run[-1]), run
            run = []
        run.append(line)
    if run:
        yield kind(run[-1]), run


def render_output(key: str, printed: str) -> str:
    """The printed text as markdown: tables as they are, ``## `` titles as anchored sub-headings, the rest
    fenced (fixed-width columns and plain lines keep their layout)."""
    out: list[str] = []
    seen: dict[str, int] = {}
    for kind, lines in _blocks(printed.rstrip("\n").splitlines()):
        if kind == "heading":
            title = lines[0][3:].strip()
            ident = table_anchor(key, title)
            seen[ident] = seen.get(ident, 0) + 1
            ident += f"-{seen[ident]}" if seen[ident] > 1 else ""  # a repeated title: -2, -3, ...
            out.append(f'### <a id="{ident}"></a>{title}')
        elif kind == "table":
            out.append("\n".join(line.rstrip() for line in lines))
        elif kind == "text":
            fence = "````" if any("```" in line for line in lines) else "```"
            out.append("\n".join([fence + "text", *(line.rstrip() for line in lines), fence]))
    return "\n\n".join(out)


def render_section(run: Run, printed: str) -> str:
    """A whole section, its begin and end markers included."""
    minutes, seconds = divmod(round(run.seconds), 60)
    took = f"{minutes} min {seconds} s" if minutes else f"{seconds} s"
    lines = [BEGIN.format(run.key), f'## <a id="{anchor(run.key)}"></a>{run.key}', "",
             f"- command: `{run.command}`",
             f"- date: {run.date} (took {took})",
             f"- commit: {run.commit}",
             f"- machine: {run.machine}"]
    body = render_output(run.key, printed)
    return "\n".join(lines + ([""] + [body] if body else []) + [END.format(run.key)]) + "\n"


def render_file(sections: dict[str, str]) -> str:
    """The banner (generated, by which commands) and every section, in the order of their names."""
    commands = []
    for key in sorted(sections):
        found = re.search(r"^- command: `(.*)`$", sections[key], re.M)
        commands.append(f"- [{key}](#{anchor(key)}): `{found.group(1) if found else '?'}`")
    banner = [TITLE, "",
              "<!-- Generated by bench/figures.py. Do not edit: re-run the bench instead. -->",
              "This file is generated: every section below is what one bench command printed, recorded by",
              "`bench/figures.py` with the command, the date, the machine and the commit it ran on. Running a",
              "command again replaces its own section and leaves the others as they are (`--no-record` prints",
              "without recording). The README and the other docs describe and link here; they quote no",
              "measured figure themselves. The commands:", "", *commands, ""]
    return "\n".join(banner) + "".join("\n" + sections[key] for key in sorted(sections))


def parse_sections(text: str, source: str = "docs/figures.md") -> dict[str, str]:
    """{name: section text, markers included} of a figures file; ValueError when the markers do not pair
    up (a file edited by hand), so that nothing is overwritten on a guess."""
    sections = {m.group(1): m.group(0) for m in SECTION_RE.finditer(text)}
    markers = MARKER_RE.findall(text)
    if len(markers) != 2 * len(sections) or len(sections) != len(SECTION_RE.findall(text)):
        raise ValueError(f"{source}: unpaired or repeated section markers; fix or delete the file, then re-run")
    return sections


# ------------------------------------------------------------------------------------------- writing

@contextlib.contextmanager
def _locked(path: Path):
    """An exclusive lock for the read-modify-write of ``path`` (a lock file in the temp folder: the
    figures file itself is replaced, so it cannot carry the lock)."""
    import fcntl

    digest = hashlib.sha1(str(path.resolve()).encode()).hexdigest()[:16]
    with open(Path(tempfile.gettempdir()) / f"hoverfuse-figures-{digest}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        yield


def write_atomic(path: Path, text: str) -> None:
    """``path`` holds either its old text or ``text``, never a part: a temporary file in the same folder,
    flushed to disk, then renamed over it."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def record(path: Path, run: Run, printed: str) -> None:
    """Replace (or add) ``run.key``'s section of the figures file at ``path``; the others stay."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with _locked(path):
        sections = parse_sections(path.read_text(encoding="utf-8"), str(path)) if path.exists() else {}
        sections[run.key] = render_section(run, printed)
        write_atomic(path, render_file(sections))


# --------------------------------------------------------------------------------- where and when

def _first_line(cmd: list[str]) -> str | None:
    try:
        out = subprocess.run(cmd, capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.TimeoutExpired):
        return None
    lines = (out.stdout or out.stderr).strip().splitlines()
    return lines[0].strip() if out.returncode == 0 and lines else None


def _cpu_model() -> str:
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith(("model name", "hardware", "cpu model")):
                return line.split(":", 1)[1].strip()
    return platform.processor() or platform.machine()


def _os_name() -> str:
    pretty = ""
    with contextlib.suppress(OSError):
        found = re.search(r'^PRETTY_NAME="?([^"\n]*)"?', Path("/etc/os-release").read_text(), re.M)
        pretty = f" ({found.group(1)})" if found else ""
    return f"{platform.system()} {platform.release()}{pretty}"


def machine() -> str:
    """Architecture (uname -m), CPU model and cores, the load at the start, OS, Python and the versions that shape the figures."""
    load = " ".join(f"{x:.2f}" for x in os.getloadavg()) if hasattr(os, "getloadavg") else "unknown"
    packages = []
    for name in ("numpy", "opencv-python-headless", "casadi"):
        with contextlib.suppress(metadata.PackageNotFoundError):
            packages.append(f"{name} {metadata.version(name)}")
    tools = [f"{t}: {_first_line([t, '--version']) or 'not found'}"
             for t in ("gcc", "arm-none-eabi-gcc", "qemu-system-arm", "valgrind")]
    return (f"{platform.machine()}, {_cpu_model()}, {os.cpu_count()} cores (load average {load} at the start); {_os_name()}; "
            f"Python {platform.python_version()}; " + "; ".join(packages + tools))


def commit() -> str:
    """HEAD's short hash, and whether the code differs from it (docs/ and README.md aside: prose does not
    change a figure)."""
    head = _first_line(["git", "-C", str(REPO), "rev-parse", "--short=12", "HEAD"])
    if head is None:
        return "unknown (not a git checkout)"
    status = subprocess.run(["git", "-C", str(REPO), "status", "--porcelain", "--untracked-files=no", "--",
                             ".", ":!docs", ":!README.md"], capture_output=True, text=True).stdout
    return head + (" with uncommitted changes" if status.strip() else "")


# ------------------------------------------------------------------------------------- the entry

class _Tee(io.TextIOBase):
    """Writes go to the terminal as they come and into a copy for the record."""

    def __init__(self, terminal):
        self.terminal, self.copy = terminal, io.StringIO()

    def write(self, s: str) -> int:
        self.copy.write(s)
        return self.terminal.write(s)

    def flush(self) -> None:
        self.terminal.flush()

    def isatty(self) -> bool:
        return self.terminal.isatty()

    @property
    def encoding(self):
        return getattr(self.terminal, "encoding", "utf-8")


def split_own_flags(argv: list[str]) -> tuple[list[str], bool, str | None]:
    """(the bench's own arguments, record?, section name) of a command line; the bench's arguments after a
    bare ``--`` (passed through to another command) are left alone."""
    cut = argv.index("--") if "--" in argv else len(argv)
    head, tail, rest, do_record, name = argv[:cut], argv[cut:], [], True, None
    i = 0
    while i < len(head):
        if head[i] == "--no-record":
            do_record = False
        elif head[i] == "--section" and i + 1 < len(head):
            name, i = head[i + 1], i + 1
        elif head[i].startswith("--section="):
            name = head[i].split("=", 1)[1]
        else:
            rest.append(head[i])
        i += 1
    return rest + tail, do_record, name


def run_and_record(main, script: str, path: Path = FIGURES) -> int:
    """Run a bench's ``main()`` (it reads ``sys.argv``) and record what it printed; see the module's text."""
    stem = Path(script).stem
    args, do_record, name = split_own_flags(sys.argv[1:])
    key = name or " ".join([stem, *args])
    command = shlex.join(["python", f"bench/{stem}.py", *args, *(["--section", name] if name else [])])
    sys.argv[1:] = args
    if "-h" in args or "--help" in args:
        print(f"bench/figures.py options: {OWN_FLAGS}")
    date = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
    host, head = (machine(), commit()) if do_record else ("", "")  # before the run: its load, its commit
    start, tee = time.monotonic(), _Tee(sys.stdout)
    with contextlib.redirect_stdout(tee):
        status = main() or 0
    if status == 0 and do_record:
        record(path, Run(key, command, date, time.monotonic() - start, head, host), tee.copy.getvalue())
        print(f"recorded in {path.relative_to(REPO) if path.is_relative_to(REPO) else path}, "
              f"section {key!r}", file=sys.stderr)
    return status
