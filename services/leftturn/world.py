"""`swerve service world`: one simulated robot in the room -- the OI simulator on its own
pseudo-terminal and the Cricket listener mounted on it (Sec. 7.3.1) on another, so the robot's
two drivers (`irobot`, `cricket`) open them exactly as they would the hardware's serial ports.

The listener's simulator (sim/cricket_listener) prints the OU 3 lines of sim/cricket's beacon
physics at the robot's true pose at each reception; its beacon rates are `speedup` times the
real ones, so in scenario time the listener hears as often as a real one.

Keys (under swerve/<game>/): `world` (WorldPose, source "sim": the true road-frame pose, for the
referee and the pictures). The robot is the graph's `model` (its irobot node's, the one place:
services/leftturn/scenario passes it on), with that model's baud, wheelbase and packets
(hw/oi_packets.PROFILES). The robot's true motion is the simulator's wheel kinematics from the
commands the driver sends; `record` (params) is the simulator's own record of it
(sim/oi/pty.RECORD_HEADER), written by the simulator as it ticks; its stats' `host_side` what the
driver did on the line (the rate it set, its commands by opcode, the packets it streamed).
"""

from __future__ import annotations

import logging
import threading

import numpy as np

from ...common import messages as M
from ...common.leftturn.road import odometry_to_road
from ..bus import Bus
from ..runtime import Pacer, ScenarioClock, summary, write_stats
from ...sim.cricket import CricketSystem
from ...sim.cricket_listener import CricketListenerSim
from ...sim.oi.pty import RobotSim

log = logging.getLogger("swerve.world")


def run(cfg: dict, stop: threading.Event) -> int:
    p = cfg["params"]
    name = str(p["robot"])
    start = np.asarray(p["start"], dtype=float)
    speedup = float(p["speedup"])
    seed = int(p["seed"])
    sim = RobotSim(p["model"], link=p["link"], record=p.get("record")).start()

    def true_pose() -> np.ndarray:  # the listener's place at each reception
        x_mm, y_mm, th = sim.pose()
        return odometry_to_road(start, x_mm / 1000.0, y_mm / 1000.0, th)

    # the beacons' own rates (3-5 Hz), drawn from the seed as the simulator would, then sped up
    rates = np.random.default_rng(seed + 1).uniform(3.0, 5.0, len(CricketSystem().beacons))
    listener = CricketListenerSim(CricketSystem(rng=np.random.default_rng(seed)),
                                  pose=lambda: true_pose()[:2], rates_hz=list(rates * speedup),
                                  seed=seed, link=p["cricket_link"]).start()
    clock = ScenarioClock(speedup)
    bus = Bus(f"world-{name}", cfg["game"], cfg["bus"])
    bus.subscribe("event", clock.on_event)
    pacer = Pacer(float(p["truth_period"]))
    try:
        while pacer.wait(stop):  # until SIGTERM: the drivers stop before their robots
            pose = true_pose()
            t = clock.now()
            bus.publish("world", lambda h: M.WorldPose(h, name, t, *map(float, pose), "sim"))
    finally:
        listener.stop()
        sim.stop()
        stats = {
            # what the driver left the robot in: OI mode (1 = Passive) and wheel speeds
            "final_mode": sim.state.mode, "final_wheels_mm_s": [sim.state.v_left,
                                                                sim.state.v_right],
            "sim": dict(sim.counters), "listener": dict(listener.counters),
            # the model's bytes as the robot saw them: line rate, opcodes, streamed packets
            "host_side": sim.host_side(),
            "tick_misses": pacer.misses, "tick_jitter_ms": summary(pacer.jitter_ms),
            "messages": bus.stats_dict()}
        write_stats(cfg["out"], f"world-{name}", stats)
        bus.publish_stats(f"world-{name}", stats)
        bus.close()
    return 0
