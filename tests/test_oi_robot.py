import math
import os
import signal
import subprocess
import sys
import time

import pytest

from swerve.hw.oi_data import wrap16
from swerve.hw.oi_robot import Robot
from swerve.hw.oi_serial import LinkError
from swerve.sim.oi.pty import RobotSim

from helpers import wait_until


@pytest.fixture(params=["create2", "roomba500", "create"])
def robot(request):
    sim = RobotSim(request.param).start()
    r = Robot(sim.port, request.param, watchdog_s=0.5)
    yield sim, r
    r.close()
    sim.stop()


def test_wrap16():
    assert wrap16(5 - 65533) == 8
    assert wrap16(65533 - 5) == -8
    assert wrap16(100 - 50) == 50


def test_modes_drive_stream_odometry(robot):
    sim, r = robot
    with pytest.raises(LinkError):  # powered up in Off: the OI answers nothing but Start
        r.mode()
    r.start()
    assert r.mode() == "safe"  # start() takes over: stopped, in Safe mode
    r.set_mode("passive")
    r.drive(200, 500)  # in Passive: parsed and not applied
    time.sleep(0.05)
    assert sim.counters["rejected_passive"] == 1
    r.set_mode("safe")
    r.stream()
    assert wait_until(lambda: r.stream_stats.frames > 3)
    t_end = time.monotonic() + 0.5  # 0.5 s at 400 mm/s (OI limit 500): about 200 mm
    while time.monotonic() < t_end:
        r.drive(400, 500)
        time.sleep(0.1)
    r.stop_motion()
    time.sleep(0.1)
    x, y, th = sim.pose()
    assert math.hypot(x, y) > 150  # it moved about 200 mm
    if sim.model.value == "create":
        # Create 1 has no encoders: 1 mm / 1 degree per 15 ms report loses slow turns (OI §12),
        # so only the distance is trustworthy
        assert wait_until(lambda: abs(math.hypot(r.odometry().x_mm, r.odometry().y_mm)
                                      - math.hypot(x, y)) < 15, 1.0)
        return
    assert wait_until(lambda: abs(r.odometry().x_mm - sim.pose()[0]) < 3, 1.0)
    od = r.odometry()
    assert abs(od.x_mm - x) < 3 and abs(od.y_mm - y) < 3
    assert abs(od.theta - th) < 0.01


def test_resync_after_corruption_and_firmware_text(robot):
    sim, r = robot
    r.start()
    r.stream()
    assert wait_until(lambda: r.stream_stats.frames > 3)
    sim.device.corrupt_bytes(5)
    sim.device.emit_text("battery-current-zero 1234\r\n")
    before = r.stream_stats.frames
    assert wait_until(lambda: r.stream_stats.frames > before + 5)
    assert r.stream_stats.bytes_dropped > 0


def test_watchdog_stops_the_robot(robot):
    sim, r = robot
    r.start()
    r.set_mode("safe")
    r.drive_direct(100, 100)
    assert wait_until(lambda: sim.state.v_left == 100)
    assert wait_until(lambda: sim.state.v_left == 0 and sim.state.v_right == 0, 1.5)
    assert r.watchdog_stops == 1


def test_safe_mode_drops_to_passive_on_cliff(robot):
    sim, r = robot
    r.start()
    r.set_mode("safe")
    r.stream()
    r.drive(100, 32767)
    assert wait_until(lambda: sim.state.v_left == 100)
    sim.device.set_cliff(1, True)
    assert wait_until(lambda: r.latest().get(35) == 1 and r.latest().get(10) == 1)
    assert sim.state.v_left == 0 and r.mode() == "passive"


def test_reconnect_after_port_closes_and_reopens():
    sim = RobotSim("create2").start()
    r = Robot(sim.port, "create2")
    try:
        r.start()
        r.set_mode("safe")
        r.stream()
        assert wait_until(lambda: r.stream_stats.frames > 3)
        sim.reopen_port(down_s=0.3)
        assert wait_until(lambda: r.link.reconnects >= 1, 5.0)
        before = r.stream_stats.frames
        assert wait_until(lambda: r.stream_stats.frames > before + 5, 3.0)
    finally:
        r.close()
        sim.stop()


