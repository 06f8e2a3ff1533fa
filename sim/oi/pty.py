"""The simulated robot's serial port: a pseudo-terminal whose slave side any OI client opens as
it would the robot's (or the stable symlink `link`, which survives a simulated port close and
reopen), served by a thread that feeds the host's bytes to the OI device (sim/oi/device) as
they arrive, ticks it every 15 ms of wall-clock time, and writes out what it says.

With `record`, the simulator keeps its own record of the robot (RECORD_HEADER: wall-clock time,
OI mode, wheel speeds, pose after every 15 ms tick, flushed every RECORD_FLUSH_S), so a test
can judge what the robot did from the robot's side, not from what the bus says about it.
"""

from __future__ import annotations

import os
import select
import tempfile
import termios
import threading
import time
import tty

from ...hw.oi_packets import Model
from .device import TICK_S, OIDevice


_BAUDS = {getattr(termios, f"B{b}"): b for b in (300, 600, 1200, 2400, 4800, 9600, 19200,
                                                 38400, 57600, 115200, 230400)}


class PtyEndpoint:
    """The pty pair and its symlink. The device's side is the master fd."""

    def __init__(self, link: str | None = None) -> None:
        self._dir = tempfile.mkdtemp(prefix="swerve-robot-")
        self.link = link or os.path.join(self._dir, "tty")
        self.master = self._slave = -1
        self.open()

    def open(self) -> None:
        master, slave = os.openpty()
        tty.setraw(slave)  # no echo, no line discipline: bytes are bytes
        self.master, self._slave = master, slave
        tmp = self.link + ".new"
        if os.path.lexists(tmp):
            os.unlink(tmp)
        os.symlink(os.ttyname(slave), tmp)
        os.replace(tmp, self.link)

    def line_baud(self) -> int | None:
        """The rate the host set its side of the line to (a pty's master sees the slave's
        termios), None if the port is closed or the rate is not a standard one."""
        try:
            speed = termios.tcgetattr(self.master)[5]  # ospeed
        except (termios.error, OSError, ValueError):
            return None
        return _BAUDS.get(speed)

    def close(self) -> None:
        for fd in (self.master, self._slave):
            if fd >= 0:
                try:
                    os.close(fd)
                except OSError:
                    pass
        self.master = self._slave = -1

    def remove(self) -> None:
        self.close()
        if os.path.lexists(self.link):
            os.unlink(self.link)


RECORD_HEADER = "t_wall,mode,v_left_mm_s,v_right_mm_s,x_mm,y_mm,theta\n"
RECORD_FLUSH_S = 0.1


def read_record(path: str) -> list[tuple[float, ...]]:
    """The rows of a simulator record (complete lines only: a killed simulator may leave half
    of one)."""
    rows = []
    with open(path) as f:
        next(f, None)
        for line in f:
            parts = line.strip().split(",")
            if len(parts) == 7:
                try:
                    rows.append(tuple(float(v) for v in parts))
                except ValueError:
                    pass
    return rows


class RobotSim:
    """An OI device served on its own pty: `start()` runs the 15 ms loop in a thread.
    The device (`.device`) holds the state, the counters and the fault injection;
    `record` a CSV path for the simulator's own record (RECORD_HEADER)."""

    def __init__(self, model: Model | str = Model.CREATE2, link: str | None = None,
                 power_on_mode: int = 0, baud: int | None = None,
                 record: str | None = None) -> None:
        self.device = OIDevice(model, power_on_mode, baud)
        self._record = open(record, "w") if record else None
        self._flushed = 0.0
        if self._record:
            self._record.write(RECORD_HEADER)
        self.endpoint = PtyEndpoint(link)
        self._thread: threading.Thread | None = None
        self._running = threading.Event()
        self._port_lock = threading.Lock()  # the loop never reads a half-reopened port

    # what the world service and tests read
    @property
    def port(self) -> str:
        return self.endpoint.link

    @property
    def model(self) -> Model:
        return self.device.model

    @property
    def baud(self) -> int:
        return self.device.baud

    @property
    def state(self):
        return self.device.state

    @property
    def counters(self) -> dict:
        return self.device.counters

    def host_side(self) -> dict:
        """What the host's driver did on the line, seen from the robot: the line rate it set,
        the bytes at another rate than the robot's, the commands by opcode, the packets it
        asked the stream for (the simulator's record of each model's bytes)."""
        d = self.device
        with d.lock:
            return {"model": d.model.value, "baud": d.baud, "line_baud": d.line_baud,
                    "bytes_wrong_baud": d.counters["bytes_wrong_baud"],
                    "opcodes": {str(k): v for k, v in sorted(d.opcodes.items())},
                    "stream_ids": list(d.state.stream_ids)}

    def pose(self) -> tuple[float, float, float]:
        return self.device.pose()

    def reopen_port(self, down_s: float = 0.2) -> None:
        """Close the port (the client sees the line die) and reopen it `down_s` later."""
        with self._port_lock:
            self.endpoint.close()
            self.device.line_reset()
        time.sleep(down_s)
        with self._port_lock:
            self.endpoint.open()

    # ------------------------------------------------------------------ life
    def start(self) -> "RobotSim":
        self._running.set()
        self._thread = threading.Thread(target=self._run, name="robot-sim", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._running.clear()
        if self._thread:
            self._thread.join(timeout=2.0)
        self.endpoint.remove()
        if self._record:
            self._record.close()
            self._record = None

    def __enter__(self) -> "RobotSim":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    # ------------------------------------------------------------------ loop
    def _run(self) -> None:
        dev = self.device
        t0 = time.monotonic()
        k = 1
        last = t0
        while self._running.is_set():
            deadline = t0 + k * TICK_S
            while True:
                now = time.monotonic()
                wait = deadline - now
                fd = self.endpoint.master
                if wait <= 0:
                    break
                if fd < 0:
                    time.sleep(min(wait, 0.005))
                    continue
                try:
                    r, _, _ = select.select([fd], [], [], wait)
                except (OSError, ValueError):
                    time.sleep(0.005)
                    continue
                if r:
                    try:
                        data = os.read(fd, 4096)
                    except OSError:
                        data = b""
                    if data:
                        dev.feed(data, time.monotonic(), self.endpoint.line_baud())
            now = time.monotonic()
            dev.tick(now - last, now)
            last = now
            k += 1
            if self._record:
                self._write_record(time.time())
            late = int((time.monotonic() - t0) / TICK_S) - k
            if late > 0:
                dev.counters["tick_misses"] += late
                k += late
            self._flush()

    def _write_record(self, t_wall: float) -> None:
        with self.device.lock:
            s = self.device.state
            row = (f"{t_wall:.4f},{s.mode},{s.v_left:g},{s.v_right:g},{s.x_mm:.2f},"
                   f"{s.y_mm:.2f},{s.theta:.5f}\n")
        self._record.write(row)
        if t_wall - self._flushed >= RECORD_FLUSH_S:
            self._record.flush()
            self._flushed = t_wall

    def _flush(self) -> None:
        with self._port_lock:
            fd = self.endpoint.master
            if fd < 0:
                return
            data, delay = self.device.take_output()
        if not data:
            return
        if delay:
            time.sleep(delay)
        try:
            os.write(fd, data)
        except OSError:
            pass
