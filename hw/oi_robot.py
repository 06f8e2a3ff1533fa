"""Robot API over the OI: connect, modes, drive, sensors, streaming, odometry, a command watchdog.

Layered like libcreate: SerialLink (oi_serial) -> packet table (oi_packets) -> stream parser
(oi_stream) -> data (oi_data: sensors, plausibility, dead reckoning) -> this API.

The OI has no heartbeat: a robot obeys its last drive command for ever (OI §3, §15.8). So
- `start()`'s first bytes stop the robot and put it in Safe mode (a driver restarted after a
  crash or a freeze takes over a robot its predecessor may have left driving);
- the watchdog stops the wheels when drive commands stop arriving for `watchdog_s`;
- a line that dies is reopened only by the stream reader, which stops the robot again and
  restores the mode and the stream; once the reconnect window is exhausted the robot object is
  dead (`link_error`), and no later command reopens the port;
- with `guard_s`, a guard process of its own (oi_guard) stops the robot when this process dies
  or freezes for `guard_s` (the watchdog cannot: it is a thread of the frozen process);
- `close()` (also from atexit) leaves the robot stopped and in Passive;
- `stop_robot(port, model)` stops the robot on a port from any process (a supervisor whose
  driver died or froze), without a Robot object.
"""

from __future__ import annotations

import atexit
import logging
import os
import subprocess
import sys
import threading
import time
from dataclasses import dataclass

from . import oi_commands as C
from . import oi_packets as P
from .oi_guard import BEAT, BYE
from .oi_data import DeadReckoning, Sensors, sensors
from .oi_packets import MODES, PROFILES, Model, OIError, Packet
from .oi_serial import LinkError, SerialLink
from .oi_stream import StreamParser, StreamStats

log = logging.getLogger("swerve.hw.robot")

_SAFETY = [Packet.BUMPS_WHEELDROPS, Packet.CLIFF_LEFT, Packet.CLIFF_FRONT_LEFT,
           Packet.CLIFF_FRONT_RIGHT, Packet.CLIFF_RIGHT, Packet.OI_MODE, Packet.VOLTAGE,
           Packet.BATTERY_CHARGE]
ODOMETRY_IDS_ENC = [*_SAFETY, Packet.LEFT_ENCODER, Packet.RIGHT_ENCODER]
ODOMETRY_IDS_DA = [*_SAFETY, Packet.DISTANCE, Packet.ANGLE]


def stop_sequence() -> bytes:
    """Start (the OI hears nothing else in Off), Safe (drive commands are ignored in Passive),
    wheels 0: the robot stopped in Safe mode from any mode, in one write."""
    return C.start() + C.safe() + C.drive_direct(0, 0)


def stop_robot(port: str, model: Model | str, baud: int | None = None) -> None:
    """Stop the robot on `port` now, from any process: for a supervisor whose driver died or
    froze (the port is opened without a lock, so a frozen driver holding it does not stand
    in the way). Leaves the robot stopped in Safe mode, its stream as it was (a driver that
    was only frozen carries on; a restarted one takes over from there). LinkError if the port
    cannot be opened or written."""
    m = Model(model)
    link = SerialLink(port, baud or PROFILES[m].baud, reconnect_s=0.0)
    try:
        link.write(stop_sequence())
    finally:
        link.close()


@dataclass(frozen=True)
class Odometry:
    x_mm: float
    y_mm: float
    theta: float  # rad, CCW positive
    stamp: float


@dataclass(frozen=True)
class Snapshot:
    """What the robot last reported, consistently: pose, sensors, stream counters."""
    odometry: Odometry
    sensors: Sensors
    stream: StreamStats | None


