"""Robot API over the OI: connect, modes, drive, sensors, streaming, odometry, a command watchdog.

Layered like libcreate: SerialLink (oi_serial) -> packet table (oi_packets) -> stream parser
(oi_stream) -> this API. The robot has no OI-level watchdog (OI §3, §15.8), so this driver stops
the wheels when drive commands stop arriving for `watchdog_s`, and leaves the robot stopped and in
Passive on close (also from atexit).
"""

from __future__ import annotations

import atexit
import logging
import math
import threading
import time
from dataclasses import dataclass

from . import oi_commands as C
from . import oi_packets as P
from .oi_packets import MODES, Model, OIError, PROFILES
from .oi_serial import LinkError, SerialLink
from .oi_stream import StreamParser

log = logging.getLogger("swerve.hw.robot")

ODOMETRY_IDS_ENC = [7, 9, 10, 11, 12, 35, 43, 44]
ODOMETRY_IDS_DA = [7, 9, 10, 11, 12, 35, 19, 20]


@dataclass(frozen=True)
class Odometry:
    x_mm: float
    y_mm: float
    theta: float  # rad, CCW positive
    stamp: float


def wrap16(delta: int) -> int:
    """Signed difference of two 16-bit counter readings (OI §12)."""
    return ((delta + 32768) % 65536) - 32768


