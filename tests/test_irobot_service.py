import json
import math
import threading
import os
import signal
import subprocess
import sys
import time

import pytest
import serial

from swerve.common import messages as M
from swerve.hw import oi_commands as C
from swerve.hw.oi_packets import Model
from swerve.hw.oi_robot import stop_robot
from swerve.services.bus import Bus
from swerve.services.supervisor import free_port
from swerve.sim.oi.pty import RobotSim

from helpers import wait_until


pytestmark = pytest.mark.e2e


def test_driver_service_on_the_bus(tmp_path):
    port = free_port()
    sim = RobotSim("create2").start()
    bus = Bus("test", "t/robot/robot0", {"mode": "peer", "listen": [f"tcp/127.0.0.1:{port}"]})
    states, faults = [], []
    bus.subscribe("robot", states.append)
    bus.subscribe("event", lambda e: faults.append(e) if e.kind == "fault" else None)
    p = subprocess.Popen([sys.executable, "-m", "swerve.services.cli", "service", "irobot",
                          "--port", sim.port, "--model", "create2", "--game", "t",
                          "--connect", f"tcp/127.0.0.1:{port}", "--out", str(tmp_path)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert wait_until(lambda: "irobot" in bus.alive(0.3), 60)
        assert wait_until(lambda: states and states[-1].mode == "safe", 10)
        for _ in range(10):
            bus.publish("drive", lambda h: M.DriveCommand(h, 0.2, 0.0))
            time.sleep(0.1)
        t_last = time.monotonic()
        assert sim.state.v_left == 200 and sim.state.v_right == 200
        # commands stop (the agent is silent): the driver's watchdog stops the robot in 0.5 s
        assert wait_until(lambda: sim.state.v_left == 0, 1.5, period=0.002)
        assert time.monotonic() - t_last < 0.5
        x = sim.pose()[0]
        assert wait_until(lambda: abs(states[-1].x * 1000 - x) < 5, 2)
        sim.device.set_cliff(1, True)
        bus.publish("drive", lambda h: M.DriveCommand(h, 0.1, 0.0))
        assert wait_until(lambda: any(f.detail.get("fault") == "safety" for f in faults), 3)
        assert wait_until(lambda: states[-1].cliffs != 0, 2)
        sim.device.set_cliff(1, False)
    finally:
        p.send_signal(signal.SIGTERM)
        rc = p.wait(timeout=10)
        bus.close()
    assert rc == 0, p.stderr.read()[-2000:]
    assert sim.state.mode == 1 and sim.state.v_left == 0  # left stopped in Passive
    sim.stop()


def leave_driving(port: str, speed: int = 300) -> serial.Serial:
    """A dead driver's legacy: the robot in Full mode, driving, streaming."""
    dead = serial.serial_for_url(port, baudrate=115200, timeout=0.1)
    dead.write(C.start() + C.full() + C.drive_direct(speed, speed)
               + C.stream(Model.CREATE2, [7, 35, 43, 44]))
    return dead


def service(tmp_path, sim_port: str, endpoint: str, **params) -> subprocess.Popen:
    cfg = {"game": "t", "out": str(tmp_path), "bus": {"mode": "peer", "connect": [endpoint]},
           "params": {"port": sim_port, "model": "create2", "robot": "robot0", **params}}
    path = tmp_path / "irobot.config.json"
    path.write_text(json.dumps(cfg))
    return subprocess.Popen([sys.executable, "-m", "swerve.services.service", "irobot",
                             "--config", str(path)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def test_a_restarted_driver_stops_the_robot_before_anything_else(tmp_path):
    """The robot its predecessor left at 300 mm/s is stopped within 2 s of the new process's
    start, before the driver is on the bus (it published nothing yet)."""
    port = free_port()
    sim = RobotSim("create2").start()
    bus = Bus("test", "t/robot/robot0", {"mode": "peer", "listen": [f"tcp/127.0.0.1:{port}"]})
    states = []
    bus.subscribe("robot", lambda m: states.append(time.monotonic()))
    dead = leave_driving(sim.port)
    assert wait_until(lambda: sim.state.v_left == 300)
    t0 = time.monotonic()
    p = service(tmp_path, sim.port, f"tcp/127.0.0.1:{port}", watchdog_s=60.0)
    try:
        assert wait_until(lambda: sim.state.v_left == 0 and sim.state.v_right == 0, 5.0,
                          period=0.002)
        t_stop = time.monotonic()
        assert t_stop - t0 < 2.0
        assert wait_until(lambda: states, 30)
        assert t_stop < states[0]
    finally:
        p.send_signal(signal.SIGTERM)
        rc = p.wait(timeout=10)
        dead.close()
        bus.close()
        sim.stop()
    assert rc == 0, p.stderr.read()[-2000:]


def test_a_driver_that_loses_its_port_for_good_exits_non_zero(tmp_path):
    port = free_port()
    sim = RobotSim("create2").start()
    bus = Bus("test", "t/robot/robot0", {"mode": "peer", "listen": [f"tcp/127.0.0.1:{port}"]})
    faults = []
    bus.subscribe("event", lambda e: faults.append(e.detail) if e.kind == "fault" else None)
    states = []
    bus.subscribe("robot", states.append)
    p = service(tmp_path, sim.port, f"tcp/127.0.0.1:{port}", reconnect_s=0.5)
    try:
        assert wait_until(lambda: states and states[-1].mode == "safe", 60)
        sim.stop()  # unplugged for longer than the reconnect window
        rc = p.wait(timeout=10)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
        bus.close()
    assert rc == 3, p.stderr.read()[-2000:]
    assert any(f.get("fault") == "link_lost" for f in faults)
    stats = json.loads((tmp_path / "irobot-robot0.json").read_text())
    assert stats["link_error"]


def test_a_supervisor_stops_the_robot_of_a_frozen_driver(tmp_path):
    """SIGSTOP freezes the driver with its watchdog: the robot drove on for the whole freeze.
    stop_robot (what a supervisor calls) stops it while the frozen driver holds the port, and
    the driver carries on after SIGCONT."""
    port = free_port()
    sim = RobotSim("create2").start()
    bus = Bus("test", "t/robot/robot0", {"mode": "peer", "listen": [f"tcp/127.0.0.1:{port}"]})
    states = []
    bus.subscribe("robot", states.append)
    p = service(tmp_path, sim.port, f"tcp/127.0.0.1:{port}", guard_s=0)  # no guard process
    try:
        assert wait_until(lambda: states and states[-1].mode == "safe", 60)
        for _ in range(5):
            bus.publish("drive", lambda h: M.DriveCommand(h, 0.3, 0.0))
            time.sleep(0.05)
        assert wait_until(lambda: sim.state.v_left == 300)
        os.kill(p.pid, signal.SIGSTOP)
        time.sleep(1.0)
        assert sim.state.v_left == 300  # frozen: nothing on the robot's side stops it
        t0 = time.monotonic()
        stop_robot(sim.port, "create2")
        assert wait_until(lambda: sim.state.v_left == 0, 0.5, period=0.002)
        assert time.monotonic() - t0 < 0.5
        os.kill(p.pid, signal.SIGCONT)
        n = len(states)
        assert wait_until(lambda: len(states) > n + 5, 5.0)
        for _ in range(10):
            bus.publish("drive", lambda h: M.DriveCommand(h, 0.1, 0.0))
            time.sleep(0.05)
        assert wait_until(lambda: sim.state.v_left == 100, 2.0)
    finally:
        os.kill(p.pid, signal.SIGCONT)
        p.send_signal(signal.SIGTERM)
        rc = p.wait(timeout=10)
        bus.close()
        sim.stop()
    assert rc == 0, p.stderr.read()[-2000:]


def guards_of(port: str) -> list[int]:
    """Pids of the guard processes watching this port."""
    out = []
    for pid in os.listdir("/proc"):
        if pid.isdigit():
            try:
                cmd = open(f"/proc/{pid}/cmdline", "rb").read().split(b"\0")
            except OSError:
                continue
            if b"swerve.hw.oi_guard" in cmd and port.encode() in cmd:
                out.append(int(pid))
    return out


def _driving_service(tmp_path, speed=0.3, **params):
    port = free_port()
    sim = RobotSim("create2").start()
    bus = Bus("test", "t/robot/robot0", {"mode": "peer", "listen": [f"tcp/127.0.0.1:{port}"]})
    states = []
    bus.subscribe("robot", states.append)
    p = service(tmp_path, sim.port, f"tcp/127.0.0.1:{port}", **params)
    assert wait_until(lambda: states and states[-1].mode == "safe", 60)
    for _ in range(5):
        bus.publish("drive", lambda h: M.DriveCommand(h, speed, 0.0))
        time.sleep(0.05)
    assert wait_until(lambda: sim.state.v_left == int(speed * 1000))
    return sim, bus, states, p


def test_the_guard_stops_the_robot_when_its_driver_is_killed(tmp_path):
    """SIGKILL of the driver: the robot used to drive on (300/300 after 5 s)."""
    sim, bus, states, p = _driving_service(tmp_path, watchdog_s=60.0)
    try:
        guards = guards_of(sim.port)
        assert len(guards) == 1
        t0 = time.monotonic()
        p.kill()
        p.wait()
        assert wait_until(lambda: sim.state.v_left == 0 and sim.state.v_right == 0, 2.0,
                          period=0.002)
        assert time.monotonic() - t0 < 0.5
        assert wait_until(lambda: not guards_of(sim.port), 2.0)  # and the guard is gone
    finally:
        bus.close()
        sim.stop()


def test_the_guard_stops_the_robot_of_a_frozen_driver(tmp_path):
    """SIGSTOP 3 s at 300 mm/s: the robot drove all 3 s; now it stops after guard_s."""
    sim, bus, states, p = _driving_service(tmp_path, watchdog_s=60.0, guard_s=0.5)
    try:
        t0 = time.monotonic()
        os.kill(p.pid, signal.SIGSTOP)
        assert wait_until(lambda: sim.state.v_left == 0, 3.0, period=0.002)
        assert time.monotonic() - t0 < 1.0
        time.sleep(2.0)
        os.kill(p.pid, signal.SIGCONT)
        n = len(states)
        assert wait_until(lambda: len(states) > n + 5, 5.0)  # the driver carries on
        for _ in range(10):
            bus.publish("drive", lambda h: M.DriveCommand(h, 0.1, 0.0))
            time.sleep(0.05)
        assert wait_until(lambda: sim.state.v_left == 100, 2.0)
    finally:
        os.kill(p.pid, signal.SIGCONT)
        p.send_signal(signal.SIGTERM)
        rc = p.wait(timeout=10)
        bus.close()
    try:
        assert rc == 0, p.stderr.read()[-2000:]
        assert wait_until(lambda: not guards_of(sim.port), 2.0)
        assert sim.state.mode == 1 and sim.state.v_left == 0
    finally:
        sim.stop()


def test_a_clean_stop_takes_the_guard_along_without_a_stop_of_its_own(tmp_path):
    sim, bus, states, p = _driving_service(tmp_path)
    try:
        assert len(guards_of(sim.port)) == 1
        p.send_signal(signal.SIGTERM)
        rc = p.wait(timeout=10)
        assert rc == 0, p.stderr.read()[-2000:]
        assert not guards_of(sim.port)  # the driver waited for it
        time.sleep(0.2)
        assert sim.counters["rejected_passive"] == 0  # no late drive command in Passive
        assert sim.state.mode == 1 and sim.state.v_left == 0
    finally:
        bus.close()
        sim.stop()


def test_the_estop_reaches_the_driver_and_holds_against_a_runaway_agent(tmp_path):
    """The operator's e-stop on the game's `**/estop` (the key `swerve stop` puts), with nobody
    stopping the robot at its port: the driver itself stops the wheels and refuses the drive
    commands an agent keeps sending. Judged from the simulator's own record (its 15 ms ticks),
    not from what the bus says."""
    from swerve.services.bus import TOPICS
    from swerve.sim.oi.pty import read_record

    rec = tmp_path / "sim.csv"
    port = free_port()
    sim = RobotSim("create2", record=str(rec)).start()
    bus = Bus("test", "t/robot/robot0", {"mode": "peer", "listen": [f"tcp/127.0.0.1:{port}"]})
    states = []
    bus.subscribe("robot", states.append)
    p = service(tmp_path, sim.port, f"tcp/127.0.0.1:{port}", guard_s=0, watchdog_s=5.0)
    runaway = threading.Event()

    def agent() -> None:  # drives on regardless, 20 Hz
        while not runaway.is_set():
            bus.publish("drive", lambda h: M.DriveCommand(h, 0.3, 0.0))
            time.sleep(0.05)
    t = threading.Thread(target=agent, daemon=True)
    try:
        assert wait_until(lambda: states and states[-1].mode == "safe", 60)
        t.start()
        assert wait_until(lambda: sim.state.v_left == 300, 5)
        time.sleep(0.5)
        _, cc, prio, express = TOPICS["estop"]
        t_estop = time.time()
        bus.session.put("swerve/t/**/estop", M.encode(M.GameEvent(M.stamp("estop", 1), "end",
                                                         {"by": "estop", "reason": "test"})),
              congestion_control=cc, priority=prio, express=express)
        time.sleep(1.5)  # the agent keeps driving all along
    finally:
        runaway.set()
        p.send_signal(signal.SIGTERM)
        rc = p.wait(timeout=10)
        bus.close()
        sim.stop()
    assert rc == 0, p.stderr.read()[-2000:]
    rows = read_record(str(rec))
    before = [r for r in rows if t_estop - 0.3 <= r[0] < t_estop]
    assert before and all(r[2] == r[3] == 300 for r in before)  # driving at the e-stop
    moving = [r for r in rows if r[0] >= t_estop and (r[2] or r[3])]
    t_stop = (moving[-1][0] - t_estop) if moving else 0.0
    first_zero = next(r[0] for r in rows if r[0] >= t_estop and not (r[2] or r[3]))
    print(f"e-stop -> the simulator's first tick with the wheels at 0: "
          f"{(first_zero - t_estop) * 1000:.0f} ms (last moving tick after it: "
          f"{t_stop * 1000:.0f} ms)")
    assert t_stop < 0.1, t_stop  # stopped within 100 ms, and never again moving after it
    still = [r for r in rows if t_estop + 0.1 <= r[0] <= t_estop + 1.4]
    assert len(still) > 50 and all(r[1] == 2 for r in still)  # ~15 ms ticks, still in Safe
    assert math.hypot(still[-1][4] - still[0][4], still[-1][5] - still[0][5]) < 0.5  # mm
    st = json.loads((tmp_path / "irobot-robot0.json").read_text())
    assert st["estop"]["reason"] == "test" and st["rejected"]["after_estop"] >= 15
    assert abs(st["estop"]["at_wall"] - t_estop) < 0.1
