"""The Cricket listener on its serial line (115200 8N1, Sec. 7.3.1): a reader thread that splits
the byte stream into lines, parses them (hw/cricket_lines), keeps each beacon's latest distance
and counts what it had to drop -- the failure behaviour of the OI driver (hw/oi_robot):

- the line dies (unplugged, the port closed): the reader reopens it with back-off
  (hw/oi_serial.SerialLink.reopen, `reconnects` counted); once the reconnect window is
  exhausted the listener is dead: `link_error` says why and `ranges()` raises LinkError;
- a line that is not a Cricket line (garbage, a truncated line, an over-long run of bytes
  without a newline) is counted in `stats.bad_lines` and dropped, first 10 logged then every
  100th;
- a beacon not heard for `stale_s` is stale: `ranges()` leaves it out and `stale()` names it,
  so a silent beacon is never used with an old distance.
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass, field

from .cricket_lines import MAX_LINE, CricketLineError, Reading, parse_line
from .oi_serial import LinkError, SerialLink

log = logging.getLogger("swerve.hw.cricket")

BAUD = 115200


@dataclass
class ListenerStats:
    lines: int = 0  # parsed good lines
    bad_lines: int = 0
    overlong: int = 0  # runs of bytes without a newline beyond MAX_LINE (also bad_lines)
    bytes: int = 0
    by_format: dict = field(default_factory=dict)
    last_bad: str = ""


@dataclass(frozen=True)
class Heard:
    reading: Reading
    t: float  # monotonic time of reception
    count: int  # receptions of this beacon so far


class CricketListener:
    """`CricketListener(port).start()`; `ranges(now)` -> {beacon id: metres} of the fresh ones.
    `port` a device path or pyserial URL."""

    def __init__(self, port: str, stale_s: float = 1.0, reconnect_s: float = 10.0,
                 baud: int = BAUD, timeout: float = 0.05) -> None:
        if not stale_s > 0:
            raise ValueError("stale_s must be > 0")
        self.stale_s = stale_s
        self.link = SerialLink(port, baud, timeout=timeout, reconnect_s=reconnect_s)
        self.stats = ListenerStats()
        self._heard: dict[str, Heard] = {}
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._buf = bytearray()
        self._skip = False  # inside an over-long run: drop up to the next newline
        self.link_error: str | None = None

    # ------------------------------------------------------------------ life
    def start(self) -> "CricketListener":
        self._thread = threading.Thread(target=self._run, name="cricket-listener", daemon=True)
        self._thread.start()
        return self

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self.link.close()

    def __enter__(self) -> "CricketListener":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

    # ------------------------------------------------------------------ reading
    def _bad(self, why: str) -> None:
        self.stats.bad_lines += 1
        self.stats.last_bad = why
        n = self.stats.bad_lines
        if n <= 10 or n % 100 == 0:
            log.warning("bad listener line (%d so far): %s", n, why)

    def feed(self, data: bytes, now: float) -> list[Reading]:
        """Bytes from the line -> the readings completed by them (the reader thread's step;
        public so the splitting is testable without a port)."""
        self.stats.bytes += len(data)
        out = []
        self._buf += data
        while True:
            i = self._buf.find(b"\n")
            if i < 0:
                if len(self._buf) > MAX_LINE + 2:
                    if not self._skip:
                        self.stats.overlong += 1
                        self._bad(f"{len(self._buf)} bytes without a newline")
                    self._skip = True
                    self._buf.clear()
                break
            raw = bytes(self._buf[:i + 1])
            del self._buf[:i + 1]
            if self._skip:  # the tail of an over-long run, already counted
                self._skip = False
                continue
            if raw.strip(b"\r\n") == b"":
                continue  # an empty line (CR LF CR LF ...) is not an error
            try:
                r = parse_line(raw)
            except CricketLineError as exc:
                self._bad(str(exc))
                continue
            out.append(r)
            with self._lock:
                prev = self._heard.get(r.beacon)
                self._heard[r.beacon] = Heard(r, now, (prev.count if prev else 0) + 1)
                self.stats.lines += 1
                self.stats.by_format[r.fmt] = self.stats.by_format.get(r.fmt, 0) + 1
        return out

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                data = self.link.read(4096)
            except LinkError:
                # a line cut mid-way is not a line: start afresh after the reopen
                self._buf.clear()
                self._skip = False
                if self._stop.is_set():
                    return
                try:
                    self.link.reopen()
                except LinkError as exc:
                    self.link_error = str(exc)
                    log.error("listener lost: %s", exc)
                    return
                continue
            if data:
                self.feed(data, time.monotonic())

    # ------------------------------------------------------------------ what the service reads
    def heard(self) -> dict[str, Heard]:
        with self._lock:
            return dict(self._heard)

    def fresh(self, now: float | None = None) -> dict[str, Heard]:
        """{beacon id: Heard} of the beacons heard within stale_s, read under one lock (a
        reception's distance and count belong together); LinkError once the line is lost for
        good."""
        if self.link_error:
            raise LinkError(self.link_error)
        now = time.monotonic() if now is None else now
        with self._lock:
            return {b: h for b, h in self._heard.items() if now - h.t <= self.stale_s}

    def ranges(self, now: float | None = None) -> dict[str, float]:
        """{beacon id: distance (m)} of the beacons heard within stale_s; LinkError once the
        line is lost for good."""
        return {b: h.reading.distance_m for b, h in self.fresh(now).items()}

    def stale(self, now: float | None = None) -> list[str]:
        """Beacons heard once but not within stale_s."""
        now = time.monotonic() if now is None else now
        with self._lock:
            return sorted(b for b, h in self._heard.items() if now - h.t > self.stale_s)