def test_start_on_a_robot_left_streaming_by_a_dead_host():
    """A driver killed with -9 leaves the robot in Safe, driving, streaming; the next driver
    must still read its mode and take over (the supervisor restarts drivers)."""
    import serial

    from swerve.hw import oi_commands as C
    from swerve.hw.oi_packets import Model
    sim = RobotSim("create2").start()
    dead = serial.serial_for_url(sim.port, baudrate=115200, timeout=0.1)
    dead.write(C.start() + C.safe() + C.drive_direct(100, 100)
               + C.stream(Model.CREATE2, [7, 35, 43, 44]))
    dead.close()
    assert wait_until(lambda: sim.state.streaming and sim.state.v_left == 100)
    time.sleep(0.1)  # frames pile up on the line
    r = Robot(sim.port, "create2")
    try:
        r.start()
        r.set_mode("safe")
        r.stream()
        assert wait_until(lambda: r.stream_stats.frames > 5)
        r.drive_direct(0, 0)
        assert wait_until(lambda: sim.state.v_left == 0)
    finally:
        r.close()
        sim.stop()


def test_close_leaves_robot_stopped_in_passive():
    sim = RobotSim("create2").start()
    r = Robot(sim.port, "create2", watchdog_s=5.0)
    r.start()
    r.set_mode("full")
    r.drive_direct(200, 200)
    assert wait_until(lambda: sim.state.v_left == 200)
    r.close()
    assert wait_until(lambda: sim.state.mode == 1 and sim.state.v_left == 0)
    sim.stop()


@pytest.mark.e2e  # a process of its own
def test_robot_sim_cli_prints_port_and_stops_on_sigterm():
    p = subprocess.Popen([sys.executable, "-m", "swerve.services.cli", "robot-sim", "--model",
                          "roomba500", "--print-port"], stdout=subprocess.PIPE, text=True)
    try:
        port = p.stdout.readline().strip()
        assert os.path.exists(port)
        r = Robot(port, "roomba500")
        r.start()
        assert r.mode() == "safe"
        r.close()
    finally:
        p.send_signal(signal.SIGTERM)
        assert p.wait(timeout=5) == 0


def test_baud_command_changes_the_line_budget():
    from swerve.hw import oi_commands as C
    sim = RobotSim("create2").start()
    r = Robot(sim.port, "create2")
    try:
        r.start()
        r.link.write(C.baud(57600))
        assert wait_until(lambda: sim.baud == 57600, 1.0)
        r.stream([100])  # an 84-byte frame fits the 86 bytes per 15 ms at 57600 baud
        assert wait_until(lambda: r.stream_stats.frames > 3)
        assert sim.counters["over_budget"] == 0 and r.stream_stats.bad_checksum == 0
    finally:
        r.close()
        sim.stop()


def test_keep_awake_is_switched_off_without_modem_lines():
    sim = RobotSim("create2").start()
    r = Robot(sim.port, "create2", keep_awake_s=0.1)
    try:
        r.start()
        r.set_mode("passive")  # only Passive robots fall asleep
        assert wait_until(lambda: r.keep_awake_supported is False, 2.0)
        assert r.mode() == "passive"  # the driver keeps working
    finally:
        r.close()
        sim.stop()


def test_link_loss_is_reported():
    sim = RobotSim("create2").start()
    r = Robot(sim.port, "create2")
    r.link.reconnect_s = 0.5
    try:
        r.start()
        r.stream()
        assert wait_until(lambda: r.stream_stats.frames > 3)
        sim.stop()  # the port goes away for good
        assert wait_until(lambda: r.link_error is not None, 5.0)
    finally:
        r.close()


# ---------------------------------------------------------------- stop guarantees (issue 17)
import select  # noqa: E402
import threading  # noqa: E402
import tty  # noqa: E402

import serial  # noqa: E402

from swerve.hw import oi_commands as C  # noqa: E402
from swerve.hw.oi_packets import Model, Packet  # noqa: E402
from swerve.hw.oi_robot import ODOMETRY_IDS_ENC, stop_robot  # noqa: E402
from swerve.sim.oi.pty import PtyEndpoint  # noqa: E402


