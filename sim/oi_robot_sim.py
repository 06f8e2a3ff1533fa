"""A simulated iRobot (Create 1, Roomba 500, Create 2) behind a pseudo-terminal, byte for byte.

Any OI client opens the slave side of the pty (or the stable symlink `link`, which survives a
simulated port close/reopen) and talks to it as to the robot: modes and their transition rules,
Drive / Drive Direct with differential-drive kinematics paced to wall-clock time, every packet and
group of the model, a 15 ms stream with header-inclusive checksums, the 15 ms line budget of the
model's baud rate, and the choices of OI §16 where the specs are silent:
- Off mode hears only Start (and Reset on Create 2); other bytes are dropped one by one.
- Actuator commands in Passive are parsed, consumed and not applied (counted).
- A truncated command waits forever for its data bytes (no inter-byte timeout).
- An unknown opcode is dropped (one byte, counted); an unknown packet ID gets no reply bytes.
- Distance/angle accumulators reset on each report and saturate at int16.
- A stream frame over the 15 ms budget is sent with its checksum byte corrupted.
- No OI-level watchdog (the robot has none): the host driver must stop it.
Faults: drop, corrupt or delay outgoing bytes, emit firmware text, close and reopen the port,
raise bumps, cliffs and wheel drops.
"""

from __future__ import annotations

import math
import os
import select
import tempfile
import threading
import time
import tty
from dataclasses import dataclass, field

from ..hw import oi_packets as P
from ..hw.oi_packets import Model, PROFILES

_TICK = P.STREAM_PERIOD_S


def _data_len(op: int, model: Model, first: int | None) -> int | None:
    """Data bytes after opcode `op` (None: not a command of this model). Variable-length
    commands return -1 until their first data byte is known."""
    c1 = model is Model.CREATE1
    fixed = {128: 0, 129: 1, 130: 0, 131: 0, 132: 0, 134: 0, 135: 0, 136: 1 if c1 else 0,
             137: 4, 138: 1, 139: 3, 141: 1, 142: 1, 143: 0, 144: 3, 145: 4, 150: 1}
    if c1:
        fixed.update({147: 1, 151: 1, 153: 0, 154: 0, 155: 1, 156: 2, 157: 2, 158: 1})
    else:
        fixed.update({133: 0, 146: 4, 162: 2, 163: 4, 164: 4, 165: 1, 167: 15, 168: 3})
    if model is Model.CREATE2:
        fixed.update({7: 0, 173: 0})
    if op in fixed:
        return fixed[op]
    if op in (148, 149) or (c1 and op == 152):
        return -1 if first is None else 1 + first
    if op == 140:
        return -1 if first is None else -2  # needs the second byte (N)
    return None


@dataclass
class Faults:
    drop_next: int = 0
    corrupt_next: int = 0
    delay_s: float = 0.0
    mode_plus_one: bool = False


@dataclass
class SimState:
    mode: int = 0
    x_mm: float = 0.0
    y_mm: float = 0.0
    theta: float = 0.0  # rad, CCW positive
    v_left: float = 0.0
    v_right: float = 0.0
    req: dict = field(default_factory=lambda: {39: 0, 40: 0, 41: 0, 42: 0})
    enc_left: float = 0.0
    enc_right: float = 0.0
    dist_acc: float = 0.0
    angle_acc: float = 0.0
    bumps: int = 0  # bit 0 right, bit 1 left
    drops: int = 0  # bit 2 right wheel, bit 3 left wheel
    cliffs: list = field(default_factory=lambda: [0, 0, 0, 0])
    stream_ids: list = field(default_factory=list)
    streaming: bool = False
    charge_mah: float = 2500.0


