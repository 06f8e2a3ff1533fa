"""The live status line of a game (issue 15 item 6): redrawn in place on a terminal, a plain
line every few seconds otherwise -- so a log file or a pipe gets readable lines, not one
line of carriage returns."""

from __future__ import annotations

import sys
import time
from typing import TextIO


class StatusLine:
    """show(text) at most every `tty_s` on a terminal (in place) or every `plain_s`
    otherwise (a line each); done() ends the line on a terminal."""

    def __init__(self, stream: TextIO | None = None, tty_s: float = 0.5,
                 plain_s: float = 5.0) -> None:
        self.stream = stream or sys.stdout
        try:
            self.tty = self.stream.isatty()
        except (AttributeError, ValueError):
            self.tty = False
        self.period = tty_s if self.tty else plain_s
        self.last = -float("inf")
        self.shown = False

    def show(self, text: str) -> None:
        now = time.monotonic()
        if now - self.last < self.period:
            return
        self.last = now
        self.stream.write(f"\r{text}   " if self.tty else text + "\n")
        self.stream.flush()
        self.shown = True

    def done(self) -> None:
        if self.tty and self.shown:
            self.stream.write("\n")
            self.stream.flush()
        self.shown = False