def leave_driving(port: str, speed: int = 300) -> serial.Serial:
    """What a driver that died (or froze) leaves behind: the robot in Full mode, driving,
    streaming; the returned handle still holds the port (a frozen driver does)."""
    dead = serial.serial_for_url(port, baudrate=115200, timeout=0.1)
    dead.write(C.start() + C.full() + C.drive_direct(speed, speed)
               + C.stream(Model.CREATE2, [7, 35, 43, 44]))
    return dead


def test_agent_silent_robot_stopped_within_half_a_second():
    sim = RobotSim("create2").start()
    r = Robot(sim.port, "create2")  # the default watchdog
    try:
        r.start()
        r.drive_direct(200, 200)
        t_last = time.monotonic()
        assert wait_until(lambda: sim.state.v_left == 200)
        assert wait_until(lambda: sim.state.v_left == 0, 1.0, period=0.002)
        assert time.monotonic() - t_last < 0.5
        assert r.watchdog_stops == 1
    finally:
        r.close()
        sim.stop()


def test_start_stops_a_robot_left_driving_first():
    """A restarted driver's first act is stop + Safe: before, its watchdog armed only with its
    own first drive command, so a robot left driving drove on (60 s and more)."""
    sim = RobotSim("create2").start()
    dead = leave_driving(sim.port)
    try:
        assert wait_until(lambda: sim.state.v_left == 300 and sim.state.mode == 3)
        r = Robot(sim.port, "create2", watchdog_s=60.0)  # not the watchdog: start() itself
        try:
            before = sim.counters["bytes_in"]
            r.start()
            assert sim.state.v_left == 0 and sim.state.v_right == 0
            assert sim.state.mode == 2 and not sim.state.streaming
            assert sim.counters["bytes_in"] - before == len(
                C.start() + C.safe() + C.drive_direct(0, 0) + C.pause_resume(False))
        finally:
            r.close()
    finally:
        dead.close()
        sim.stop()


def test_stop_robot_while_a_frozen_driver_holds_the_port():
    sim = RobotSim("create2").start()
    dead = leave_driving(sim.port)  # still open: the frozen driver's handle
    try:
        assert wait_until(lambda: sim.state.v_left == 300)
        t0 = time.monotonic()
        stop_robot(sim.port, "create2")
        assert wait_until(lambda: sim.state.v_left == 0 and sim.state.v_right == 0, 0.5)
        assert time.monotonic() - t0 < 0.5
        assert sim.state.mode == 2 and sim.state.streaming  # the frozen driver's stream goes on
    finally:
        dead.close()
        sim.stop()
    with pytest.raises(LinkError):
        stop_robot(sim.port, "create2")  # the port is gone: a typed error, not a hang


def test_reconnect_stops_the_robot_that_drove_on_while_the_line_was_down():
    sim = RobotSim("create2").start()
    r = Robot(sim.port, "create2", watchdog_s=60.0)
    try:
        r.start()
        r.stream()
        r.drive_direct(150, 150)
        assert wait_until(lambda: sim.state.v_left == 150)
        sim.reopen_port(down_s=0.3)
        assert sim.state.v_left == 150  # the robot drove on while the line was down
        assert wait_until(lambda: r.link.reconnects >= 1, 5.0)
        assert wait_until(lambda: sim.state.v_left == 0, 1.0)
        assert sim.state.mode == 2
        before = r.stream_stats.frames
        assert wait_until(lambda: r.stream_stats.frames > before + 5, 3.0)
    finally:
        r.close()
        sim.stop()


def test_a_command_never_reopens_the_port_after_a_give_up():
    """After the reconnect window, a drive command reopened the port without a sensor stream;
    now every command fails with LinkError and the port stays closed."""
    sim = RobotSim("create2").start()
    r = Robot(sim.port, "create2", reconnect_s=0.3)
    try:
        r.start()
        r.stream()
        assert wait_until(lambda: r.stream_stats.frames > 3)
        # down for 1 s: well past the 0.3 s reconnect window, back before the test goes on
        down = threading.Thread(target=sim.reopen_port, kwargs={"down_s": 1.0})
        down.start()
        assert wait_until(lambda: r.link_error is not None, 5.0)
        down.join()  # the port is back
        before = sim.counters["bytes_in"]
        for _ in range(3):
            with pytest.raises(LinkError):
                r.drive_direct(100, 100)
        time.sleep(0.1)
        assert not r.link.is_open and sim.counters["bytes_in"] == before
        assert sim.state.v_left == 0
    finally:
        r.close()
        sim.stop()


