"""Hardware in the loop (issue 16 item 3): deploy/left-turn-hil.toml run with `swerve robot-sim`
and `swerve cricket-sim` started on their own, as if they were a real robot and its Cricket
listener -- their --print-port device paths written into a copy of the graph -- beside a
simulated evader; and the launch's bad input: a port that does not exist, a device that answers
nothing, a robot of another model -- one line naming the device, exit 2, nothing written,
never a hang."""

import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from swerve.sim.oi.pty import RobotSim, read_record
from swerve.sim.cricket_listener import CricketListenerSim

from helpers import wait_until

pytestmark = pytest.mark.e2e

CLI = [sys.executable, "-m", "swerve.services.cli"]
HIL = (Path(__file__).resolve().parents[1] / "deploy" / "left-turn-hil.toml").read_text()
PURSUER0 = (5.35, 1.576)  # Sec. 7.4's pursuer start: where the standalone listener sits


def hil_graph(tmp_path, robot_port: str, listener_port: str, model: str = "create") -> Path:
    head, tail = HIL.split('name = "irobot-pursuer"')  # the real robot's nodes follow
    assert 'model = "create" ' in tail  # the shipped graph's real pursuer: the seed's Create
    tail = tail.replace('"/dev/ttyUSB0"', json.dumps(robot_port), 1).replace(
        '"/dev/ttyUSB1"', json.dumps(listener_port), 1).replace(
        'model = "create" ', f'model = "{model}" ', 1)
    text = head + 'name = "irobot-pursuer"' + tail
    assert robot_port in text and listener_port in text  # `swerve run` picks a free bus port
    path = tmp_path / "hil.toml"
    path.write_text(text)
    return path


