"""The Ch. 7 left turn in real time on two simulated robots: `swerve run --scenario left-turn`
(every node on this machine) and `swerve launch GRAPH --machine NAME` for a graph with
`scenario = "left-turn"` (each robot's nodes on its own computer, as in Fig. 7.3).

Nodes (each its own supervised process, a client of its machine's Zenoh router):
  world-<robot>   sim/robot_world: the OI simulator on a pty + the Cricket listener (truth, ranges)
  irobot-<robot>  services/irobot: the real OI driver on that pty (drive in, robot state out)
  lt-evader       EKF + path generator + tracker (services/leftturn_agents)
  lt-pursuer      EKF + the left-turn script, fault broadcast while off course
The launcher of the starting machine is the referee: from the simulators' true poses it judges
the outcome (common/road), ends the game and writes the report (services/leftturn_report).
"""

from __future__ import annotations

import json
import math
import os
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..common import messages as M
from ..common.road import judge
from ..sim.cricket import CricketSystem
from .launcher import (EXIT_NOT_READY, EXIT_OK, EXIT_SERVICE_FAILED, LaunchError, Proc,
                       Supervisor, catch_stop_signals, free_port, print_peers, service_proc)
from .leftturn_report import ROBOTS, Referee, build_report, save

NODES = ("world-evader", "world-pursuer", "irobot-evader", "irobot-pursuer", "lt-evader",
         "lt-pursuer")
TURN_X1 = (4.5, 5.35)  # the pursuer's random turn point (as the Monte Carlo)
MAX_SPEEDUP = 12.0  # 0.038 m/s x 12 plus the turn stays under the OI's 500 mm/s wheel limit


def alive_name(node: str) -> str:
    """How a node shows in liveliness: drivers live under their robot's scope."""
    return f"robot/{node[7:]}/irobot" if node.startswith("irobot-") else node


def scenario_params(seed: int, speedup: float, turn_x1: float | None,
                    clearance: float = 0.25) -> dict:
    """Sec. 7.4's parameters and start poses; the turn point drawn from the seed."""
    if not (0.0 < speedup <= MAX_SPEEDUP):
        raise LaunchError(f"--speedup must be in (0, {MAX_SPEEDUP:g}], got {speedup:g}")
    rng = np.random.default_rng(seed)
    tx = float(rng.uniform(*TURN_X1)) if turn_x1 is None else float(turn_x1)
    if not (0.5 <= tx <= 5.35):
        raise LaunchError(f"--turn-x1 must be in [0.5, 5.35] m, got {tx:g}")
    return {"ve": 0.038, "vp": 0.038, "re": 1.0, "rp": 3.0, "l": 0.33, "dT": 0.5,
            "plan_every_s": 4.0, "meas_period": 0.5, "t_max": 400.0, "turn_x1": tx,
            "speedup": float(speedup), "seed": seed,
            # beyond l: the batch's 0.15 m (true states) plus what the EKFs and the tracker miss
            "clearance": float(clearance),
            "start": {"evader": [0.46, 0.53, math.pi / 2], "pursuer": [5.35, 1.58, -math.pi / 2]}}


def calibrate(run_dir: Path, seed: int) -> str:
    """The calibration walk of Sec. 7.3.1, once before the game: the empirical map h(x).
    Deterministic in the seed, so every machine of a launch builds the same map."""
    hmap = CricketSystem(rng=np.random.default_rng(seed + 1000)).calibrate(25, 17, 4)
    path = run_dir / "cricket_map.npz"
    np.savez(path, gx=hmap.gx, gy=hmap.gy, table=hmap.table)
    return str(path)


def node_proc(node: str, run_dir: Path, game_id: str, bus_cfg: dict, p: dict) -> Proc:
    if node.startswith("lt-"):
        return service_proc(node, node, run_dir, game_id, bus_cfg, p)
    kind, r = node.split("-", 1)
    link = str(run_dir / f"{r}.tty")  # a world and its robot's driver share a machine
    if kind == "world":
        if os.path.lexists(link):
            os.unlink(link)  # a previous run's: its pty is gone
        return service_proc(node, "world", run_dir, game_id, bus_cfg, {
            "robot": r, "link": link, "start": p["start"][r],
            "seed": p["seed"] * 10 + ROBOTS.index(r), "meas_period": p["meas_period"],
            "speedup": p["speedup"], "model": "create2"})
    return service_proc(node, "irobot", run_dir, game_id, bus_cfg, {
        "robot": r, "port": link, "model": "create2", "mode": "safe",
        # commands come every dT / speedup; the watchdog must outlast a late one
        "watchdog_s": max(0.5, 3 * p["dT"] / p["speedup"])})