class FaultyCable:
    """A real serial line between the simulator and the driver that can corrupt the next
    stream frame and fix its checksum (bit errors the checksum misses): the driver opens
    `port`, the cable opens the simulator's port."""

    def __init__(self, sim_port: str, frame_len: int) -> None:
        self.end = PtyEndpoint()
        self.port = self.end.link
        self._sim = os.open(sim_port, os.O_RDWR | os.O_NOCTTY)
        tty.setraw(self._sim)
        self.frame_len = frame_len
        self.edits: list[dict] = []  # per frame to corrupt: {offset: xor mask}
        self._buf = bytearray()
        self._run = True
        self._t = threading.Thread(target=self._loop, daemon=True)
        self._t.start()

    def _loop(self) -> None:
        L = self.frame_len
        while self._run:
            r, _, _ = select.select([self._sim, self.end.master], [], [], 0.05)
            if self.end.master in r:
                os.write(self._sim, os.read(self.end.master, 4096))
            if self._sim in r:
                self._buf += os.read(self._sim, 4096)
                self._forward(L)

    def _forward(self, L: int) -> None:
        buf = self._buf
        while True:
            i = buf.find(19)
            if not self.edits or i < 0:
                os.write(self.end.master, bytes(buf))
                buf.clear()
                return
            if i > 0:
                os.write(self.end.master, bytes(buf[:i]))
                del buf[:i]
            if len(buf) < L:
                return
            if sum(buf[:L]) % 256 == 0 and buf[1] == L - 3:
                for off, mask in self.edits.pop(0).items():
                    buf[off] ^= mask
                buf[L - 1] = (buf[L - 1] - sum(buf[:L])) & 0xFF
                n = L
            else:
                n = 1
            os.write(self.end.master, bytes(buf[:n]))
            del buf[:n]

    def close(self) -> None:
        self._run = False
        self._t.join(1.0)
        os.close(self._sim)
        self.end.remove()


def _offset(ids, pid):
    pos = 2
    for q in ids:
        if q == pid:
            return pos + 1  # the first data byte
        pos += 1 + P.size_of(q, Model.CREATE2)
    raise KeyError(pid)


from swerve.hw import oi_packets as P  # noqa: E402


@pytest.mark.parametrize("what", ["encoder", "voltage"])
def test_frames_that_pass_the_checksum_but_cannot_be_true_are_rejected(what):
    """Two flipped bits in an encoder's high byte (with the checksum still 0) made odometry
    jump by metres; an impossible voltage went through as a reading."""
    ids = [int(i) for i in ODOMETRY_IDS_ENC]
    sim = RobotSim("create2").start()
    cable = FaultyCable(sim.port, 3 + sum(1 + P.size_of(i, Model.CREATE2) for i in ids))
    r = Robot(cable.port, "create2", watchdog_s=60.0)
    try:
        r.start()
        r.stream()
        assert wait_until(lambda: r.stream_stats.frames > 5)
        r.drive_direct(100, 100)
        time.sleep(0.3)
        if what == "encoder":
            edit = {_offset(ids, Packet.LEFT_ENCODER): 0x41}  # bits 8 and 14 of the count
        else:
            edit = {_offset(ids, Packet.VOLTAGE): 0xC0}  # 15.6 V -> 64.8 V
        cable.edits += [edit] * 3
        assert wait_until(lambda: not cable.edits, 2.0)
        time.sleep(0.2)
        r.stop_motion()
        time.sleep(0.2)
        assert r.stream_stats.implausible == 3 and r.rejected_frames == 3
        x, y, _ = sim.pose()
        od = r.odometry()
        assert abs(od.x_mm - x) < 5 and abs(od.y_mm - y) < 5, (od, x, y)
        assert 5000 <= r.latest()[Packet.VOLTAGE] <= 22000
    finally:
        r.close()
        cable.close()
        sim.stop()


