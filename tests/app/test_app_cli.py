"""`hoverfuse` on mistyped names: the stderr of cli.main is compared with the usage of the subcommand the
typo was given to (argparse's own format_usage of that subparser, and its first line written out) and
with the expected "did you mean" (difflib over that subcommand's option strings, or over the commands);
the exit code with argparse's 2. Nothing runs: every case stops in parsing."""
import argparse

import pytest

from hoverfuse.pyref.app import cli


@pytest.fixture(autouse=True)
def fixed_width(monkeypatch):
    monkeypatch.setenv("COLUMNS", "100")  # argparse wraps the usage to the terminal's width


def parse_error(capsys, argv) -> list[str]:
    """stderr's lines after cli.main(argv) exits 2."""
    with pytest.raises(SystemExit) as stop:
        cli.main(argv)
    assert stop.value.code == 2
    return capsys.readouterr().err.splitlines()


def usage(command: str) -> list[str]:
    return cli.subcommand_parser(cli.build_parser(command), command).format_usage().splitlines()


@pytest.mark.parametrize("argv, first_usage_line, error", [
    (["simulate", "out", "--duraton", "3"], "usage: hoverfuse simulate [-h] [--duration DURATION]",
     "hoverfuse simulate: error: unrecognized option: --duraton (did you mean --duration?)"),
    (["run", "seq", "--ot", "out"], "usage: hoverfuse run [-h] --out OUT [--jobs JOBS]",
     "hoverfuse run: error: unrecognized option: --ot (did you mean --out?)"),
    (["run", "seq", "--out", "o", "--visul-mode=paper"], "usage: hoverfuse run [-h] --out OUT [--jobs JOBS]",
     "hoverfuse run: error: unrecognized option: --visul-mode (did you mean --visual-mode?)"),
    (["evaluate", "r", "--groundtruth", "s", "--pears", "vqf"], "usage: hoverfuse evaluate [-h]",
     "hoverfuse evaluate: error: unrecognized option: --pears (did you mean --peers?)"),
    (["export-c-input", "seq", "dir", "--rw"], "usage: hoverfuse export-c-input [-h] [--raw] [--overwrite]",
     "hoverfuse export-c-input: error: unrecognized option: --rw (did you mean --raw?)"),
    (["convert", "a.bag", "out", "--overwite", "--imu-topc", "/imu"], "usage: hoverfuse convert [-h]",
     "hoverfuse convert: error: unrecognized options: --overwite (did you mean --overwrite?), "
     "--imu-topc (did you mean --imu-topic?)"),
])
def test_a_mistyped_option_gets_its_subcommands_usage_and_a_suggestion(capsys, argv, first_usage_line, error):
    err = parse_error(capsys, argv)
    expected = usage(argv[0])
    assert err[:len(expected)] == expected and err[0].startswith(first_usage_line)
    assert err[len(expected):] == [error]


@pytest.mark.parametrize("argv, error", [
    (["simulate", "out", "--zzqqxx"], "hoverfuse simulate: error: unrecognized option: --zzqqxx"),
    (["run", "seq", "--out", "o", "-q"], "hoverfuse run: error: unrecognized option: -q"),
    (["demo", "--banana"], "hoverfuse demo: error: unrecognized option: --banana"),
])
def test_no_suggestion_when_no_option_is_close(capsys, argv, error):
    err = parse_error(capsys, argv)
    assert err[-1] == error and "did you mean" not in "\n".join(err)
    assert err[:-1] == usage(argv[0])


def test_known_forms_are_not_typos(capsys):
    """An unambiguous prefix (argparse's abbreviation), --opt=value, a negative value and anything after "--"
    are not flagged: the parse goes on to argparse's own check (here: a bad choice, in run's usage)."""
    err = parse_error(capsys, ["run", "seq", "--out=o", "--visual-mod", "nope", "--initial-yaw", "-0.5"])
    assert err[:-1] == usage("run")
    assert err[-1].startswith("hoverfuse run: error: argument --visual-mode: invalid choice: 'nope'")
    assert cli.unknown_options(cli.subcommand_parser(cli.build_parser("run"), "run"),
                               ["--out=o", "--visual-mod", "x", "--", "--not-an-option"]) == []
    short = argparse.ArgumentParser()
    short.add_argument("-j", "--jobs")
    assert cli.unknown_options(short, ["-j4", "--jo", "3", "-5", "-.5", "-"]) == []
    assert cli.unknown_options(short, ["-k4", "--jobz=3", "-1e-3", "-inf"]) == ["-k4", "--jobz"]


def test_an_extra_argument_gets_its_subcommands_usage(capsys):
    err = parse_error(capsys, ["simulate", "out", "more"])
    assert err[:-1] == usage("simulate") and err[-1] == "hoverfuse simulate: error: unrecognized arguments: more"


@pytest.mark.parametrize("command, error", [
    ("rn", "hoverfuse: error: unknown command rn (did you mean run?); the commands: "
           "generate, simulate, run, evaluate, convert, demo, export-c-input, calibrate-time"),
    ("simulat", "hoverfuse: error: unknown command simulat (did you mean simulate?); the commands: "
                "generate, simulate, run, evaluate, convert, demo, export-c-input, calibrate-time"),
    ("export-c", "hoverfuse: error: unknown command export-c (did you mean export-c-input?); the commands: "
                 "generate, simulate, run, evaluate, convert, demo, export-c-input, calibrate-time"),
    ("xyzzy", "hoverfuse: error: unknown command xyzzy; the commands: "
              "generate, simulate, run, evaluate, convert, demo, export-c-input, calibrate-time"),
])
def test_a_mistyped_subcommand_gets_a_suggestion(capsys, command, error):
    err = parse_error(capsys, [command, "x"])
    assert err == ["usage: hoverfuse [-h] COMMAND ...", error]
