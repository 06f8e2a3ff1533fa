"""The two Ch. 7 agents as services: `lt-evader` (EKF + path generator + sliding-mode tracker,
Sec. 7.3.2-7.3.4) and `lt-pursuer` (EKF + the left-turn script of Sec. 7.4.2). Each drives its
own robot through that robot's OI driver service (`robot/<name>/drive`), estimates its own pose
from its Cricket ranges (`robot/<name>/ranges`) with the EKF of Eq. 7.26-7.39, and broadcasts a
`fault` with its estimated pose while it is off its steady course (Sec. 7.3.2). The evader takes
the broadcasting agent as the pursuer and plans against it (dead-reckoning its pose from the
latest broadcast); the scripted pursuer only counts the evader's broadcasts.

Time is scenario time (runtime.ScenarioClock): robots drive `speedup` times faster and every
period is `speedup` times shorter, so paths are the same as in real time.
"""

from __future__ import annotations

import logging
import threading
from dataclasses import dataclass, field

import numpy as np

from ...common import messages as M
from ...common.leftturn.distance_map import DistanceMap
from ...common.leftturn.ekf import RobotEKF
from ...common.leftturn.agents import Evasion, LeftTurn
from ...common.pursuit.game import Game, Pose, pursuer_step
from ...common.leftturn.values import scenario_value
from ...common.leftturn.planner import PlannerConfig, plan_path
from ...common.leftturn.road import is_fault, odometry_to_road, off_course, turn_rate_ccw
from ..bus import Bus
from ..runtime import Pacer, ScenarioClock, summary, write_stats

log = logging.getLogger("swerve.leftturn")


def load_map(path: str) -> DistanceMap:
    d = np.load(path)
    return DistanceMap(d["gx"], d["gy"], d["table"])


@dataclass
class Agent:
    """What both agents do each tick: EKF predict with the last command, update with every
    range message since, drive the robot, publish the estimate."""

    name: str
    bus: Bus
    clock: ScenarioClock
    ekf: RobotEKF
    v: float  # scenario speed (m/s)
    r: float  # turn radius (m)
    meas_period: float
    n_beacons: int
    start: np.ndarray  # the known start pose (Sec. 7.4.2)
    pending: list = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)
    begun: bool = False
    t_last: float = 0.0
    t_ranges: float = 0.0
    stale: int = 0
    ranges_used: int = 0
    rejected_ranges: int = 0
    odometry: M.RobotState | None = None  # the driver's latest, for a restart mid-game

    def on_ranges(self, m: M.BeaconRanges) -> None:
        with self.lock:
            self.pending.append(m)

    def ticks(self, pacer: Pacer, stop: threading.Event):
        """Scenario time at each paced tick of the game: none before its start or after its
        end (or SIGTERM)."""
        while pacer.wait(stop) and not self.clock.ended.is_set():
            if self.clock.started:
                yield self.clock.now()

    t_first: float | None = None  # scenario time of this agent's first game tick

    def _begin(self, t: float) -> None:
        """The first tick of the game. On time: from the known start pose. Late (this agent
        was restarted): from the driver's odometry mapped from the start pose if the driver
        has been up since the start, else from the start pose with a covariance the ranges
        can pull in from anywhere in the room."""
        start = self.start
        self.begun = True
        self.t_first = t
        self.t_last = self.t_ranges = t
        if not self.clock.late:
            self.ekf.init(start, std=(0.02, 0.02, 0.03))
        elif self.odometry is not None:
            o = self.odometry
            self.ekf.init(odometry_to_road(start, o.x, o.y, o.theta), std=(0.1, 0.1, 0.2))
            log.warning("joined at t = %.1f s: EKF from the driver's odometry", t)
        else:
            self.ekf.init(start, std=(1.5, 1.5, np.pi))
            log.warning("joined at t = %.1f s without odometry: EKF from scratch", t)

    def estimate(self, t: float, d_prev: float) -> np.ndarray:
        if not self.begun:
            self._begin(t)
        self.ekf.dT = max(t - self.t_last, 0.0)
        self.t_last = t
        self.ekf.predict(d_prev)
        with self.lock:
            batch, self.pending = self.pending, []
        for m in batch:
            psi = np.full(self.n_beacons, np.nan)
            idx = [i for i in range(self.n_beacons) if m.heard >> i & 1]
            if len(idx) != len(m.ranges) or m.heard >> self.n_beacons:
                self.rejected_ranges += 1
                log.warning("ranges from beacons the map does not know (mask %#x): rejected",
                            m.heard)
                continue
            psi[idx] = m.ranges
            self.ranges_used += self.ekf.update(psi)
            self.t_ranges = max(self.t_ranges, m.t)
        if t - self.t_ranges > 2.5 * self.meas_period:
            self.stale += 1  # no ranges lately: the estimate is dead reckoning
        return self.ekf.x

    def drive(self, d: float, speed: float | None = None) -> None:
        v = self.v * self.clock.speedup if speed is None else speed
        self.bus.publish(f"robot/{self.name}/drive", lambda h: M.DriveCommand(
            h, float(v), float(turn_rate_ccw(v, d, self.r))))

    def publish_pose(self, t: float, x: np.ndarray) -> None:
        self.bus.publish("pose", lambda h: M.WorldPose(h, self.name, t, *map(float, x), "ekf"))

    def broadcast(self, t: float, x: np.ndarray, u: float) -> None:
        self.bus.publish("fault", lambda h: M.FaultBroadcast(h, self.name, t, *map(float, x),
                                                             float(u)))


