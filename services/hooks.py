"""The scenario hooks of the one launcher (services/launcher) and the launch they act on.
A scenario (services/pursuit/scenario, services/leftturn/scenario) subclasses Hooks:
  check     what this machine's share needs outside the graph (its real devices), before
            any file or process: a SwerveError is bad input (exit 2)
  prepare   parameters derived from the graph's, files the nodes need (before any process)
  start     this machine's nodes in the order they need (a driver after its robot's simulator)
  ready     what the starting machine still waits for before it starts the game
  referee   on the starting machine: start the game, watch it until it is decided, end it
  report    report.json and the figures, from what the referee saw and the nodes' stats"""

from __future__ import annotations

import json
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from ..common import messages as M
from ..common.access import scope_of
from ..common.graph import Graph, Node
from .supervisor import EXIT_OK, Proc, Supervisor, service_proc


def alive_name(node: Node) -> str:
    """How a node shows in liveliness: a robot's driver lives under its robot's scope (the
    scope the access control grants it, common/access.scope_of)."""
    scope, name = scope_of(node)
    return scope + name


def _stop_robot_of(params: dict):
    """The supervisor's stop for a driver's robot (issue 17 item 1): the OI has no heartbeat,
    so a robot whose driver died or froze drives on with its last command until told."""
    def stop(proc) -> None:
        from ..hw.oi_robot import stop_robot
        from ..hw.oi_serial import LinkError
        try:
            stop_robot(params["port"], params["model"])
        except (LinkError, OSError) as exc:
            print(f"swerve: warning: could not stop the robot of {proc.name}: {exc}",
                  file=sys.stderr)
    return stop


@dataclass
class Launch:
    """One machine's launch, as the scenario hooks see it."""

    graph: Graph
    machine: str
    run_dir: Path
    bus_cfg: dict  # a client of this machine's router
    headless: bool
    figures: bool = True  # draw the report's pictures (`swerve run --no-figures`: not)
    params: dict = field(default_factory=dict)  # what the start event carries (prepare sets it)
    sup: Supervisor = field(default_factory=lambda: Supervisor([]))
    procs: dict = field(default_factory=dict)  # node name -> Proc, this machine's
    stop: threading.Event = field(default_factory=threading.Event)
    ended: threading.Event = field(default_factory=threading.Event)
    deadline: float = 0.0  # for readiness
    bus: object = None  # the launcher's own Bus once the nodes are started
    write_pids: bool = False
    reason: str | None = None  # why the game ended early (a node failed for good, ...)
    estopped: bool = False  # the operator's e-stop ended it (services/estop)
    only: str | None = None  # `--node X`: this launch runs that one node
    started: threading.Event = field(default_factory=threading.Event)  # a start event seen
    t_start: float | None = None  # monotonic time of the first start event
    # final stats of nodes on other machines, and their launchers' shares ("launch-<m>"),
    # as `stats` events bring them (name -> stats)
    remote: dict = field(default_factory=dict)
    peers: object = None  # services/peers.Peers on a launch of one machine of several
    # the launcher's own loop stood still past the bus lease mid-game (SIGSTOP, Ctrl-Z,
    # starved): {"at_s", "duration_s"}; the game ends with the reason (services/failsafe)
    stall: dict | None = None
    last_poll: float | None = None

    @property
    def local(self) -> list[Node]:
        if self.only is not None:
            return [self.graph.node(self.only)]
        return self.graph.nodes_on(self.machine)

    def stats_of(self, name: str) -> dict:
        """A node's final stats: its file here, else what its machine sent."""
        from .runtime import read_stats
        return read_stats(self.run_dir, name) or self.remote.get(name, {})

    def others(self) -> list[str]:
        """The other machines that run nodes of the graph."""
        return sorted({n.machine for n in self.graph.nodes} - {self.machine})

    def wait_remote(self, timeout: float) -> list[str]:
        """Wait for the final stats of every node on another machine and for the shares of
        the launchers that ran them; returns what is still missing (node names, and
        "launch-<machine>" for a share that never came)."""
        mine = {n.name for n in self.graph.nodes_on(self.machine)}
        need = [n.name for n in self.graph.nodes if n.name not in mine]
        end = time.monotonic() + timeout
        while True:
            # a share ("launch-<m>", or "launch-<m>:<node>" per --node launch) names its nodes
            covered = {n for k, sh in list(self.remote.items()) if k.startswith("launch-")
                       for n in sh.get("nodes", [])}
            missing = [n for n in need if n not in self.remote]
            missing += sorted({f"launch-{self.graph.node(n).machine}" for n in need
                               if n not in covered})
            if not missing or time.monotonic() > end:
                return missing
            time.sleep(0.1)

    def proc(self, node: Node, params: dict) -> Proc:
        """The supervised process of a node, its config holding its declared topics."""
        from .security import as_identity  # secure: the node's own credentials
        bus = {**as_identity(self.bus_cfg, node.name),
               "declared": {"game": self.graph.game, "inputs": list(node.inputs),
                            "outputs": list(node.outputs)}}
        proc = service_proc(node.name, node.service, self.run_dir, self.graph.game, bus, params)
        if node.service == "irobot":  # a dead or frozen driver cannot stop its robot
            proc.on_loss = _stop_robot_of(params)
        return proc

    def start(self, nodes: list[Node], params_of) -> None:
        for n in nodes:
            self.procs[n.name] = p = self.proc(n, params_of(n))
            self.sup.add(p)

    def poll(self, game_over: bool = False) -> None:
        """Restart what died; keep pids.json current (fault-injection tests read it). First:
        whether this launcher itself stood still since the last poll longer than the bus
        lease while the game was on -- then every node lost its router meanwhile, the game's
        state is stale and nothing is restarted on it: `stall` and `reason` are set, and the
        referee ends the game (it is not resumed: the robots stand, stopped by their drivers,
        and do not start again by themselves)."""
        from .failsafe import stalled
        now = time.monotonic()
        gap = 0.0 if self.last_poll is None else now - self.last_poll
        self.last_poll = now
        # (a game that started during the gap -- a start event heard between two polls of a
        # launch that does not referee -- was not on while it stood still)
        if (stalled(gap) and self.t_start is not None and self.t_start < now - gap and
                not game_over and self.stall is None and not self.ended.is_set()):
            at = now - gap - self.t_start
            self.stall = {"at_s": round(at, 2), "duration_s": round(gap, 2)}
            self.reason = (f"the launcher stood still for {gap:.1f} s (stopped or starved) "
                           f"from {at:.1f} s after the start: its router, every node's bus, "
                           f"was down meanwhile, so the game was ended, not resumed on stale "
                           f"state")
            print(f"swerve: error: {self.reason}", file=sys.stderr, flush=True)
            return
        if self.sup.poll(game_over) and self.write_pids:
            self.save_pids()

    def save_pids(self) -> None:
        (self.run_dir / "pids.json").write_text(json.dumps(self.sup.pids()))

    def start_event(self, detail: dict) -> None:
        if self.t_start is None:
            self.t_start = self.last_poll = time.monotonic()
        self.bus.publish("event", lambda h: M.GameEvent(h, "start", detail))

    def end_event(self, detail: dict) -> None:
        self.bus.publish("event", lambda h: M.GameEvent(h, "end", detail))


