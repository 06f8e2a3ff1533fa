"""The Ch. 7 left turn's hooks for the one launcher (services/launcher): per robot its OI driver
(`irobot`), its Cricket listener driver (`cricket`) and its agent (`lt-evader`, `lt-pursuer`),
and for a simulated robot a `world` node (the OI simulator and the listener's simulator, each
on its own pty, which the two drivers open as they would the hardware) -- every one its own
supervised process. A robot without a world node is real: its drivers open the graph's
`port`s, checked before anything starts (services/check_hw: the device exists, answers, and
is the graph's `model`; the listener prints Cricket lines), else one line naming the device
and exit 2. The launcher of the starting machine is the referee: from the simulators' true
poses -- a real robot's is its agent's EKF estimate -- it judges the outcome by the batch's
criterion (common/leftturn/road.judge_t_a: success = the evader reaches T_a, Sec. 7.2.2), ends
the game and writes the report (services/leftturn/report).

deploy/left-turn.toml is every node on one machine (`swerve run --scenario left-turn`),
deploy/left-turn-two-robots.toml each robot's nodes on its own computer (Fig. 7.3),
deploy/left-turn-hil.toml a simulated evader against a real pursuer."""

from __future__ import annotations

import math
import os
import sys
import time

import numpy as np

from ...common import messages as M
from ...common.errors import InvalidParameter
from ...common.graph import ROBOTS, Graph, Node
from ...common.leftturn.params import SEC_7_4
from ...common.leftturn.road import judge_t_a
from ...sim.cricket import CricketSystem
from ...sim.cricket_listener import default_ids
from ..cricket import beacon_map
from ..hooks import Hooks, Launch, alive_name
from ..status import StatusLine
from ..supervisor import EXIT_OK
from .figures import draw
from .report import Referee, build_report, save

def scenario_params(seed: int, speedup: float, turn_x1: float | None,
                    clearance: float, row2: str) -> dict:
    """Sec. 7.4's parameters and start poses (common/leftturn/params, the set the batch run
    uses); the turn point drawn from the seed. The graph's schema (common/graph) has checked
    seed, speedup, turn_x1, clearance and row2 (Eq. 7.41's second row, the evader's planner)."""
    rng = np.random.default_rng(seed)
    tx = float(rng.uniform(*SEC_7_4.turn_x1_range)) if turn_x1 is None else float(turn_x1)
    if not (0.5 <= tx <= SEC_7_4.pursuer0[0]):
        raise InvalidParameter(f"turn_x1 must be in [0.5, {SEC_7_4.pursuer0[0]:g}] m, got {tx:g}")
    return {**SEC_7_4.service_params(), "turn_x1": tx, "speedup": float(speedup), "seed": seed,
            # beyond l: the batch's 0.15 m (true states) plus what the EKFs and the tracker miss
            "clearance": float(clearance), "row2": str(row2)}


def calibrate(run_dir, seed: int) -> str:
    """The calibration walk of Sec. 7.3.1, once before the game: the empirical map h(x).
    Deterministic in the seed, so every machine of a launch builds the same map."""
    hmap = CricketSystem(rng=np.random.default_rng(seed + 1000)).calibrate(25, 17, 4)
    path = run_dir / "cricket_map.npz"
    np.savez(path, gx=hmap.gx, gy=hmap.gy, table=hmap.table)
    return str(path)


def simulated_robots(graph: Graph) -> set:
    """The robots with a world node (the others are real)."""
    return {n.robot for n in graph.nodes if n.service == "world"}


def preflight(graph: Graph, machine: str, only: str | None = None) -> None:
    """This machine's real devices (robots without a world node), each checked as
    `swerve check-hw` does, before anything starts: InvalidParameter (exit 2) naming the node
    and the device when one is missing, mute, or another model than the graph's."""
    from ..check_hw import DeviceError, check_listener, check_robot

    simulated = simulated_robots(graph)
    for n in graph.nodes_on(machine):
        if only is not None and n.name != only:
            continue
        if n.robot in simulated or n.service not in ("irobot", "cricket"):
            continue
        port = n.params["port"]
        try:
            if n.service == "irobot":
                check_robot(port, n.params["model"], f"nodes.{n.name}.model")
            else:
                check_listener(port, LISTENER_WINDOW_S, first_only=True)
        except DeviceError as exc:
            raise InvalidParameter(f"{n.name}: {exc}") from None


LISTENER_WINDOW_S = 1.5  # a listener among the beacons prints ~20 lines/s


