"""Issue 15 item 6: every option of every sub-command says what it is and, where it has one,
its default (`--help`); `swerve --version`; `python -m swerve`; graphs by name. In-process
calls of main() (parsing only), plus one real `python -m swerve` process."""

from __future__ import annotations

import argparse
import subprocess
import sys

import pytest

from swerve import __version__
from swerve.services import cli


def _parsers():
    """(prog, parser) for the whole tree of `swerve --help`, grafted sub-commands included."""
    todo = [cli._build()]
    seen = []
    while todo:
        p = todo.pop()
        seen.append(p)
        for a in p._actions:
            if isinstance(a, argparse._SubParsersAction):
                todo.extend(sp for sp in a.choices.values() if sp not in seen and sp not in todo)
    return seen


PARSERS = _parsers()


def test_the_tree_holds_every_command():
    progs = {p.prog for p in PARSERS}
    for prog in ("swerve run", "swerve launch", "swerve solve hji", "swerve solve partition",
                 "swerve robot-sim", "swerve stop", "swerve plot", "swerve service",
                 "swerve cricket-sim", "swerve check-hw", "swerve experiment left-turn-region",
                 "swerve experiment time-to-capture", "swerve experiment nash",
                 "swerve experiment fuzzy", "swerve experiment static-game",
                 "swerve experiment sensors"):
        assert prog in progs, prog


@pytest.mark.parametrize("parser", PARSERS, ids=lambda p: p.prog)
def test_every_option_has_help_and_its_default_shows(parser):
    for a in parser._actions:
        if isinstance(a, (argparse._HelpAction, argparse._SubParsersAction)):
            continue
        assert a.help, f"{parser.prog}: {a.option_strings or a.dest} has no help text"
    text = parser.format_help()
    for a in parser._actions:
        # a flag (no argument: --headless, --no-figures) has no default to show
        shows = a.nargs != 0 and a.default not in (None, [], argparse.SUPPRESS) and \
            not isinstance(a, (argparse._HelpAction, argparse._VersionAction,
                               argparse._SubParsersAction))
        if shows and a.option_strings:
            helptext = parser._get_formatter()._expand_help(a) if a.help else ""
            assert "default" in helptext, f"{parser.prog} {a.option_strings}: no default shown"
    assert "usage:" in text


def test_version(capsys):
    from importlib.metadata import version

    assert cli.main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"swerve {__version__}"
    assert __version__ == version("swerve")  # the package metadata says the same


def test_help_exits_0(capsys):
    assert cli.main(["--help"]) == 0
    assert "cricket-sim" in capsys.readouterr().out  # grafted sub-commands listed
    assert cli.main(["experiment", "--help"]) == 0
    out = capsys.readouterr().out
    assert "left-turn-region" in out and "time-to-capture" in out


@pytest.mark.parametrize("argv", [["--log-level"], ["--log-level", "LOUD", "run"],
                                  ["experiment"], ["launch", "no-such-graph", "--machine", "a"],
                                  ["run", "--graph", "no-such-graph"]])
def test_bad_lines_are_one_line_exit_2(argv, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("swerve: error: "), err
    assert list(tmp_path.iterdir()) == []


def test_graphs_by_name_from_any_folder(tmp_path, monkeypatch):
    from swerve.services.graph_loader import DEPLOY, find_graph

    monkeypatch.chdir(tmp_path)
    assert find_graph("two-computer") == DEPLOY / "two-computer.toml"
    assert find_graph("two-computer.toml") == DEPLOY / "two-computer.toml"
    assert find_graph("deploy/left-turn.toml") == DEPLOY / "left-turn.toml"
    mine = tmp_path / "two-computer.toml"
    mine.write_text("")
    assert find_graph("two-computer.toml").resolve() == mine  # a file of that name here comes first


def test_log_level_is_taken_from_anywhere(monkeypatch):
    from swerve.services import logs

    monkeypatch.delenv(logs.LEVEL_ENV, raising=False)
    assert cli._log_level(["run", "--log-level", "info", "--headless"]) == ["run", "--headless"]
    assert logs.level() == "INFO"
    assert cli._log_level(["--log-level=DEBUG", "run", "--", "--log-level"]) == \
        ["run", "--", "--log-level"]
    assert logs.level() == "DEBUG"


def test_python_dash_m_swerve(tmp_path):
    p = subprocess.run([sys.executable, "-m", "swerve", "--version"], capture_output=True,
                       text=True, cwd=tmp_path, timeout=60)
    assert p.returncode == 0 and p.stdout.strip() == f"swerve {__version__}", p.stderr
