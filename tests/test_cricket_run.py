"""Real processes: `swerve cricket-sim` as a device, the `cricket` bus service reading it through
the listener driver, and `swerve check-hw` against simulated devices (issue 16 items 1, 2, 4)."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from swerve.common import messages as M
from swerve.hw.cricket_serial import CricketListener
from swerve.services.bus import Bus
from swerve.services.supervisor import free_port
from swerve.sim.cricket import default_beacons
from swerve.sim.cricket_listener import CricketListenerSim, default_ids
from swerve.sim.oi.pty import RobotSim

from helpers import wait_until

pytestmark = pytest.mark.e2e
CLI = [sys.executable, "-m", "swerve.services.cli"]


def test_cricket_sim_prints_its_port_first_and_the_driver_reads_it():
    p = subprocess.Popen([*CLI, "cricket-sim", "--print-port", "--pose", "1.5", "1.0"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        port = p.stdout.readline().strip()
        assert os.path.exists(port), port
        with CricketListener(port) as L:
            assert wait_until(lambda: len(L.ranges()) >= 3, 10)
            r = L.ranges()
        ids = default_ids(len(default_beacons()))
        truth = np.sqrt(((default_beacons() - [1.5, 1.0]) ** 2).sum(axis=1) + 2.4 ** 2)
        for b, d in r.items():
            assert abs(d - truth[ids.index(b)]) < 0.12  # 5 sigma of 2 cm noise + the cm
        assert all(truth[ids.index(b)] <= 3.6 for b in r)  # only beacons in range are heard
    finally:
        p.send_signal(signal.SIGTERM)
        rc = p.wait(timeout=10)
    assert rc == 0, p.stderr.read()
    assert not os.path.exists(port)  # the device is gone with it


def _service(tmp_path, port: str, endpoint: str, **params):
    cfg = {"game": "t", "out": str(tmp_path), "bus": {"mode": "peer", "connect": [endpoint]},
           "params": {"port": port, "robot": "evader", "beacons": default_ids(5),
                      "stale_s": 0.5, "range_period": 0.1, **params}}
    path = tmp_path / "cricket.config.json"
    path.write_text(json.dumps(cfg))
    return subprocess.Popen([*CLI, "service", "cricket", "--config", str(path)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_the_cricket_service_publishes_the_ranges_the_ekf_reads(tmp_path):
    port = free_port()
    sim = CricketListenerSim(pose=(1.5, 1.0)).start()
    bus = Bus("test", "t", {"mode": "peer", "listen": [f"tcp/127.0.0.1:{port}"]})
    got, faults = [], []
    bus.subscribe("robot/evader/ranges", got.append)
    bus.subscribe("robot/evader/event", lambda e: faults.append(e.detail))
    p = _service(tmp_path, sim.port, f"tcp/127.0.0.1:{port}", reconnect_s=0.5)
    try:
        assert wait_until(lambda: "cricket-evader" in bus.alive(0.3), 60)
        time.sleep(0.5)
        assert not got  # nothing before the game's start (scenario time)
        for _ in range(25):
            bus.publish("event", lambda h: M.GameEvent(h, "start", {"t_game": 0.0}))
            if wait_until(lambda: got, 0.2):
                break
        truth = sim.system.true_ranges(np.asarray([1.5, 1.0]))
        heard = np.flatnonzero(truth <= sim.system.sense_range)
        all_heard = sum(1 << int(i) for i in heard)

        def union(msgs) -> int:
            out = 0
            for m in msgs:
                out |= m.heard
            return out
        # each message carries the receptions since the previous one (beacons at 3-5 Hz,
        # messages at 10 Hz): over a second every beacon in range, each distance once
        n0 = len(got)
        assert wait_until(lambda: union(got[n0:]) == all_heard, 5)
        for m in got[n0:]:
            assert m.robot == "evader" and m.t > 0 and 1 <= len(m.ranges) <= len(heard)
            idx = [i for i in range(len(truth)) if m.heard >> i & 1]
            assert np.allclose(m.ranges, truth[idx], atol=0.12)
        sim.silence(int(heard[0]))  # a silent beacon leaves the messages at once
        time.sleep(0.3)
        n1 = len(got)
        time.sleep(1.5)  # the beacons in range here send ~5-8 receptions/s
        assert len(got) > n1 + 3 and not union(got[n1:]) >> int(heard[0]) & 1
        assert union(got[n1:]) == all_heard & ~(1 << int(heard[0]))
        # no reception sent twice: never more distances than lines printed so far
        assert sum(len(m.ranges) for m in got) <= sim.counters["lines"]
        sim.stop()  # unplugged for longer than the reconnect window
        rc = p.wait(timeout=15)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
        bus.close()
        sim.stop()
    assert rc == 3, p.stderr.read()[-2000:]
    assert any(f.get("fault") == "link_lost" for f in faults)
    stats = json.loads((tmp_path / "cricket-evader.json").read_text())
    assert stats["ranges_sent"] >= 5 and stats["bad_lines"] == 0 and stats["link_error"]


@pytest.mark.batch  # no device, no game: a refusal (make test's first phase)
def test_the_cricket_service_refuses_a_missing_port_before_the_bus(tmp_path):
    p = _service(tmp_path, str(tmp_path / "ttyNOPE"), "tcp/127.0.0.1:9")
    out, err = p.communicate(timeout=30)
    assert p.returncode == 2 and "ttyNOPE" in err and len(err.strip().splitlines()) == 1


def _check(*args, timeout=30):
    t = time.monotonic()
    p = subprocess.run([*CLI, "check-hw", *args], capture_output=True, text=True,
                       timeout=timeout)
    return p, time.monotonic() - t


def test_check_hw_reports_both_devices():
    robot = RobotSim("create2").start()
    listener = CricketListenerSim().start()
    try:
        p, _ = _check("--robot", robot.port, "--model", "create2", "--listener", listener.port)
    finally:
        robot.stop()
        listener.stop()
    assert p.returncode == 0, p.stderr
    out = p.stdout
    assert "mode safe" in out and "battery" in out and "V" in out
    for b in default_ids(5):  # all five beacons of the default map, with a distance
        assert f"beacon {b} " in out
    assert out.count(" m (") == 5 and out.strip().endswith("check-hw: ok")


@pytest.mark.batch  # no device, no game: a refusal (make test's first phase)
def test_check_hw_names_the_missing_device_and_never_hangs(tmp_path):
    robot = RobotSim("create2").start()
    mute = RobotSim("create2")  # a pty nobody serves: a device that answers nothing
    try:
        cases = [
            (["--robot", str(tmp_path / "ttyR"), "--model", "create2"], "ttyR"),
            (["--robot", robot.port, "--model", "create2", "--listener",
              str(tmp_path / "ttyL")], "ttyL"),
            (["--robot", mute.port, "--model", "create2"], mute.port),
            (["--robot", robot.port, "--model", "create2", "--listener", mute.port],
             mute.port),
        ]
        for args, name in cases:
            p, took = _check(*args)
            err = p.stderr.strip().splitlines()
            assert p.returncode == 2 and len(err) == 1 and name in err[0], (args, p.stderr)
            assert took < 15
    finally:
        robot.stop()
        mute.stop()
