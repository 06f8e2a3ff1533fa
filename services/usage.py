"""The one-line rule every subcommand shares: bad input is one line on stderr and exit 2 before
any work (argparse would print its usage block), Ctrl-C is exit 130."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Callable

from ..common.errors import SwerveError


class UsageError(SwerveError):
    """A command line the user got wrong."""


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """`--help` shows each option's default (issue 15 item 6), except where there is none to
    show: a flag (False), an option absent unless given (None), or a help text that already
    says where its default comes from ("default: ...")."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if (action.default is None or action.default is False or action.default == []
                or "default" in text or action.default is argparse.SUPPRESS):
            return text
        return super()._get_help_string(action)


class OneLineParser(argparse.ArgumentParser):
    """argparse with the one-line rule, no abbreviated flags (`--ve` must not pass as
    `--ve-hat`) and every option's default in `--help` (HelpFormatter)."""

    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("allow_abbrev", False)
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> None:
        raise UsageError(message)


def check_out(out: Path) -> None:
    """--out must be a new or empty folder we can write to (checked before any work): the one
    check every command uses (services/failsafe.fresh_out; os.access says yes to root even on
    /proc and read-only mounts)."""
    from .failsafe import OutDirError, fresh_out

    try:
        fresh_out(out)
    except OutDirError as exc:
        raise UsageError(str(exc)) from None


def one_line(command: Callable[[], int]) -> int:
    """Run a subcommand: a SwerveError (a usage mistake, or a library check of the parameters
    before any work) is one line on stderr and exit 2; Ctrl-C is 130."""
    try:
        return command()
    except SwerveError as exc:
        print(f"swerve: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