class Hooks:
    """A scenario's part of a launch; the defaults suit a scenario whose nodes start at once."""

    # `swerve run` writes pids.json (for fault injection) once the nodes are started, or only
    # when the game starts (a kill must then land in the game)
    pids_at_start = True

    def check(self, graph: Graph, machine: str, only: str | None = None) -> None:
        """Before anything is written or started (`only`: the one node of `--node`); raise a
        SwerveError for bad input."""

    def prepare(self, L: Launch) -> None:
        L.params = dict(L.graph.params)

    def node_params(self, L: Launch, node: Node) -> dict:
        return L.graph.node_params(node)

    def start(self, L: Launch) -> bool:
        """Start this machine's nodes; False (after a line on stderr) if they cannot start."""
        L.start(L.local, lambda n: self.node_params(L, n))
        return True

    def watch(self, L: Launch) -> None:
        """Subscribe what the referee and the report need on the launcher's bus."""

    def on_event(self, L: Launch, m: M.GameEvent) -> None:
        """Every event the launcher sees (its one subscription to `event`)."""

    def ready(self, L: Launch) -> list[str]:
        """What is still missing before the game can start (empty: start)."""
        need = {alive_name(n) for n in L.graph.nodes}
        return sorted(need - set(L.bus.alive_scoped(0.5)))

    def referee(self, L: Launch):
        """Start the game, watch it until decided, end it; returns what report() needs."""
        raise NotImplementedError

    def finish_nodes(self, L: Launch) -> list[Proc]:
        """The processes that end on their own after the game (waited for, not killed)."""
        return list(L.procs.values())

    def stop(self, L: Launch) -> None:
        L.sup.stop_all()

    def collect(self, L: Launch) -> None:
        """After the stop, before the report: stats of nodes on other machines."""

    def report(self, L: Launch, result) -> int:
        return EXIT_OK