def _setup(cfg: dict, name: str, v: float, r: float) -> tuple[Agent, Pacer]:
    p = cfg["params"]
    clock = ScenarioClock(float(p["speedup"]))
    hmap = load_map(p["cricket_map"])
    ekf = RobotEKF(v, r, float(p["dT"]), hmap)
    start = np.asarray(p["start"][name], dtype=float)
    bus = Bus(f"lt-{name}", cfg["game"], cfg["bus"], announce=False)  # alive once ready
    agent = Agent(name, bus, clock, ekf, v, r, float(p["meas_period"]), hmap.table.shape[0],
                  start)
    bus.subscribe("event", clock.on_event)
    bus.subscribe(f"robot/{name}/ranges", agent.on_ranges)
    bus.subscribe(f"robot/{name}/robot", lambda m: setattr(agent, "odometry", m))
    return agent, Pacer(float(p["dT"]) / clock.speedup)


def _finish(cfg: dict, agent: Agent, pacer: Pacer, extra: dict) -> None:
    agent.drive(0.0, speed=0.0)
    stats = {"tick_misses": pacer.misses, "tick_jitter_ms": summary(pacer.jitter_ms),
             "stale_ranges": agent.stale, "ranges_used": agent.ranges_used,
             "rejected_ranges": agent.rejected_ranges, "joined_late": agent.clock.late,
             "t_first_tick": agent.t_first,
             "ekf_rejected": agent.ekf.rejected, "messages": agent.bus.stats_dict(),
             "latency_ms": agent.bus.latency_summary(), **extra}
    write_stats(cfg["out"], f"lt-{agent.name}", stats)
    agent.bus.publish_stats(f"lt-{agent.name}", stats)
    agent.bus.close()


def run_evader(cfg: dict, stop: threading.Event) -> int:
    p = cfg["params"]
    game = Game(p["vp"], p["ve"], p["rp"], p["l"])
    vf = scenario_value(game.vp, game.ve, game.r, game.l)
    agent, pacer = _setup(cfg, "evader", game.ve, float(p["re"]))
    start = agent.start
    far = Pose(start[0] + 4.0, start[1] + 1.0, -np.pi / 2)
    plan_path(start, far, -1.0, vf, game, agent.r)  # warm-up before the game starts
    evasion = Evasion(game, vf, agent.r, float(p["plan_every_s"]),
                      PlannerConfig(clearance=float(p["clearance"]), row2=str(p["row2"])))
    latest: dict = {}
    faults_heard = {"n": 0}

    def on_fault(m: M.FaultBroadcast) -> None:
        if m.robot != "evader":
            latest["m"] = m
            faults_heard["n"] += 1
    agent.bus.subscribe("fault", on_fault)
    # alive only now, subscribed and warmed up: a game started earlier would find this agent
    # still planning its warm-up, or before its `event` subscription (it then joined at the
    # referee's repeated start, one wall second = `speedup` scenario seconds late, and its
    # robot stood still meanwhile: the pursuer of a live seed-4 run turned 11 s late)
    agent.bus.announce()
    d = 0.0
    broadcasts = 0
    try:
        for t in agent.ticks(pacer, stop):
            x = agent.estimate(t, d)
            m = latest.get("m")
            pursuer = None
            if m is not None:  # dead-reckon the broadcast pose to now under its u
                pursuer = pursuer_step(game, Pose(m.x1, m.x2, m.x3), m.u, max(t - m.t, 0.0))
            d = evasion.step(t, x, pursuer, m.u if m is not None else 0.0)
            agent.drive(d)
            agent.publish_pose(t, x)
            if off_course(x, start, max_heading=0.3, max_offset=0.25):  # swerving is its job
                agent.broadcast(t, x, d)
                broadcasts += 1
    finally:
        _finish(cfg, agent, pacer, {
            "plan_ms": summary(evasion.plan_ms), "plans_against_pursuer": evasion.planned_against,
            "t_star": evasion.t_star, "faults_heard": faults_heard["n"],
            "broadcasts": broadcasts})
    return 0


def run_pursuer(cfg: dict, stop: threading.Event) -> int:
    p = cfg["params"]
    agent, pacer = _setup(cfg, "pursuer", float(p["vp"]), float(p["rp"]))
    start = agent.start
    script = LeftTurn(float(p["turn_x1"]))
    heard = {"n": 0}
    agent.bus.subscribe("fault", lambda m: heard.__setitem__("n", heard["n"] + 1)
                        if m.robot != "pursuer" else None)
    agent.bus.announce()  # alive once subscribed (run_evader)
    u = 0.0
    broadcasts = 0
    t_turn = None
    try:
        for t in agent.ticks(pacer, stop):
            y = agent.estimate(t, u)
            u = script.u(y, u != 0.0)
            if u != 0.0 and t_turn is None:
                t_turn = t
            agent.drive(u)
            agent.publish_pose(t, y)
            if is_fault(y, start, u):
                agent.broadcast(t, y, u)
                broadcasts += 1
    finally:
        _finish(cfg, agent, pacer, {"broadcasts": broadcasts, "t_turn": t_turn,
                                    "faults_heard": heard["n"]})
    return 0