@pytest.mark.e2e  # a process of its own
def test_guard_process_stops_on_silence_and_on_death_not_on_goodbye():
    sim = RobotSim("create2").start()
    dead = leave_driving(sim.port, 200)

    def guard():
        return subprocess.Popen([sys.executable, "-m", "swerve.hw.oi_guard", sim.port,
                                 "create2", "0.3"], stdin=subprocess.PIPE,
                                stderr=subprocess.PIPE)
    try:
        assert wait_until(lambda: sim.state.v_left == 200)
        g = guard()
        for _ in range(20):  # heartbeats: the robot drives on
            g.stdin.write(b"."), g.stdin.flush()
            time.sleep(0.03)
        assert sim.state.v_left == 200
        t0 = time.monotonic()  # silence: stopped after 0.3 s, the guard keeps watching
        assert wait_until(lambda: sim.state.v_left == 0, 2.0, period=0.002)
        assert 0.25 < time.monotonic() - t0 < 1.0 and g.poll() is None
        dead.write(C.drive_direct(200, 200))
        assert wait_until(lambda: sim.state.v_left == 200)
        g.stdin.close()  # the pipe closes without a goodbye: the driver died
        assert g.wait(timeout=2) == 0
        assert wait_until(lambda: sim.state.v_left == 0, 0.5)
        dead.write(C.drive_direct(200, 200))
        assert wait_until(lambda: sim.state.v_left == 200)
        g = guard()
        g.stdin.write(b"Q"), g.stdin.close()  # goodbye: no stop of its own
        assert g.wait(timeout=2) == 0
        time.sleep(0.1)
        assert sim.state.v_left == 200
    finally:
        dead.close()
        sim.stop()
    p = subprocess.run([sys.executable, "-m", "swerve.hw.oi_guard", "/dev/null", "create2", "-1"],
                       capture_output=True, text=True, timeout=10)
    assert p.returncode == 2 and "TIMEOUT_S" in p.stderr


@pytest.mark.parametrize("real", ["create", "roomba500", "create2"])
def test_identify_names_the_model_on_the_line_whatever_it_was_told(real):
    """The OI has no model query; what a model answers tells (packets 43-58: Roombas only,
    Stop 173: Create 2 only). The robot is left stopped in Safe, and a mute line is an error."""
    told = "create2" if real != "create2" else "create"
    with RobotSim(real) as sim:
        r = Robot(sim.port, told, keep_awake_s=None)
        try:
            r.start()
            t = time.monotonic()
            assert r.identify().value == real
            assert time.monotonic() - t < 2.0
            assert r.mode() == "safe" and sim.state.v_left == sim.state.v_right == 0
        finally:
            r.close()


def test_identify_on_a_mute_line_is_a_link_error():
    master, slave = os.openpty()  # a port nobody answers on
    try:
        r = Robot(os.ttyname(slave), "create2", keep_awake_s=None)
        try:
            with pytest.raises(LinkError, match="answers nothing"):
                r.identify()
        finally:
            r.close()
    finally:
        os.close(master)
        os.close(slave)


def test_the_simulator_keeps_its_own_record(tmp_path):
    from swerve.sim.oi.pty import read_record
    rec = tmp_path / "sim.csv"
    with RobotSim("create2", record=str(rec)) as sim:
        r = Robot(sim.port, "create2", keep_awake_s=None)
        try:
            r.start()
            r.drive_direct(100, 100)
            time.sleep(0.3)
            r.stop_motion()
            time.sleep(0.1)
        finally:
            r.close()
    rows = read_record(str(rec))
    assert len(rows) > 20  # every 15 ms tick
    driving = [row for row in rows if row[2] == 100 and row[3] == 100]
    assert driving and rows[-1][2] == rows[-1][3] == 0 and rows[-1][1] == 1  # Passive
    assert rows[-1][4] == pytest.approx(sim.state.x_mm, abs=0.01) and rows[-1][4] > 20
    assert all(b[0] >= a[0] for a, b in zip(rows, rows[1:]))