class Robot:
    def __init__(self, port: str, model: Model | str, baud: int | None = None,
                 watchdog_s: float = 0.4, timeout: float = 0.05,
                 keep_awake_s: float | None = 60.0, reconnect_s: float = 10.0,
                 mode_plus_one: bool = False, guard_s: float | None = None) -> None:
        self.model = Model(model)
        self.profile = PROFILES[self.model]
        self.link = SerialLink(port, baud or self.profile.baud, timeout=timeout,
                               reconnect_s=reconnect_s)
        self.watchdog_s = watchdog_s
        self.mode_plus_one = mode_plus_one
        self._lock = threading.RLock()
        self._io = threading.Lock()  # one reader of the line at a time (replies vs stream)
        self._last_cmd = time.monotonic()
        self._moving = False
        self._stream: StreamParser | None = None
        self._latest: dict[int, int] = {}
        self._odo = DeadReckoning(self.model)
        self._stop = threading.Event()
        self._reader: threading.Thread | None = None
        self._dog = threading.Thread(target=self._watchdog, name="oi-watchdog", daemon=True)
        # Passive robots sleep after 5 min without traffic; a 1 s low pulse on BRC once a minute
        # resets that timer without changing the baud rate (OI §2, §13). Only where the cable
        # brings BRC out on RTS; elsewhere it is switched off with one log line.
        self.keep_awake_s = keep_awake_s if self.model is not Model.CREATE1 else None
        self.keep_awake_supported: bool | None = None
        self.watchdog_stops = 0
        self.rejected_frames = 0  # decoded frames with impossible values or odometry steps
        self.link_error: str | None = None  # set when the line died and could not be reopened
        self._mode_requested = "safe"
        self._closed = False
        self.guard_s = guard_s
        self.guard: subprocess.Popen | None = None
        atexit.register(self.close)

    # ------------------------------------------------------------------ modes
    def start(self) -> None:
        """Take over the robot: stop it and put it in Safe mode (first, before anything else:
        a dead driver may have left it driving), pause a stream a dead host left running and
        drop what is buffered (or the first query's reply is read out of stream frames), then
        arm the watchdog."""
        with self._lock:
            self.link.write(stop_sequence() + C.pause_resume(False))
            self._last_cmd = time.monotonic()
            self._moving = False
            self._mode_requested = "safe"
        time.sleep(0.05)
        self.link.flush_input()
        if self.guard_s and self.guard is None:
            self.guard = subprocess.Popen(
                [sys.executable, "-m", "swerve.hw.oi_guard", self.link.port_name,
                 self.model.value, repr(float(self.guard_s))], stdin=subprocess.PIPE)
            os.set_blocking(self.guard.stdin.fileno(), False)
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
        raw = self.read([Packet.OI_MODE])[Packet.OI_MODE]
        return MODES.get(raw - 1 if self.mode_plus_one else raw, "unknown")

    def identify(self, timeout: float = 0.3) -> Model:
        """Which model is on the line, whatever this object was told: the OI has no model
        query, but the models differ in what they answer (OI §17; shared/reference/irobot-oi
        §1, §16): packets 43-58 exist on the Roombas only (a Create 1 sends no reply bytes
        for an unknown ID), Stop (173) on the Create 2 only (a Roomba 500 drops the unknown
        opcode; a Create 2 goes Off and answers no query). So: query packet 35 (every model:
        no reply = a device that answers nothing, LinkError), then 43 (no reply: a Create 1),
        then Stop + 35 (no reply: a Create 2, else a Roomba 500). A real Create 2 plays its
        stop song. Leaves the robot as `start()` does: stopped, Safe. Before `stream()` only
        (the stream would fill the replies)."""
        if self._stream is not None:
            raise OIError("identify() before stream(): the stream would fill the replies")

        def ask(cmd: bytes, n: int) -> bool:
            with self._io:
                self.link.flush_input()
                self.link.write(cmd)
                got = self.link.read_exact(n, timeout)
            time.sleep(0.02)  # a late byte must not land in the next reply
            return len(got) == n

        with self._lock:
            if not ask(bytes([P.SENSORS, Packet.OI_MODE]), 1):
                raise LinkError(f"{self.link.port_name} answers nothing: no reply to a sensor "
                                f"query within {timeout:g} s")
            if not ask(bytes([P.SENSORS, Packet.LEFT_ENCODER]), 2):
                found = Model.CREATE1
            else:
                found = Model.ROOMBA500 if ask(bytes([P.STOP, P.SENSORS, Packet.OI_MODE]), 1) \
                    else Model.CREATE2
        self.start()  # Stop left a Create 2 Off: back to stopped and Safe
        return found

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
            if self.link_error:
                raise LinkError(self.link_error)
            self.link.write(data)  # LinkError if the line is down: never a silent reopen
            self._last_cmd = time.monotonic()
            self._moving = moving

    def _watchdog(self) -> None:
        next_pulse = time.monotonic() + (self.keep_awake_s or 0.0)
        while not self._stop.wait(0.02):
            self._beat()
            if self.keep_awake_s and self._mode_requested == "passive" and \
                    time.monotonic() >= next_pulse and self.keep_awake_supported is not False:
                next_pulse = time.monotonic() + self.keep_awake_s
                ok = self.link.set_rts(False)
                if ok:
                    end = time.monotonic() + 1.0
                    while time.monotonic() < end and not self._stop.wait(0.02):
                        self._beat()  # the guard must not take the pulse for a freeze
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
                        continue  # the reader's reconnect stops the robot when the line is back
                    self._moving = False
                    self.watchdog_stops += 1
                    log.warning("no drive command for %.2f s: robot stopped", self.watchdog_s)

    def _beat(self, what: bytes = BEAT) -> None:
        """A heartbeat to the guard (from the watchdog's thread: it stops when the process
        stops); a full pipe (the guard stalled) or a dead guard is not the driver's problem."""
        g = self.guard
        if g is None:
            return
        try:
            os.write(g.stdin.fileno(), what)
        except (BlockingIOError, BrokenPipeError, OSError, ValueError):
            pass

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
        """Start the 15 ms stream (default: bumps, cliffs, mode, battery and the odometry
        packets)."""
        ids = ids or (ODOMETRY_IDS_ENC if self.profile.mm_per_count else ODOMETRY_IDS_DA)
        cmd = C.stream(self.model, ids, self.link.baud)
        with self._lock:
            self._stream = StreamParser(self.model, [int(i) for i in ids])
            self._odo.restart()
            self.link.write(cmd)
        if self._reader is None:
            self._reader = threading.Thread(target=self._read_loop, name="oi-reader", daemon=True)
            self._reader.start()

    @property
    def stream_stats(self) -> StreamStats | None:
        return self._stream.stats if self._stream else None

    def latest(self) -> dict[int, int]:
        with self._lock:
            return dict(self._latest)

    def snapshot(self) -> Snapshot:
        with self._lock:
            o = self._odo
            st = self._stream.stats if self._stream else None
            return Snapshot(Odometry(o.x_mm, o.y_mm, o.theta, o.stamp),
                            sensors(self._latest, self.mode_plus_one),
                            StreamStats(**vars(st)) if st else None)

    @property
    def odometry_stats(self) -> dict:
        return {"rejected": self._odo.rejected, "reseeds": self._odo.reseeds}

    def _read_loop(self) -> None:
        while not self._stop.is_set():
            if self._stream is None:
                time.sleep(0.01)
                continue
            try:
                with self._io:
                    data = self.link.read(4096)
            except LinkError:
                if self._stop.is_set():
                    return
                if not self._reconnect():
                    return
                continue
            now = time.monotonic()
            with self._lock:
                parser = self._stream
                if parser is None or not data:
                    continue
                for frame in parser.feed(data):
                    why = P.implausible(frame, self.model) or self._odo.update(frame, now)
                    if why:
                        parser.stats.implausible += 1
                        self.rejected_frames += 1
                        if self.rejected_frames <= 10 or self.rejected_frames % 100 == 0:
                            log.warning("frame rejected (%d so far): %s", self.rejected_frames,
                                        why)
                        continue
                    self._latest.update(frame)

    def _reconnect(self) -> bool:
        """The line died: reopen it (back-off, within the link's window), then stop the robot
        (it drove on its last command while the line was down), restore the requested mode and
        the stream. False, with link_error set, when the window is exhausted."""
        try:
            self.link.reopen()
        except LinkError as exc:
            self.link_error = str(exc)
            log.error("serial link lost for good: %s", exc)
            return False
        with self._lock:
            parser = self._stream
            mode = {"passive": C.start(), "safe": b"", "full": C.full()}[self._mode_requested]
            try:
                self.link.write(stop_sequence() + mode)
                self._moving = False
                if parser is not None:
                    self.link.write(C.stream(self.model, parser.ids, self.link.baud))
                    self._odo.restart()
            except LinkError:
                pass  # down again: the next read fails and reconnects
        return True

    def odometry(self) -> Odometry:
        with self._lock:
            o = self._odo
            return Odometry(o.x_mm, o.y_mm, o.theta, o.stamp)

    # ------------------------------------------------------------------ exit
    def close(self) -> None:
        """Stop the wheels, pause the stream, back to Passive; always."""
        if self._closed:
            return
        self._closed = True
        self._stop.set()
        try:
            if not self.link_error:
                self.link.write(C.drive_direct(0, 0) + C.pause_resume(False) + C.start())
        except LinkError:
            log.error("could not leave the robot stopped in Passive: link down")
        if self._reader:
            self._reader.join(timeout=1.0)
        self.link.close()
        if self.guard is not None:
            self._beat(BYE)  # the robot is stopped: the guard leaves without a stop of its own
            try:
                self.guard.stdin.close()
            except OSError:
                pass
            try:
                self.guard.wait(timeout=2.0)
            except subprocess.TimeoutExpired:
                self.guard.kill()
                self.guard.wait()
        atexit.unregister(self.close)

    def __enter__(self) -> "Robot":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