class Robot:
    def __init__(self, port: str, model: Model | str, baud: int | None = None,
                 watchdog_s: float = 0.5, timeout: float = 0.05,
                 keep_awake_s: float | None = 60.0) -> None:
        self.model = Model(model)
        self.profile = PROFILES[self.model]
        self.link = SerialLink(port, baud or self.profile.baud, timeout=timeout)
        self.watchdog_s = watchdog_s
        self._lock = threading.RLock()
        self._io = threading.Lock()  # one reader of the line at a time (replies vs stream)
        self._last_cmd = time.monotonic()
        self._moving = False
        self._stream: StreamParser | None = None
        self._latest: dict[int, int] = {}
        self._enc: tuple[int, int] | None = None
        self._pose = [0.0, 0.0, 0.0]
        self._pose_stamp = 0.0
        self._stop = threading.Event()
        self._reader: threading.Thread | None = None
        self._dog = threading.Thread(target=self._watchdog, name="oi-watchdog", daemon=True)
        # Passive robots sleep after 5 min without traffic; a 1 s low pulse on BRC once a minute
        # resets that timer without changing the baud rate (OI §2, §13). Only where the cable
        # brings BRC out on RTS; elsewhere it is switched off with one log line.
        self.keep_awake_s = keep_awake_s if self.model is not Model.CREATE1 else None
        self.keep_awake_supported: bool | None = None
        self.watchdog_stops = 0
        self.link_error: str | None = None  # set when the line died and could not be reopened
        self._mode_requested = "passive"
        self._closed = False
        atexit.register(self.close)

    # ------------------------------------------------------------------ modes
    def start(self) -> None:
        # a host that died may have left the robot streaming: pause the stream and drop what
        # is buffered, or the first query's reply is read out of stream frames
        self.link.write(C.start() + C.pause_resume(False))
        time.sleep(0.05)
        self.link.flush_input()
        if not self._dog.is_alive():
            self._dog.start()

    def set_mode(self, mode: str) -> None:
        """passive | safe | full; read back through packet 35."""
        cmd = {"passive": C.start(), "safe": C.safe(), "full": C.full()}.get(mode)
        if cmd is None:
            raise OIError(f"mode must be passive, safe or full, got {mode!r}")
        self.link.write(cmd)
        self._mode_requested = mode
        time.sleep(0.03)
        got = self.mode()
        if got != mode:
            raise OIError(f"robot reports mode {got!r} after asking for {mode!r}")

    def mode(self) -> str:
        return MODES.get(self.read([35])[35], "unknown")

    # ------------------------------------------------------------------ motion
    def drive(self, velocity: float, radius: int) -> None:
        data = C.drive(velocity, radius)
        self._send_motion(data, velocity != 0)

    def drive_direct(self, right: float, left: float) -> None:
        data = C.drive_direct(right, left)
        self._send_motion(data, right != 0 or left != 0)

    def drive_twist(self, speed_mm_s: float, turn_rate: float) -> None:
        """Vehicle speed (mm/s) and turn rate (rad/s, CCW positive) -> wheel speeds."""
        half = self.profile.wheelbase_mm / 2
        right = speed_mm_s + turn_rate * half
        left = speed_mm_s - turn_rate * half
        scale = max(1.0, abs(right) / 500, abs(left) / 500)
        self.drive_direct(right / scale, left / scale)

    def stop_motion(self) -> None:
        self._send_motion(C.drive_direct(0, 0), False)

    def _send_motion(self, data: bytes, moving: bool) -> None:
        with self._lock:
            self.link.write(data)
            self._last_cmd = time.monotonic()
            self._moving = moving

    def _watchdog(self) -> None:
        next_pulse = time.monotonic() + (self.keep_awake_s or 0.0)
        while not self._stop.wait(0.05):
            if self.keep_awake_s and self._mode_requested == "passive" and \
                    time.monotonic() >= next_pulse and self.keep_awake_supported is not False:
                next_pulse = time.monotonic() + self.keep_awake_s
                ok = self.link.set_rts(False)
                if ok:
                    self._stop.wait(1.0)
                    self.link.set_rts(True)
                elif self.keep_awake_supported is None:
                    log.info("no RTS on %s: BRC keep-awake pulses are off", self.link.port_name)
                self.keep_awake_supported = ok
            with self._lock:
                stale = time.monotonic() - self._last_cmd > self.watchdog_s
                if self._moving and stale:
                    try:
                        self.link.write(C.drive_direct(0, 0))
                    except LinkError:
                        continue
                    self._moving = False
                    self.watchdog_stops += 1
                    log.warning("no drive command for %.2f s: robot stopped", self.watchdog_s)

    # ------------------------------------------------------------------ sensors
    def read(self, ids: list[int], timeout: float = 0.5) -> dict[int, int]:
        """Values of single packets or groups (one Query List). While streaming, the latest
        streamed values are returned for the IDs the stream carries."""
        with self._lock:
            if self._stream is not None:
                want = [m for pid in ids for m in P.members(pid, self.model)]
                if all(m in self._latest for m in want):
                    return {m: self._latest[m] for m in want}
                raise OIError(f"packets {ids} are not in the stream; stop streaming first")
            cmd = C.query_list(self.model, ids)
            size = sum(P.size_of(pid, self.model) for pid in ids)
            with self._io:
                self.link.flush_input()  # firmware text must not shift the reply (OI §15.1)
                self.link.write(cmd)
                raw = self.link.read_exact(size, timeout)
        if len(raw) != size:
            raise LinkError(f"expected {size} reply bytes, got {len(raw)}")
        out: dict[int, int] = {}
        pos = 0
        for pid in ids:
            n = P.size_of(pid, self.model)
            out.update(P.decode_values(pid, raw[pos:pos + n], self.model))
            pos += n
        return out

    def stream(self, ids: list[int] | None = None) -> None:
        """Start the 15 ms stream (default: bumps, cliffs, mode and the odometry packets)."""
        ids = ids or (ODOMETRY_IDS_ENC if self.profile.mm_per_count else ODOMETRY_IDS_DA)
        cmd = C.stream(self.model, ids, self.link.baud)
        with self._lock:
            self._stream = StreamParser(self.model, ids)
            self._enc = None
            self.link.write(cmd)
        if self._reader is None:
            self._reader = threading.Thread(target=self._read_loop, name="oi-reader", daemon=True)
            self._reader.start()

    def stop_stream(self) -> None:
        with self._lock:
            self.link.write(C.pause_resume(False))
            self._stream = None

    @property
    def stream_stats(self):
        return self._stream.stats if self._stream else None

    def latest(self) -> dict[int, int]:
        with self._lock:
            return dict(self._latest)

    def _read_loop(self) -> None:
        while not self._stop.is_set():
            if self._stream is None:
                time.sleep(0.01)
                continue
            before = self.link.reconnects
            try:
                with self._io:
                    data = self.link.read(4096)
            except LinkError as exc:
                self.link_error = str(exc)
                log.error("serial link lost for good: %s", exc)
                return
            if self.link.reconnects != before:
                self._resume_after_reconnect()
                continue
            with self._lock:
                parser = self._stream
                if parser is None or not data:
                    continue
                for frame in parser.feed(data):
                    self._latest.update(frame)
                    self._integrate(frame)

    def _resume_after_reconnect(self) -> None:
        """A reopened port: a robot whose line dropped may have lost its mode (a pty that was
        recreated certainly has), so re-send Start, the last requested mode and the Stream."""
        with self._lock:
            parser = self._stream
            mode = {"passive": b"", "safe": C.safe(), "full": C.full()}[self._mode_requested]
            try:
                self.link.write(C.start() + mode)
                if parser is not None:
                    self.link.write(C.stream(self.model, parser.ids, self.link.baud))
                    self._enc = None
            except LinkError:
                pass

    def _integrate(self, frame: dict[int, int]) -> None:
        b = self.profile.wheelbase_mm
        if self.profile.mm_per_count and 43 in frame and 44 in frame:
            cur = (frame[43] & 0xFFFF, frame[44] & 0xFFFF)
            if self._enc is None:
                self._enc = cur
                return
            dl = wrap16(cur[0] - self._enc[0]) * self.profile.mm_per_count
            dr = wrap16(cur[1] - self._enc[1]) * self.profile.mm_per_count
            self._enc = cur
            dth = (dr - dl) / b
            d = (dl + dr) / 2
        elif 19 in frame and 20 in frame:
            d = float(frame[19])
            dth = math.radians(frame[20])
        else:
            return
        mid = self._pose[2] + dth / 2
        self._pose[0] += d * math.cos(mid)
        self._pose[1] += d * math.sin(mid)
        self._pose[2] += dth
        self._pose_stamp = time.monotonic()

    def odometry(self) -> Odometry:
        with self._lock:
            return Odometry(self._pose[0], self._pose[1], self._pose[2], self._pose_stamp)

    # ------------------------------------------------------------------ exit
    def close(self) -> None:
        """Stop the wheels, pause the stream, back to Passive; always."""
        if self._closed:
            return
        self._closed = True
        self._stop.set()
        try:
            self.link.write(C.drive_direct(0, 0) + C.pause_resume(False) + C.start())
        except LinkError:
            log.error("could not leave the robot stopped in Passive: link down")
        if self._reader:
            self._reader.join(timeout=1.0)
        self.link.close()
        atexit.unregister(self.close)

    def __enter__(self) -> "Robot":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