class LeftTurnHooks(Hooks):
    pids_at_start = False

    def __init__(self) -> None:
        self.ref: Referee | None = None
        self.beacons: dict = {}  # robot -> its listener's beacon ids, in the map's order
        self.simulated: set = set()  # robots with a world node

    def check(self, graph: Graph, machine: str, only: str | None = None) -> None:
        """The listeners' beacon ids (one per beacon of the distance map, whose rows are the
        EKF's h_i), then this machine's real devices."""
        n_beacons = len(CricketSystem().beacons)
        for n in graph.nodes:
            if n.service == "cricket":
                ids = n.params["beacons"] or default_ids(n_beacons)
                try:
                    self.beacons[n.robot] = beacon_map(ids)
                except InvalidParameter as exc:
                    raise InvalidParameter(f"{graph.source}: nodes.{n.name}: {exc}") from None
                if len(ids) != n_beacons:
                    raise InvalidParameter(
                        f"{graph.source}: nodes.{n.name}.beacons has {len(ids)} ids; the "
                        f"distance map has {n_beacons} beacons")
        preflight(graph, machine, only)

    def prepare(self, L: Launch) -> None:
        gp = L.graph.params
        L.params = scenario_params(gp["seed"], gp["speedup"], gp["turn_x1"], gp["clearance"],
                                   gp["row2"])
        self.simulated = simulated_robots(L.graph)
        L.params["cricket_map"] = calibrate(L.run_dir, L.params["seed"])
        self.ref = Referee(L.params["l"], {r: "sim" if r in self.simulated else "ekf"
                                           for r in ROBOTS})

    def node_params(self, L: Launch, node: Node) -> dict:
        p, r = L.params, node.robot
        model = L.graph.node(f"irobot-{r}").params["model"] if r else None
        if node.service == "world":
            return {**node.params, "robot": r, "link": self.link(L, r, "tty"),
                    "cricket_link": self.link(L, r, "cricket"),
                    "record": str(L.run_dir / f"robot-sim-{r}.csv"), "start": p["start"][r],
                    "seed": p["seed"] * 10 + ROBOTS.index(r), "speedup": p["speedup"],
                    "model": model}
        if node.service == "irobot":
            return {"robot": r,
                    # commands come every dT / speedup; the watchdog must outlast a late one
                    "watchdog_s": max(0.5, 3 * p["dT"] / p["speedup"]),
                    **{k: v for k, v in node.params.items() if v is not None},
                    "port": node.params["port"] or self.link(L, r, "tty")}
        if node.service == "cricket":
            return {**node.params, "robot": r,
                    "port": node.params["port"] or self.link(L, r, "cricket"),
                    "beacons": self.beacons[r], "speedup": p["speedup"]}
        return {**p, **node.params}

    @staticmethod
    def link(L: Launch, robot: str, what: str) -> str:
        """A world's ptys (`tty`: the robot, `cricket`: its listener); a world and its robot's
        drivers share a machine."""
        return str(L.run_dir / f"{robot}.{what}")

    def start(self, L: Launch) -> bool:
        """The simulators first (the drivers open their ptys), then the drivers and agents."""
        worlds = [n for n in L.local if n.service == "world"]
        links = [self.link(L, n.robot, w) for n in worlds for w in ("tty", "cricket")]
        for link in links:
            if os.path.lexists(link):
                os.unlink(link)  # a previous run's: its pty is gone
        L.start(worlds, lambda n: self.node_params(L, n))
        while not all(os.path.exists(link) for link in links):
            L.poll()
            if L.stop.is_set() or time.monotonic() > L.deadline or L.sup.failed:
                print("swerve: error: robot simulators did not start", file=sys.stderr)
                return False
            time.sleep(0.1)
        L.start([n for n in L.local if n.service != "world"], lambda n: self.node_params(L, n))
        return True

    def watch(self, L: Launch) -> None:
        ref = self.ref
        ref.open_log(L.run_dir)
        L.bus.subscribe("world", ref.on_world)
        L.bus.subscribe("pose", ref.on_pose)
        L.bus.subscribe("fault", ref.on_fault)
        for r in ROBOTS:
            L.bus.subscribe(f"robot/{r}/robot", lambda m, r=r: ref.states.__setitem__(r, m))
            L.bus.subscribe(f"robot/{r}/event", ref.on_event)

    def on_event(self, L: Launch, m: M.GameEvent) -> None:
        self.ref.on_event(m)

    def ready(self, L: Launch) -> list[str]:
        """Every node alive and both robots in Safe mode."""
        need = {alive_name(n) for n in L.graph.nodes}
        missing = sorted(need - set(L.bus.alive_scoped(0.5)))
        if not missing and not all(getattr(self.ref.states.get(r), "mode", "") == "safe"
                                   for r in ROBOTS):
            return ["robots not in Safe"]
        return missing

    def referee(self, L: Launch) -> tuple:
        """Start, judge from the true poses until decided, end.
        Returns (outcome, t_end, min_sep, wall_s)."""
        p, ref = L.params, self.ref
        if not L.headless:
            need = sorted(alive_name(n) for n in L.graph.nodes)
            print(f"ready: {', '.join(need)}; turn at y1 = {p['turn_x1']:.2f} m, "
                  f"speedup {p['speedup']:g}", flush=True)
        L.start_event({"params": p})
        wall0 = time.monotonic()
        outcome, t_end, min_sep, last_t = None, None, math.inf, -1.0
        status = StatusLine()
        next_clock = wall0 + 1.0
        while not L.stop.is_set():
            L.poll()
            if L.stall is not None:  # the launcher stood still: not judged on stale poses
                outcome = "failed"  # (L.reason says why)
                break
            if time.monotonic() >= next_clock:  # for services that (re)start mid-game
                next_clock += 1.0
                L.start_event({"t_game": p["speedup"] * (time.monotonic() - wall0)})
            lt = ref.latest()
            if lt is not None:
                (te, *e), (tp, *y) = lt
                t = min(te, tp)
                if t > last_t:
                    last_t = t
                    min_sep = min(min_sep, math.hypot(e[0] - y[0], e[1] - y[1]))
                    # the batch's criterion (Sec. 7.2.2's T_a): one judge for both
                    outcome = judge_t_a(e, (y[0], y[1]), p["l"], p["ve"], p["vp"])
                    if outcome is None and t > p["t_max"]:
                        outcome = "timeout"
                    if outcome is not None:
                        t_end = t
                        break
                if not L.headless:
                    status.show(f"t={t:6.1f} s  evader=({e[0]:5.2f},{e[1]:5.2f})  "
                                f"pursuer=({y[0]:5.2f},{y[1]:5.2f})  min_sep={min_sep:5.2f} m")
            if L.ended.is_set():  # ended by someone else: the operator's e-stop
                outcome = "estop" if L.estopped else "ended"
                break
            if L.sup.failed:  # a node failed for good: the game cannot be judged
                L.reason = L.sup.reason()
                outcome = "failed"
                break
            if time.monotonic() - wall0 > p["t_max"] / p["speedup"] + 30.0:
                outcome = "timeout"  # the world stopped reporting: bounded anyway
                break
            time.sleep(0.02)
        wall_s = time.monotonic() - wall0
        if outcome is None:
            outcome = "interrupted"  # SIGINT/SIGTERM before the maneuver was decided
        L.end_event({"by": "referee", "outcome": outcome,
                     **({"reason": L.reason} if L.reason else {})})
        status.done()
        return outcome, t_end, min_sep, wall_s

    def finish_nodes(self, L: Launch) -> list:
        """The agents end with the game; drivers and simulators run until stopped."""
        return [p for n, p in L.procs.items() if n.startswith("lt-")]

    def stop(self, L: Launch) -> None:
        """Agents and drivers before the simulators (a driver whose port vanishes reports a
        lost link)."""
        L.sup.stop_all(only=[p for n, p in L.procs.items() if not n.startswith("world-")])
        L.sup.stop_all()

    def collect(self, L: Launch, timeout: float = 15.0) -> None:
        """Remote nodes report their stats by event as they stop; local ones leave files."""
        mine = set(L.procs)
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            with self.ref.lock:
                if all(n.name in self.ref.stats or n.name in mine for n in L.graph.nodes):
                    return
            time.sleep(0.1)

    def report(self, L: Launch, result: tuple) -> int:
        self.ref.close_log()
        outcome, t_end, min_sep, wall_s = result
        report = build_report(L.run_dir, self.ref, L.params,
                              {pr.name: pr.restarts for pr in L.sup.procs}, L.sup.failed,
                              outcome, t_end, min_sep, wall_s)
        save(L.run_dir, self.ref, report, L.params)
        if L.figures:
            try:
                draw(L.run_dir, self.ref, L.params, report)
            except Exception as exc:  # a picture must not lose the report
                print(f"swerve: warning: picture not drawn: {exc}", file=sys.stderr)
        return EXIT_OK