class RobotSim:
    def __init__(self, model: Model | str = Model.CREATE2, link: str | None = None,
                 power_on_mode: int = 0, baud: int | None = None) -> None:
        self.model = Model(model)
        self.profile = PROFILES[self.model]
        self.baud = baud or self.profile.baud  # the line rate whose 15 ms budget frames must fit
        self.state = SimState(mode=power_on_mode)
        self.faults = Faults()
        self.counters = {"unknown_opcode": 0, "rejected_passive": 0, "ignored_off": 0,
                         "frames": 0, "over_budget": 0, "tick_misses": 0, "bytes_in": 0}
        self._lock = threading.RLock()
        self._dir = tempfile.mkdtemp(prefix="swerve-robot-")
        self.link = link or os.path.join(self._dir, "tty")
        self._master = self._slave = -1
        self._thread: threading.Thread | None = None
        self._running = threading.Event()
        self._outbox = bytearray()
        self._pending = bytearray()
        self._baud_at: tuple[float, int] | None = None
        self._open_pty()

    # ------------------------------------------------------------------ port
    def _open_pty(self) -> None:
        master, slave = os.openpty()
        tty.setraw(slave)  # no echo, no line discipline: bytes are bytes
        self._master, self._slave = master, slave
        tmp = self.link + ".new"
        if os.path.lexists(tmp):
            os.unlink(tmp)
        os.symlink(os.ttyname(slave), tmp)
        os.replace(tmp, self.link)

    def _close_pty(self) -> None:
        for fd in (self._master, self._slave):
            if fd >= 0:
                try:
                    os.close(fd)
                except OSError:
                    pass
        self._master = self._slave = -1

    @property
    def port(self) -> str:
        return self.link

    def reopen_port(self, down_s: float = 0.2) -> None:
        """Close the port (the client sees the line die) and reopen it `down_s` later."""
        with self._lock:
            self._close_pty()
            self._pending.clear()
            self._outbox.clear()
        time.sleep(down_s)
        with self._lock:
            self._open_pty()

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
        self._close_pty()
        for p in (self.link,):
            if os.path.lexists(p):
                os.unlink(p)

    def __enter__(self) -> "RobotSim":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    def pose(self) -> tuple[float, float, float]:
        """True pose (x mm, y mm, theta rad CCW) for tests."""
        with self._lock:
            return self.state.x_mm, self.state.y_mm, self.state.theta

    # ------------------------------------------------------------------ faults
    def drop_bytes(self, n: int) -> None:
        self.faults.drop_next += n

    def corrupt_bytes(self, n: int) -> None:
        self.faults.corrupt_next += n

    def delay(self, seconds: float) -> None:
        self.faults.delay_s = seconds

    def emit_text(self, text: str) -> None:
        with self._lock:
            self._outbox += text.encode("ascii", "replace")

    def set_bump(self, left: bool = False, right: bool = False) -> None:
        with self._lock:
            self.state.bumps = (2 if left else 0) | (1 if right else 0)

    def set_wheel_drop(self, left: bool = False, right: bool = False) -> None:
        with self._lock:
            self.state.drops = (8 if left else 0) | (4 if right else 0)

    def set_cliff(self, which: int = 1, on: bool = True) -> None:
        """which: 0 left, 1 front left, 2 front right, 3 right."""
        with self._lock:
            self.state.cliffs[which] = 1 if on else 0

    # ------------------------------------------------------------------ loop
    def _run(self) -> None:
        t0 = time.monotonic()
        k = 1
        last = t0
        while self._running.is_set():
            deadline = t0 + k * _TICK
            while True:
                now = time.monotonic()
                wait = deadline - now
                fd = self._master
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
                        with self._lock:
                            self.counters["bytes_in"] += len(data)
                            for b in data:
                                self._byte(b)
            now = time.monotonic()
            with self._lock:
                self._tick(now - last)
            last = now
            k += 1
            late = int((time.monotonic() - t0) / _TICK) - k
            if late > 0:
                self.counters["tick_misses"] += late
                k += late
            self._flush()

    def _flush(self) -> None:
        with self._lock:
            if not self._outbox or self._master < 0:
                return
            data = bytearray(self._outbox)
            self._outbox.clear()
            fd = self._master
            f = self.faults
            if f.drop_next:
                n = min(f.drop_next, len(data))
                del data[:n]
                f.drop_next -= n
            if f.corrupt_next and data:
                n = min(f.corrupt_next, len(data))
                for i in range(n):
                    data[i] ^= 0x5A
                f.corrupt_next -= n
            delay, f.delay_s = f.delay_s, 0.0
        if delay:
            time.sleep(delay)
        try:
            os.write(fd, bytes(data))
        except OSError:
            pass

    # ------------------------------------------------------------------ kinematics
    def _tick(self, dt: float) -> None:
        s = self.state
        if self._baud_at and time.monotonic() >= self._baud_at[0]:
            self.baud = self._baud_at[1]
            self._baud_at = None
        b = self.profile.wheelbase_mm
        dl, dr = s.v_left * dt, s.v_right * dt
        dth = (dr - dl) / b
        d = (dl + dr) / 2
        mid = s.theta + dth / 2
        s.x_mm += d * math.cos(mid)
        s.y_mm += d * math.sin(mid)
        s.theta += dth
        if self.profile.mm_per_count:
            s.enc_left += dl / self.profile.mm_per_count
            s.enc_right += dr / self.profile.mm_per_count
        s.dist_acc += d
        s.angle_acc += math.degrees(dth)
        s.charge_mah = max(0.0, s.charge_mah - 0.0002 * dt * 1000)
        if s.mode == 2:
            moving_fwd = (s.v_left + s.v_right) > 0
            if s.drops or (any(s.cliffs) and (moving_fwd or s.v_left != s.v_right)):
                s.v_left = s.v_right = 0.0  # Safe-mode safety stop -> Passive (OI §3)
                s.mode = 1
        if s.streaming and s.stream_ids:
            body = bytearray()
            for pid in s.stream_ids:
                body.append(pid)
                body += self._packet(pid)
            frame = bytearray([P.STREAM_HEADER, len(body)]) + body
            frame.append(P.checksum(bytes([len(body)]) + bytes(body)))
            if len(frame) > int(_TICK * self.baud / 10):
                self.counters["over_budget"] += 1
                frame[-1] ^= 0xFF
            self._outbox += frame
            self.counters["frames"] += 1

    # ------------------------------------------------------------------ sensors
    def _value(self, pid: int) -> int:
        s = self.state
        if pid == 7:
            return s.bumps | s.drops
        if 9 <= pid <= 12:
            return s.cliffs[pid - 9]
        if pid == 17:
            return 255 if self.model is Model.CREATE1 else 0
        if pid == 19:
            v, s.dist_acc = s.dist_acc, 0.0
            return int(round(v))
        if pid == 20:
            v, s.angle_acc = s.angle_acc, 0.0
            return int(round(v))
        if pid == 21:
            return 0
        if pid == 22:
            return 15600
        if pid == 23:
            return -int(150 + 0.5 * (abs(s.v_left) + abs(s.v_right)))
        if pid == 24:
            return 25
        if pid == 25:
            return int(s.charge_mah)
        if pid == 26:
            return 3000
        if 28 <= pid <= 31:
            return 2000 if s.cliffs[pid - 28] == 0 else 50
        if pid == 35:
            return s.mode + (1 if self.faults.mode_plus_one else 0)
        if pid == 38:
            return len(s.stream_ids)
        if 39 <= pid <= 42:
            return s.req[pid]
        if pid == 43:
            return int(math.floor(s.enc_left))
        if pid == 44:
            return int(math.floor(s.enc_right))
        if pid in (54, 55):
            return int(abs(s.v_left if pid == 54 else s.v_right) * 0.5)
        if pid == 58:
            return 1 if (s.v_left + s.v_right) > 0 and s.v_left == s.v_right else 0
        return 0

    def _packet(self, pid: int) -> bytes:
        try:
            ids = P.members(pid, self.model)
        except P.OIError:
            return b""  # unknown ID: no reply bytes (OI §16)
        return b"".join(P.encode_value(m, self._value(m), self.model) for m in ids)

    # ------------------------------------------------------------------ commands
    def _byte(self, b: int) -> None:
        pend = self._pending
        if not pend:
            s = self.state
            if s.mode == 0 and not (b == P.START or (b == P.RESET and self.profile.has_reset_stop)):
                self.counters["ignored_off"] += 1
                return
            if _data_len(b, self.model, None) is None:
                self.counters["unknown_opcode"] += 1
                return
        pend.append(b)
        op = pend[0]
        need = _data_len(op, self.model, pend[1] if len(pend) > 1 else None)
        if need == -2:  # song: [op][num][N][2N bytes]
            if len(pend) < 3:
                return
            need = 2 + 2 * pend[2]
        if need == -1 or len(pend) - 1 < need:
            return
        cmd = bytes(pend)
        pend.clear()
        self._execute(cmd)

    def _execute(self, cmd: bytes) -> None:
        s = self.state
        op, data = cmd[0], cmd[1:]
        if op == P.START:
            s.mode = 1
        elif op == P.RESET or op == P.STOP:
            s.mode = 0
            s.streaming = False
            s.v_left = s.v_right = 0.0
            if op == P.RESET:
                self._outbox += b"Soft reset!\r\nbl-start\r\nr3_robot/tags/release-3.4.1:6952\r\n"
        elif op == P.BAUD:
            if data[0] < len(P.BAUD_CODES):
                # the host waits 100 ms before using the new rate (OI §2); the line budget
                # follows then
                self._baud_at = (time.monotonic() + 0.1, P.BAUD_CODES[data[0]])
        elif op in (P.SAFE, P.CONTROL):
            s.mode = 2
        elif op == P.FULL:
            s.mode = 3
        elif op in (P.POWER, P.SPOT, P.CLEAN, P.MAX, P.SEEK_DOCK):
            s.mode = 1
            s.v_left = s.v_right = 0.0
        elif op == P.SENSORS:
            self._outbox += self._packet(data[0])
        elif op == P.QUERY_LIST:
            for pid in data[1:]:
                self._outbox += self._packet(pid)
        elif op == P.STREAM:
            s.stream_ids = [pid for pid in data[1:] if self._known(pid)]
            s.streaming = bool(s.stream_ids)
        elif op == P.PAUSE_RESUME:
            s.streaming = bool(data[0]) and bool(s.stream_ids)
        elif op in (P.DRIVE, P.DRIVE_DIRECT, P.DRIVE_PWM, P.LEDS, P.PLAY, P.MOTORS, P.PWM_MOTORS):
            if s.mode < 2:
                self.counters["rejected_passive"] += 1
                return
            if op == P.DRIVE:
                v = int.from_bytes(data[0:2], "big", signed=True)
                r = int.from_bytes(data[2:4], "big", signed=True)
                s.req[39], s.req[40] = v, r
                self._set_drive(v, r)
            elif op == P.DRIVE_DIRECT:
                vr = int.from_bytes(data[0:2], "big", signed=True)
                vl = int.from_bytes(data[2:4], "big", signed=True)
                s.req[41], s.req[42] = vr, vl
                s.v_right = float(max(-500, min(500, vr)))
                s.v_left = float(max(-500, min(500, vl)))

    def _known(self, pid: int) -> bool:
        try:
            P.members(pid, self.model)
            return True
        except P.OIError:
            return False

    def _set_drive(self, v: int, r: int) -> None:
        s = self.state
        v = max(-500, min(500, v))
        half = self.profile.wheelbase_mm / 2
        if r in (32767, -32768):
            s.v_left = s.v_right = float(v)
        elif r == 1:  # spin counter-clockwise
            s.v_left, s.v_right = -float(v), float(v)
        elif r == -1:
            s.v_left, s.v_right = float(v), -float(v)
        else:
            r = max(-2000, min(2000, r))
            s.v_right = v * (r + half) / r
            s.v_left = v * (r - half) / r
