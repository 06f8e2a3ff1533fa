"""`swerve service irobot --port PATH --model MODEL`: the OI driver on the bus (wiring only: the
OI, its decoding and the safety logic live in hw/).

Keys live under swerve/<game>/robot/<name>/: `drive` (DriveCommand in) is turned into wheel
speeds; `estop` (the operator's e-stop, `swerve stop`: services/estop) stops the wheels at once
and every later drive command is refused (counted) -- an agent still driving cannot start the
robot again; `robot` (RobotState out, 20 Hz, paced) carries odometry, bumps, cliffs, wheel drops,
battery and the OI mode; a safety stop, a wheel drop or a lost link is published as a fault
`event`.

Stop guarantees: the first thing the process does with the robot, before it joins the bus, is
stop it and put it in Safe mode (`Robot.start`): a driver restarted after a crash or a freeze
takes over a robot its predecessor left driving. The driver's watchdog stops the wheels when
drive commands stop; its guard process (hw/oi_guard, params.guard_s, default 1 s, 0 = none)
stops them when this process dies or freezes. A driver that loses its router (its launcher
froze or died: services/failsafe.RouterWatch) stops the wheels and, like after the e-stop,
refuses every later drive command (`rejected.after_router_loss`). When the line is lost for good (the reconnect window exhausted) the
service exits with EXIT_LINK_LOST, so its supervisor restarts it; a restart stops the robot as
soon as the port is back. On a clean exit the robot is left stopped and in Passive.
"""

from __future__ import annotations

import logging
import threading
import time

from ..common import messages as M
from ..hw.oi_data import SafetyMonitor
from ..hw.oi_robot import Robot
from ..hw.oi_serial import LinkError

log = logging.getLogger("swerve.irobot")

EXIT_LINK_LOST = 3  # non-zero: the supervisor restarts the driver


def run(cfg: dict, stop: threading.Event) -> int:
    p = cfg["params"]
    name = str(p["robot"])  # every parameter checked and defaulted by service_config
    watchdog = {} if p["watchdog_s"] is None else {"watchdog_s": float(p["watchdog_s"])}
    robot = Robot(p["port"], p["model"], reconnect_s=float(p["reconnect_s"]),
                  guard_s=float(p["guard_s"]) or None, **watchdog)
    robot.start()  # first: stop + Safe, before the (slow) bus comes up
    from .bus import Bus  # after the stop: Zenoh's import and session take 0.3 s and more
    from .runtime import Pacer, summary, write_stats
    robot.set_mode(str(p["mode"]))
    robot.stream()
    bus = Bus("irobot", f"{cfg['game']}/robot/{name}", cfg["bus"])
    rejected = {"drive": 0, "after_estop": 0, "after_router_loss": 0}
    faults: list[str] = []
    estop = {"at_wall": None, "reason": None}
    router_halt = {"at_wall": None}  # lost its router (a frozen or dead launcher)
    gate = threading.Lock()  # a drive command and the e-stop never interleave
    code = 0

    def on_drive(m: M.DriveCommand) -> None:
        with gate:
            if estop["at_wall"] is not None:
                rejected["after_estop"] += 1
                return
            if router_halt["at_wall"] is not None:
                rejected["after_router_loss"] += 1
                return
            try:
                robot.drive_twist(m.speed * 1000.0, m.turn_rate)
            except (LinkError, ValueError) as exc:
                rejected["drive"] += 1
                if rejected["drive"] <= 10 or rejected["drive"] % 100 == 0:
                    log.warning("drive command rejected (%d so far): %s", rejected["drive"], exc)

    def on_estop(m: M.GameEvent) -> None:
        if m.kind != "end":
            return
        with gate:
            first = estop["at_wall"] is None
            if first:
                estop.update(at_wall=time.time(), reason=m.detail.get("reason"))
            try:
                robot.stop_motion()
            except LinkError as exc:  # the supervisor's stop at the port is the backstop
                log.error("e-stop: could not stop the robot: %s", exc)
        if first:
            log.warning("e-stop (%s): robot stopped, drive commands refused from now on",
                        m.detail.get("reason"))
    def on_router(lost: bool) -> None:
        # the game went on without this robot's bus (the launcher froze): the watchdog has
        # stopped the wheels; when the bus comes back the drive commands are of a game on stale
        # state, so a robot stopped by a fault does not start again by itself (issue 17)
        if not lost:
            return
        with gate:
            first = router_halt["at_wall"] is None
            if first:
                router_halt["at_wall"] = time.time()
            try:
                robot.stop_motion()
            except LinkError as exc:
                log.error("lost the router: could not stop the robot: %s", exc)
        if first:
            log.warning("lost the router: robot stopped, drive commands refused from now on")
    bus.subscribe("drive", on_drive)
    bus.subscribe("estop", on_estop)
    if bus.router is not None:
        bus.router.on_change(on_router)

    def fault(kind: str, detail: dict) -> None:
        faults.append(kind)
        log.warning("fault %s %s", kind, detail)
        bus.publish("event", lambda h: M.GameEvent(h, "fault", {"robot": name, "fault": kind,
                                                                  **detail}))
    pacer = Pacer(float(p["state_period"]))
    monitor = SafetyMonitor()
    try:
        while pacer.wait(stop):
            snap = robot.snapshot()
            od, s, st = snap.odometry, snap.sensors, snap.stream
            bus.publish("robot", lambda h: M.RobotState(
                h, od.x_mm / 1000, od.y_mm / 1000, od.theta, s.bumps, s.wheel_drops, s.cliffs,
                s.charge_mah or 0, s.voltage_mv or 0, s.mode, st.frames if st else 0,
                st.bytes_dropped if st else 0))
            for kind, detail in monitor.update(s):
                fault(kind, detail)
            if robot.link_error:
                fault("link_lost", {"error": robot.link_error})
                code = EXIT_LINK_LOST
                break
    except LinkError as exc:
        fault("link_lost", {"error": str(exc)})
        code = EXIT_LINK_LOST
    finally:
        robot.close()
        stats = {
            "model": robot.model.value, "baud": robot.link.baud,  # the profile it drove with
            "faults": faults, "rejected": rejected, "watchdog_stops": robot.watchdog_stops,
            "estop": estop, "router_halt": router_halt,
            "stream": vars(robot.stream_stats) if robot.stream_stats else None,
            "odometry": robot.odometry_stats, "reconnects": robot.link.reconnects,
            "link_error": robot.link_error, "messages": bus.stats_dict(),
            "latency_ms": bus.latency_summary(), "state_jitter_ms": summary(pacer.jitter_ms)}
        write_stats(cfg["out"], f"irobot-{name}", stats)
        bus.publish_stats(f"irobot-{name}", stats)
        bus.close()
    return code
