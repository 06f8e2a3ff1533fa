"""The one-line rule every subcommand shares: bad input is one line on stderr and exit 2 before
any work (argparse would print its usage block), Ctrl-C is exit 130; and the argparse types
(number, interval) and the output-file check every subcommand's options use."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any, Callable

from ..common.errors import SwerveError


class UsageError(SwerveError):
    """A command line the user got wrong."""


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """`--help` shows each option's default (issue 15 item 6), except where there is none to
    show: a flag (no argument: --headless, --no-figures), an option absent unless given
    (None), or a help text that already says where its default comes from ("default: ...")."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if (action.nargs == 0 or action.default is None or action.default == []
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


def command_line(argv: list[str] | None, *words) -> list[str] | None:
    """The command line (sys.argv[1:] when None) when its first words are `words` -- each a
    name or a tuple of names -- else None: how a self-parsing subcommand (services/cli's
    dispatch chain) tells its own command line from another's."""
    argv = sys.argv[1:] if argv is None else list(argv)
    if len(argv) < len(words) or any(a != w if isinstance(w, str) else a not in w
                                     for a, w in zip(argv, words)):
        return None
    return argv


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


Check = tuple[Callable[[Any], bool], str]


def number(kind: type, not_kind: str, *checks: Check) -> Callable[[str], Any]:
    """An argparse type: `kind(text)` (int or float), then each (test, message) in turn; the
    first failed test's message is the error, formatted with `text` (as typed) and `value`
    (as parsed). Each command keeps its own wording; the parsing and checking is this one."""
    def conv(text: str) -> Any:
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(not_kind.format(text=text)) from None
        for test, message in checks:
            if not test(value):
                raise argparse.ArgumentTypeError(message.format(text=text, value=value))
        return value
    return conv


def interval(lo: float = -math.inf, hi: float = math.inf, *, lo_open: bool = False,
             hi_open: bool = False) -> Callable[[float], bool]:
    """The test `value` in [lo, hi] (`lo_open`/`hi_open`: that end excluded); NaN is never in."""
    def test(v: float) -> bool:
        return (lo < v if lo_open else lo <= v) and (v < hi if hi_open else v <= hi)
    return test


def finite(v: float) -> bool:
    """The test: not NaN, not +-inf (an int always is: math.isfinite overflows on a huge one)."""
    return isinstance(v, int) or math.isfinite(v)


def out_file(path: Path, flag: str, suffix: str | None = None, *, new: bool = False) -> Path:
    """A file to write (or a link to make), checked before any work: it ends in `suffix` (if
    given), is not a folder (`new`: does not exist at all -- a recording is never
    overwritten), and its folder exists and is writable (services/failsafe.fresh_out's test:
    os.access says yes to root even on /proc and read-only mounts)."""
    from .failsafe import fresh_out

    if suffix is not None and path.suffix != suffix:
        raise UsageError(f"{flag} {path} must end in {suffix}")
    if new and path.exists():
        raise UsageError(f"{flag} {path} exists (a recording is never overwritten)")
    if path.is_dir():
        raise UsageError(f"{flag} {path} is a folder")
    parent = path.absolute().parent
    if not parent.is_dir():
        raise UsageError(f"{flag} {path}: folder {parent} does not exist")
    try:
        fresh_out(parent / ".swerve-probe", flag)
    except SwerveError:
        raise UsageError(f"{flag} {path}: folder {parent} is not writable") from None
    return path
