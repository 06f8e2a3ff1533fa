"""`swerve service irobot --port PATH --model MODEL`: the OI driver on the bus.

Keys live under swerve/<game>/robot/<name>/: `drive` (DriveCommand in) is turned into wheel
speeds; `robot` (RobotState out, 20 Hz, paced) carries odometry, bumps, cliffs, wheel drops,
battery and the OI mode; a safety stop, a wheel drop or a lost link is published as a fault
`event`. The driver's watchdog stops the wheels when commands stop; on exit the robot is left
stopped and in Passive."""

from __future__ import annotations

import logging
import threading

from ..common import messages as M
from ..hw.oi_robot import Robot
from ..hw.oi_serial import LinkError
from .bus import Bus
from .runtime import Pacer, summary, write_stats

log = logging.getLogger("swerve.irobot")


def run(cfg: dict, stop: threading.Event) -> int:
    p = cfg["params"]
    name = str(p.get("robot", "robot0"))
    robot = Robot(p["port"], p["model"], watchdog_s=float(p.get("watchdog_s", 0.5)))
    robot.start()
    robot.set_mode(str(p.get("mode", "safe")))
    robot.stream()
    bus = Bus("irobot", f"{cfg['game']}/robot/{name}", cfg["bus"])
    rejected = {"drive": 0}
    faults: list[str] = []

    def on_drive(m: M.DriveCommand) -> None:
        try:
            robot.drive_twist(m.speed * 1000.0, m.turn_rate)
        except (LinkError, ValueError) as exc:
            rejected["drive"] += 1
            log.warning("drive command rejected: %s", exc)
    bus.subscribe("drive", on_drive)

    def fault(kind: str, detail: dict) -> None:
        faults.append(kind)
        log.warning("fault %s %s", kind, detail)
        bus.publish("event", lambda h: M.GameEvent(h, "fault", {"robot": name, "fault": kind,
                                                                  **detail}))
    pacer = Pacer(float(p.get("state_period", 0.05)))
    last_mode = None
    last_safety = 0
    try:
        while pacer.wait(stop):
            v = robot.latest()
            od = robot.odometry()
            st = robot.stream_stats
            mode = {0: "off", 1: "passive", 2: "safe", 3: "full"}.get(v.get(35), "unknown")
            bumps = v.get(7, 0) & 3
            drops = (v.get(7, 0) >> 2) & 3
            cliffs = sum(v.get(k, 0) << (k - 9) for k in (9, 10, 11, 12))
            bus.publish("robot", lambda h: M.RobotState(
                h, od.x_mm / 1000, od.y_mm / 1000, od.theta, bumps, drops, cliffs,
                int(v.get(25, 0)), int(v.get(22, 0)), mode, st.frames if st else 0,
                st.bytes_dropped if st else 0))
            safety = (drops << 4) | cliffs
            if safety and not last_safety:
                fault("safety", {"wheel_drops": drops, "cliffs": cliffs})
            if last_mode in ("safe", "full") and mode == "passive":
                fault("stopped", {"mode": mode})
            last_mode, last_safety = mode, safety
            if robot.link_error:
                fault("link_lost", {"error": robot.link_error})
                break
    except LinkError as exc:
        fault("link_lost", {"error": str(exc)})
    finally:
        robot.close()
        stats = {
            "faults": faults, "rejected": rejected, "watchdog_stops": robot.watchdog_stops,
            "stream": vars(robot.stream_stats) if robot.stream_stats else None,
            "reconnects": robot.link.reconnects, "messages": bus.stats_dict(),
            "latency_ms": bus.latency_summary(),
            "state_jitter_ms": summary(pacer.jitter_ms)}
        write_stats(cfg["out"], f"irobot-{name}", stats)
        bus.publish_stats(f"irobot-{name}", stats)
        bus.close()
    return 0