@dataclass
class Local:
    """This machine's nodes: simulators first (the drivers need their ports), then the rest;
    stopped in the reverse order (a driver whose port vanishes reports a lost link)."""

    run_dir: Path
    worlds: list
    drivers: list
    agents: list
    sup: Supervisor

    @classmethod
    def build(cls, nodes: list, run_dir: Path, game_id: str, bus_cfg: dict, p: dict) -> "Local":
        procs = {n: node_proc(n, run_dir, game_id, bus_cfg, p) for n in nodes}
        pick = lambda prefix: [procs[n] for n in nodes if n.startswith(prefix)]  # noqa: E731
        worlds = pick("world-")
        return cls(run_dir, worlds, pick("irobot-"), pick("lt-"), Supervisor(list(worlds)))

    def start(self, stop: threading.Event, deadline: float) -> bool:
        self.sup.start_all()
        links = [self.run_dir / f"{w.name[6:]}.tty" for w in self.worlds]
        while not all(link.exists() for link in links):
            self.sup.poll(False)
            if stop.is_set() or time.monotonic() > deadline or self.sup.failed:
                print("swerve: error: robot simulators did not start", file=sys.stderr)
                return False
            time.sleep(0.1)
        for pr in self.drivers + self.agents:
            self.sup.add(pr)
        return True

    def stop(self) -> None:
        self.sup.stop_all(only=self.agents + self.drivers)
        self.sup.stop_all()

    def write_pids(self) -> None:
        (self.run_dir / "pids.json").write_text(json.dumps(self.sup.pids()))


def _watch(bus, ref: Referee) -> None:
    bus.subscribe("world", ref.on_world)
    bus.subscribe("pose", ref.on_pose)
    bus.subscribe("fault", ref.on_fault)
    bus.subscribe("event", ref.on_event)
    for r in ROBOTS:
        bus.subscribe(f"robot/{r}/robot", lambda m, r=r: ref.states.__setitem__(r, m))
        bus.subscribe(f"robot/{r}/event", ref.on_event)


def referee(bus, ref: Referee, local: Local, p: dict, stop: threading.Event, deadline: float,
            headless: bool) -> tuple | None:
    """Wait for every node and both robots in Safe, start, judge until decided, end.
    Returns (outcome, t_end, min_sep, wall_s), or None when the nodes never became ready."""
    need = {alive_name(n) for n in NODES}
    while not (need <= set(bus.alive_scoped(0.5)) and all(
            getattr(ref.states.get(r), "mode", "") == "safe" for r in ROBOTS)):
        local.sup.poll(False)
        if stop.is_set() or time.monotonic() > deadline or local.sup.failed:
            missing = sorted(need - set(bus.alive_scoped(0.5)))
            print(f"swerve: error: nodes not ready: {', '.join(missing) or 'robots not in Safe'}",
                  file=sys.stderr)
            return None
        time.sleep(0.2)
    if not headless:
        print(f"ready: {', '.join(sorted(need))}; turn at y1 = {p['turn_x1']:.2f} m, "
              f"speedup {p['speedup']:g}", flush=True)
    bus.publish("event", lambda h: M.GameEvent(h, "start", {"params": p}))
    local.write_pids()  # for fault injection
    wall0 = time.monotonic()
    outcome, t_end, min_sep, last_t, last_status = None, None, math.inf, -1.0, 0.0
    next_clock = wall0 + 1.0
    while not stop.is_set():
        if local.sup.poll(False):
            local.write_pids()
        if time.monotonic() >= next_clock:  # for services that (re)start mid-game
            next_clock += 1.0
            t_game = p["speedup"] * (time.monotonic() - wall0)
            bus.publish("event", lambda h: M.GameEvent(h, "start", {"t_game": t_game}))
        lt = ref.latest()
        if lt is not None:
            (te, *e), (tp, *y) = lt
            t = min(te, tp)
            if t > last_t:
                last_t = t
                min_sep = min(min_sep, math.hypot(e[0] - y[0], e[1] - y[1]))
                outcome = judge(e, y, p["l"])
                if outcome is None and t > p["t_max"]:
                    outcome = "timeout"
                if outcome is not None:
                    t_end = t
                    break
            if not headless and time.monotonic() - last_status > 0.5:
                last_status = time.monotonic()
                sys.stdout.write(f"\rt={t:6.1f} s  evader=({e[0]:5.2f},{e[1]:5.2f})  "
                                 f"pursuer=({y[0]:5.2f},{y[1]:5.2f})  min_sep={min_sep:5.2f} m ")
                sys.stdout.flush()
        if time.monotonic() - wall0 > p["t_max"] / p["speedup"] + 30.0:
            outcome = "timeout"  # the world stopped reporting: bounded anyway
            break
        time.sleep(0.02)
    wall_s = time.monotonic() - wall0
    if outcome is None:
        outcome = "interrupted"  # SIGINT/SIGTERM before the maneuver was decided
    bus.publish("event", lambda h: M.GameEvent(h, "end", {"by": "referee", "outcome": outcome}))
    if not headless:
        print()
    return outcome, t_end, min_sep, wall_s


def _await_stats(ref: Referee, local: Local, timeout: float = 15.0) -> None:
    """Remote nodes report their stats by event as they stop; local ones leave files."""
    mine = {pr.name for pr in local.sup.procs}
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        with ref.lock:
            if all(n in ref.stats or n in mine for n in NODES):
                return
        time.sleep(0.1)


