"""The one progress facility for long work (issue 15 item 6: experiments, Monte Carlo, solves
over 2 s): a tqdm bar on stderr when stderr is a terminal, otherwise a plain line every
~10 s (and one at the end) -- a log file or a pipe gets readable lines, not carriage returns.

    with progress(2500, "games", "games") as bar:
        for ...:
            bar.update(1)

A single solve is one numba call that holds the GIL (no thread could report during it), so
`swerve solve` shows a bar over its solves with --repeat and its time when it is done.

The library layers (common, sim) cannot import this; they take a plain callback
(`on_progress(done, total)`), which `Progress.callback` is."""

from __future__ import annotations

import sys
import threading
import time
from contextlib import contextmanager
from typing import Iterator, TextIO

PLAIN_S = 10.0  # seconds between plain lines
QUIET_S = 2.0  # work shorter than this shows nothing


def _is_tty(stream: TextIO) -> bool:
    try:
        return stream.isatty()
    except (AttributeError, ValueError):
        return False


def _size() -> dict:
    """tqdm's ncols/nrows from the terminal, 80 x 24 where it reports none (a fresh pty says
    0 x 0, and tqdm then hides its bar as off the screen)."""
    import shutil
    size = shutil.get_terminal_size((80, 24))
    return {"ncols": size.columns or 80, "nrows": size.lines or 24}


def _duration(s: float) -> str:
    s = int(round(s))
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}" if s >= 3600 else \
        f"{s // 60}:{s % 60:02d}"


class Progress:
    """Counts done of total; shows it as the module says. Thread-safe update()."""

    def __init__(self, total: int | None, desc: str, unit: str = "it",
                 stream: TextIO | None = None, plain_s: float = PLAIN_S) -> None:
        self.total, self.desc, self.unit = total, desc, unit
        self.stream = stream or sys.stderr
        self.tty = _is_tty(self.stream)
        self.plain_s = plain_s
        self.done = 0
        self.t0 = time.monotonic()
        self.last = self.t0
        self.lock = threading.Lock()
        self.bar = None
        if self.tty:
            from tqdm import tqdm
            self.bar = tqdm(total=total, desc=desc, unit=unit, file=self.stream,
                            leave=True, mininterval=0.2, **_size())

    def update(self, n: int = 1) -> None:
        with self.lock:
            self.done += n
            if self.bar is not None:
                self.bar.update(n)
                return
            now = time.monotonic()
            if now - self.last >= self.plain_s:
                self.last = now
                self._line(now)

    def set(self, done: int) -> None:
        """Set the count (for work that reports how far it is, not how much it did)."""
        with self.lock:
            step = done - self.done
        if step > 0:
            self.update(step)

    def callback(self, done: int, total: int | None = None) -> None:
        """on_progress(done, total) for the library layers."""
        if total is not None and total != self.total:
            self.total = total
            if self.bar is not None:
                self.bar.total = total
        self.set(done)

    def _line(self, now: float) -> None:
        el = now - self.t0
        rate = self.done / el if el > 0 else 0.0
        if self.total:
            left = (self.total - self.done) / rate if rate > 0 else float("inf")
            eta = _duration(left) if left != float("inf") else "?"
            text = (f"{self.desc}: {self.done}/{self.total} {self.unit} "
                    f"({100 * self.done / self.total:.1f} %), {rate:.3g} {self.unit}/s, "
                    f"elapsed {_duration(el)}, ETA {eta}")
        else:
            text = f"{self.desc}: {self.done} {self.unit}, elapsed {_duration(el)}"
        print(text, file=self.stream, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
        elif self.total is not None and (time.monotonic() - self.t0 >= QUIET_S
                                         or self.last > self.t0):
            self._line(time.monotonic())  # the final count (work under 2 s shows nothing)


@contextmanager
def progress(total: int | None, desc: str, unit: str = "it",
             stream: TextIO | None = None, plain_s: float = PLAIN_S) -> Iterator[Progress]:
    bar = Progress(total, desc, unit, stream, plain_s)
    try:
        yield bar
    finally:
        bar.close()