def device(args: list[str]) -> tuple[subprocess.Popen, str]:
    """A `swerve robot-sim` / `cricket-sim` process and the device path it prints first."""
    p = subprocess.Popen([*CLI, *args, "--print-port"], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    port = p.stdout.readline().strip()
    assert port.startswith("/"), p.stderr.read() if p.poll() is not None else port
    return p, port


def stop(p: subprocess.Popen) -> None:
    if p.poll() is None:
        p.terminate()
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def test_hil_graph_with_a_standalone_robot_and_listener_and_the_estop(tmp_path):
    """The pursuer is `robot-sim` (a Create, the seed's model the graph names) and a
    `cricket-sim` at its start; its drivers open their device paths, its EKF reads the
    listener through the cricket service; the evader is simulated. Two seconds into the game
    the e-stop: the standalone robot's own record shows it drove and then stood still."""
    import zenoh

    from swerve.services.bus import session_config
    from swerve.services.estop import send

    rec = tmp_path / "robot.csv"
    robot, rport = device(["robot-sim", "--model", "create", "--record", str(rec)])
    listener, lport = device(["cricket-sim", "--pose", *map(str, PURSUER0), "--seed", "3"])
    out = tmp_path / "run"
    run = None
    seen: list = []
    s = sub = None
    try:
        graph = hil_graph(tmp_path, rport, lport)  # the seed's Create, as the graph says
        run = subprocess.Popen([*CLI, "run", "--graph", str(graph), "--speedup", "8",
                                "--seed", "2", "--headless", "--no-figures", "--out", str(out)],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        assert wait_until((out / "pids.json").exists, 120, 0.1), "the game never started"
        bus = json.loads((out / "bus.json").read_text())
        s = zenoh.open(session_config(**bus["bus"]))
        sub = s.declare_subscriber(f"swerve/{bus['game']}/**/estop",
                                   lambda _: seen.append(time.time()))
        time.sleep(2.0)
        res = send(bus["bus"], bus["game"], "test")
        assert res["ended"], res
        stdout, stderr = run.communicate(timeout=60)
    finally:
        if sub is not None:
            sub.undeclare()
        if s is not None:
            s.close()
        if run is not None and run.poll() is None:
            run.kill()
            run.wait()
        stop(listener)
        stop(robot)
    assert run.returncode == 130, stderr[-2000:]
    rep = json.loads((out / "report.json").read_text())
    assert rep["outcome"] == "estop" and rep["reason"] == "estop: test"
    assert rep["truth_source"] == {"evader": "sim", "pursuer": "ekf"}
    assert rep["ekf_error_m"]["pursuer"]["n"] == 0  # no truth to measure a real robot against
    li = rep["listeners"]["pursuer"]
    assert li["lines"] > 20 and li["bad_lines"] == 0 and li["ranges_sent"] > 10, li
    assert json.loads((out / "lt-pursuer.json").read_text())["ranges_used"] > 10
    drv = rep["drivers"]["pursuer"]
    assert drv["frames"] > 50 and drv["bad_checksum"] == 0 and drv["sim_frames_sent"] is None
    assert json.loads((out / "irobot-pursuer.json").read_text())["estop"]["at_wall"]
    assert not (out / "world-pursuer.json").exists()  # no simulator of the pursuer here
    # the robot's side: it drove in the game, stood still after the e-stop
    rows = read_record(str(rec))
    t0 = seen[0]
    before = [r for r in rows if t0 - 1.0 <= r[0] < t0]
    assert before and math.hypot(before[-1][4] - before[0][4], before[-1][5] - before[0][5]) > 50
    moving_after = [r for r in rows if r[0] >= t0 and (r[2] or r[3])]
    assert not moving_after or moving_after[-1][0] - t0 < 0.1, moving_after[-1][0] - t0
    still = [r for r in rows if r[0] >= t0 + 0.1]
    assert len(still) > 10  # it kept recording, standing still
    assert math.hypot(still[-1][4] - still[0][4], still[-1][5] - still[0][5]) < 2.0


def _run_refused(tmp_path, graph: Path, timeout: float = 30) -> str:
    t = time.monotonic()
    p = subprocess.run([*CLI, "run", "--graph", str(graph), "--headless", "--no-figures", "--out",
                        str(tmp_path / "out")], capture_output=True, text=True, timeout=timeout)
    assert time.monotonic() - t < timeout
    lines = p.stderr.strip().splitlines()
    assert p.returncode == 2 and len(lines) == 1, p.stderr[-2000:]
    assert not (tmp_path / "out").exists()  # nothing written, nothing started
    return lines[0]


@pytest.fixture
def listener():
    with CricketListenerSim(pose=PURSUER0) as sim:
        yield sim


def test_a_missing_robot_port_is_refused(tmp_path, listener):
    line = _run_refused(tmp_path, hil_graph(tmp_path, str(tmp_path / "ttyNOPE"), listener.port))
    assert "irobot-pursuer" in line and "ttyNOPE" in line, line


def test_a_robot_that_answers_nothing_is_refused(tmp_path, listener):
    master, slave = os.openpty()  # a serial line with nothing on its other end
    path = os.ttyname(slave)
    try:
        line = _run_refused(tmp_path, hil_graph(tmp_path, path, listener.port))
    finally:
        os.close(master)
        os.close(slave)
    assert "irobot-pursuer" in line and path in line and "answers nothing" in line, line


def test_a_robot_of_another_model_is_refused(tmp_path, listener):
    with RobotSim("roomba500") as sim:
        line = _run_refused(tmp_path, hil_graph(tmp_path, sim.port, listener.port, "create2"))
    assert "irobot-pursuer" in line and "answers as a roomba500, not the create2" in line
    assert "nodes.irobot-pursuer.model" in line, line


def test_a_listener_that_prints_nothing_is_refused(tmp_path):
    master, slave = os.openpty()
    try:
        with RobotSim("create") as sim:  # the graph's model: the listener is what fails
            line = _run_refused(tmp_path, hil_graph(tmp_path, sim.port, os.ttyname(slave)))
            assert sim.state.mode == 1 and sim.state.v_left == 0  # checked, left in Passive
    finally:
        os.close(master)
        os.close(slave)
    assert "cricket-pursuer" in line and "answers nothing" in line, line


def test_check_hw_refuses_a_robot_of_another_model():
    with RobotSim("create") as sim:
        p = subprocess.run([*CLI, "check-hw", "--robot", sim.port, "--model", "create2"],
                           capture_output=True, text=True, timeout=30)
    lines = p.stderr.strip().splitlines()
    assert p.returncode == 2 and len(lines) == 1, p.stderr
    assert sim.port in lines[0] and "answers as a create, not the create2 of --model" in lines[0]
