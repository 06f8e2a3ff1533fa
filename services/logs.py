"""Logging set-up, one place (issue 15 item 6): the console (stderr) shows WARNING and above by
default (`swerve --log-level LEVEL` changes it), each service writes its own <name>.log in the
run folder at INFO (DEBUG when asked for), and a file is created only when a record is written
(no empty logs in runs/<stamp>/).

The level travels to the services a launcher starts through the environment (SWERVE_LOG_LEVEL,
inherited by every child). A supervised service's stderr is its <name>.out file, so it gets no
console handler (its warnings would be written twice); the launcher prints a service's last
lines when it dies (services/supervisor)."""

from __future__ import annotations

import logging
import os
import sys
from pathlib import Path

LEVELS = ("DEBUG", "INFO", "WARNING", "ERROR")
DEFAULT_LEVEL = "WARNING"
LEVEL_ENV = "SWERVE_LOG_LEVEL"
_FILE_FORMAT = "%(asctime)s %(name)s %(levelname)s %(message)s"


class _ConsoleFormat(logging.Formatter):
    """`swerve: warning: <message>` -- the shape of every other line the CLI prints."""

    def format(self, record: logging.LogRecord) -> str:
        text = f"swerve: {record.levelname.lower()}: {record.getMessage()}"
        if record.exc_info and record.levelno >= logging.ERROR:
            text += "\n" + self.formatException(record.exc_info)
        return text


def level() -> str:
    """The level asked for (SWERVE_LOG_LEVEL; WARNING when unset or not a level)."""
    value = os.environ.get(LEVEL_ENV, DEFAULT_LEVEL).upper()
    return value if value in LEVELS else DEFAULT_LEVEL


def set_level(name: str) -> None:
    """Make `name` the level of this process and of every process it starts."""
    os.environ[LEVEL_ENV] = name.upper()


def _swerve_logger() -> logging.Logger:
    root = logging.getLogger("swerve")
    root.setLevel(logging.DEBUG)  # the handlers filter
    root.propagate = False
    return root


def _replace(root: logging.Logger, tag: str, handler: logging.Handler) -> None:
    for h in list(root.handlers):
        if getattr(h, "_swerve", None) == tag:
            root.removeHandler(h)
            h.close()
    handler._swerve = tag  # type: ignore[attr-defined]
    root.addHandler(handler)


def console() -> None:
    """stderr at the chosen level for the `swerve` loggers of this process (the CLI)."""
    h = logging.StreamHandler(sys.stderr)
    h.setLevel(level())
    h.setFormatter(_ConsoleFormat())
    _replace(_swerve_logger(), "console", h)


def service_file(out: str | Path, name: str, supervised: bool) -> logging.Logger:
    """A service's <out>/<name>.log (INFO, or DEBUG when that is the level), created on the
    first record; and the console when the service runs on its own (not under a launcher)."""
    root = _swerve_logger()
    fh = logging.FileHandler(Path(out) / f"{name}.log", delay=True)
    fh.setLevel(logging.DEBUG if level() == "DEBUG" else logging.INFO)
    fh.setFormatter(logging.Formatter(_FILE_FORMAT))
    _replace(root, "file", fh)
    if not supervised:
        console()
    return logging.getLogger(f"swerve.{name}")
