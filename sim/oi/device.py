"""The simulated iRobot's Open Interface device (Create 1, Roomba 500, Create 2): bytes in,
bytes out, no port and no clock of its own -- the endpoint (sim/oi/pty) feeds it what the host
wrote, ticks it every 15 ms with the time, and writes out what it says.

Decoding uses hw's tables (opcodes and their data lengths, packet IDs, groups, sizes and
encodings: hw/oi_packets).
Modes and their transition rules, Drive / Drive Direct through the differential drive
(sim/oi/drive), every packet and group of the model, a 15 ms stream with header-inclusive
checksums, the 15 ms line budget of the model's baud rate, and the choices of OI §16 where the
specs are silent:
- Off mode hears only Start (and Reset on Create 2); other bytes are dropped one by one.
- Actuator commands in Passive are parsed, consumed and not applied (counted).
- A truncated command waits forever for its data bytes (no inter-byte timeout).
- An unknown opcode is dropped (one byte, counted); an unknown packet ID gets no reply bytes.
- Distance/angle accumulators reset on each report and saturate at int16.
- A stream frame over the 15 ms budget is sent with its checksum byte corrupted.
- No OI-level watchdog (the robot has none): the host driver must stop it.
Fault injection lives here: drop, corrupt or delay outgoing bytes, emit firmware text, raise a
cliff (the port's close/reopen is the endpoint's, sim/oi/pty.RobotSim.reopen_port).
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, field

from ...hw import oi_packets as P
from ...hw.oi_packets import PROFILES, Model
from . import drive

TICK_S = P.STREAM_PERIOD_S


@dataclass
class Faults:
    """Pending output faults, consumed as the bytes go out."""

    drop_next: int = 0
    corrupt_next: int = 0
    delay_s: float = 0.0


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


class OIDevice:
    """One robot's OI. Thread-safe: the endpoint's loop and a test's fault calls may meet."""

    def __init__(self, model: Model | str = Model.CREATE2, power_on_mode: int = 0,
                 baud: int | None = None) -> None:
        self.model = Model(model)
        self.profile = PROFILES[self.model]
        self.baud = baud or self.profile.baud  # the line rate whose 15 ms budget frames must fit
        self.state = SimState(mode=power_on_mode)
        self.faults = Faults()
        self.counters = {"unknown_opcode": 0, "rejected_passive": 0, "ignored_off": 0,
                         "frames": 0, "over_budget": 0, "tick_misses": 0, "bytes_in": 0,
                         "bytes_wrong_baud": 0}
        # what the host sent, as the robot saw it: the commands executed, by opcode, and the
        # line rate the host's port was set to (None: not known, e.g. bytes fed directly)
        self.opcodes: dict[int, int] = {}
        self.line_baud: int | None = None
        self.lock = threading.RLock()
        self._outbox = bytearray()
        self._pending = bytearray()
        self._baud_at: tuple[float, int] | None = None

    # ------------------------------------------------------------------ endpoint side
    def feed(self, data: bytes, now: float, line_baud: int | None = None) -> None:
        """Bytes the host wrote, at monotonic time `now`; `line_baud` the rate the host's side
        of the line was set to. Bytes at another rate than the robot's are counted
        (`bytes_wrong_baud`: a real robot would read garbage) and still decoded, so a test can
        see a driver's wrong rate without the simulator hiding the rest."""
        with self.lock:
            self.counters["bytes_in"] += len(data)
            if line_baud is not None:
                self.line_baud = line_baud
                if line_baud != self.baud:
                    self.counters["bytes_wrong_baud"] += len(data)
            for b in data:
                self._byte(b, now)

    def tick(self, dt: float, now: float) -> None:
        """One stream period: move the wheels for dt, apply safety stops, emit a frame."""
        with self.lock:
            self._tick(dt, now)

    def take_output(self) -> tuple[bytes, float]:
        """What the device says now, after the pending output faults, and how long to hold it
        back (the `delay` fault)."""
        with self.lock:
            if not self._outbox:
                return b"", 0.0
            data = bytearray(self._outbox)
            self._outbox.clear()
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
            return bytes(data), delay

    def line_reset(self) -> None:
        """The port closed: a half-received command and unsent bytes are lost."""
        with self.lock:
            self._pending.clear()
            self._outbox.clear()

    def pose(self) -> tuple[float, float, float]:
        """True pose (x mm, y mm, theta rad CCW) for tests and the world service."""
        with self.lock:
            return self.state.x_mm, self.state.y_mm, self.state.theta

    # ------------------------------------------------------------------ faults
    def drop_bytes(self, n: int) -> None:
        """Drop the next n outgoing bytes (a frame cut short)."""
        with self.lock:
            self.faults.drop_next += n

    def corrupt_bytes(self, n: int) -> None:
        """Flip bits (xor 0x5A) in the next n outgoing bytes."""
        with self.lock:
            self.faults.corrupt_next += n

    def delay(self, seconds: float) -> None:
        """Hold the next outgoing bytes back for `seconds`."""
        with self.lock:
            self.faults.delay_s = seconds

    def emit_text(self, text: str) -> None:
        """Firmware text between frames (OI §15)."""
        with self.lock:
            self._outbox += text.encode("ascii", "replace")

    def set_cliff(self, which: int = 1, on: bool = True) -> None:
        """which: 0 left, 1 front left, 2 front right, 3 right."""
        with self.lock:
            self.state.cliffs[which] = 1 if on else 0

    # ------------------------------------------------------------------ kinematics
    def _tick(self, dt: float, now: float) -> None:
        s = self.state
        if self._baud_at and now >= self._baud_at[0]:
            self.baud = self._baud_at[1]
            self._baud_at = None
        s.x_mm, s.y_mm, s.theta, dl, dr, dth = drive.advance(
            s.x_mm, s.y_mm, s.theta, s.v_left, s.v_right, dt, self.profile.wheelbase_mm)
        if self.profile.mm_per_count:
            s.enc_left += dl / self.profile.mm_per_count
            s.enc_right += dr / self.profile.mm_per_count
        s.dist_acc += (dl + dr) / 2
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
            if len(frame) > int(TICK_S * self.baud / 10):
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
            return s.mode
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
    def _byte(self, b: int, now: float) -> None:
        pend = self._pending
        if not pend:
            s = self.state
            if s.mode == 0 and not (b == P.START or (b == P.RESET and self.profile.has_reset_stop)):
                self.counters["ignored_off"] += 1
                return
            if P.command_data_len(b, self.model) is None:
                self.counters["unknown_opcode"] += 1
                return
        pend.append(b)
        need = P.command_data_len(pend[0], self.model, bytes(pend[1:]))  # -1: length not known yet
        if need == -1 or len(pend) - 1 < need:
            return
        cmd = bytes(pend)
        pend.clear()
        self.opcodes[cmd[0]] = self.opcodes.get(cmd[0], 0) + 1
        self._execute(cmd, now)

    def _execute(self, cmd: bytes, now: float) -> None:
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
                self._baud_at = (now + 0.1, P.BAUD_CODES[data[0]])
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
                s.v_left, s.v_right = drive.drive_wheels(v, r, self.profile.wheelbase_mm)
            elif op == P.DRIVE_DIRECT:
                vr = int.from_bytes(data[0:2], "big", signed=True)
                vl = int.from_bytes(data[2:4], "big", signed=True)
                s.req[41], s.req[42] = vr, vl
                s.v_right = drive.clamp_speed(vr)
                s.v_left = drive.clamp_speed(vl)

    def _known(self, pid: int) -> bool:
        try:
            P.members(pid, self.model)
            return True
        except P.OIError:
            return False