def _finish(run_dir: Path, ref: Referee, p: dict, local: Local, result: tuple) -> int:
    outcome, t_end, min_sep, wall_s = result
    report = build_report(run_dir, ref, p, {pr.name: pr.restarts for pr in local.sup.procs},
                          local.sup.failed, outcome, t_end, min_sep, wall_s)
    save(run_dir, ref, report, p)
    return EXIT_SERVICE_FAILED if local.sup.failed else EXIT_OK


def run_left_turn(seed: int = 0, speedup: float = 1.0, turn_x1: float | None = None,
                  out: str | None = None, headless: bool = False,
                  ready_timeout: float = 120.0, clearance: float = 0.25) -> tuple[int, Path]:
    """Play the scenario once, every node on this machine; returns (exit code, run folder)."""
    from .bus import Bus, session_config
    import zenoh

    p = scenario_params(seed, speedup, turn_x1, clearance)
    run_dir = Path(out) if out else Path("runs") / f"left-turn-{time.strftime('%Y%m%d-%H%M%S')}"
    run_dir.mkdir(parents=True, exist_ok=True)
    p["cricket_map"] = calibrate(run_dir, seed)
    port = free_port()
    router = zenoh.open(session_config(mode="router", listen=[f"tcp/127.0.0.1:{port}"]))
    game_id = f"lt{os.getpid()}"
    bus_cfg = {"mode": "client", "connect": [f"tcp/127.0.0.1:{port}"]}
    (run_dir / "bus.json").write_text(json.dumps({"game": game_id, "bus": bus_cfg}))
    local = Local.build(list(NODES), run_dir, game_id, bus_cfg, p)
    stop, restore_signals = catch_stop_signals()
    ref = Referee(p["l"])
    bus = result = None
    try:
        deadline = time.monotonic() + ready_timeout
        if local.start(stop, deadline):
            bus = Bus("launcher", game_id, bus_cfg)
            _watch(bus, ref)
            result = referee(bus, ref, local, p, stop, deadline, headless)
            if result is not None:
                local.sup.wait_exit(local.agents)
    finally:
        local.stop()
        if bus is not None:
            bus.close()
        router.close()
        restore_signals()
    if result is None:
        return EXIT_NOT_READY, run_dir
    return _finish(run_dir, ref, p, local, result), run_dir


def check_graph(nodes: list, path) -> None:
    """A left-turn graph needs each node once, and a robot's driver beside its simulator."""
    names = [n.get("name") for n in nodes]
    for n in names:
        if n not in NODES:
            raise LaunchError(f"launch graph {path}: unknown left-turn node {n!r} "
                              f"(nodes: {', '.join(NODES)})")
    if sorted(names) != sorted(NODES):
        raise LaunchError(f"launch graph {path}: needs each of {', '.join(NODES)} once")
    where = {n["name"]: n["machine"] for n in nodes}
    for r in ROBOTS:
        if where[f"irobot-{r}"] != where[f"world-{r}"]:
            raise LaunchError(f"launch graph {path}: irobot-{r} must run on world-{r}'s machine "
                              f"(the simulator's pty is local)")


def launch_left_turn(g, machine: str, run_dir: Path, router_cfg, bus_cfg: dict,
                     ready_timeout: float, headless: bool = True) -> int:
    """One machine's share of a left-turn launch graph (services/launcher.run_launch)."""
    from .bus import Bus
    import zenoh

    gp = dict(g.params)
    p = scenario_params(int(gp.get("seed", 0)), float(gp.get("speedup", 1.0)),
                        gp.get("turn_x1"))
    p["cricket_map"] = calibrate(run_dir, p["seed"])
    router = zenoh.open(router_cfg)
    local = Local.build(g.nodes_on(machine), run_dir, g.game, bus_cfg, p)
    stop, restore_signals = catch_stop_signals()
    ref = Referee(p["l"])
    bus = result = None
    code = EXIT_OK
    try:
        deadline = time.monotonic() + ready_timeout
        if not local.start(stop, deadline):
            return EXIT_NOT_READY
        bus = Bus(f"launch-{machine}", g.game, bus_cfg)
        print_peers(bus, machine)
        _watch(bus, ref)
        ended = threading.Event()
        bus.subscribe("event", lambda m: ended.set() if m.kind == "end" else None)
        if machine == g.start_on:
            result = referee(bus, ref, local, p, stop, deadline, headless)
            if result is None:
                return EXIT_NOT_READY
        else:
            while not (stop.is_set() or ended.is_set() or local.sup.failed):
                local.sup.poll(False)
                time.sleep(0.1)
        local.sup.wait_exit(local.agents)
    finally:
        local.stop()
        if result is not None:
            _await_stats(ref, local)
        if bus is not None:
            bus.close()
        router.close()
        restore_signals()
    if result is not None:
        code = _finish(run_dir, ref, p, local, result)
    return EXIT_SERVICE_FAILED if local.sup.failed else code
