"""The launch graph's schema (deploy/*.toml), and its validation: pure, no I/O (the TOML is read
by services/graph_loader, which hands the parsed dict and the file name to `validate`).

A graph is a game (id, the machine that starts it, a scenario, the game-wide parameters), the
machines (each a Zenoh router with listen/connect endpoints -- `tls/` ones for `--secure` -- and
optionally `zenoh_config`, a user's Zenoh JSON5 file under the router's config) and the nodes (each a process of a
node kind on a machine). Each node kind declares what it reads (inputs), what it writes
(outputs) and its typed parameters with defaults and ranges -- the one place each parameter's
default lives: the services read their parameters from the config the launcher writes from
here and default nothing themselves.

Checked at load: known keys only (a typo names the key, the file and the nearest valid name),
the type and range of every parameter, a node's inputs/outputs (when the file lists them) equal
to what its kind reads and writes, every input produced by some node (or the launcher), each
node of the scenario once. At run time the bus refuses a topic a node did not declare
(services/bus.UndeclaredTopic).
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, field

from .endpoints import check_endpoint
from .errors import InvalidParameter, SwerveError
from .leftturn.params import ROW2_FORMS, SEC_7_4

SCENARIOS = ("pursuit", "left-turn")
ROBOTS = ("evader", "pursuer")  # the left turn's two robots
IROBOT_MODELS = ("create", "roomba500", "create2")  # = hw/oi_packets.Model (tested)
# the topics a launcher itself publishes (start/end of the game), available to every node
LAUNCHER_OUTPUTS = ("event",)
# topics the operator publishes from outside the graph (`swerve stop`: services/estop), by
# their last part ("robot/evader/estop" too)
OPERATOR_OUTPUTS = ("estop",)


class GraphError(SwerveError, ValueError):
    """A launch graph that cannot be run; the message names the file and the offending key."""


@dataclass(frozen=True)
class Param:
    """One typed parameter: kind is "float", "int", "str", "bool", "point" (two floats) or
    "strs" (a non-empty list of strings);
    lo/hi bound numbers (and both coordinates of a point), open_lo/open_hi make a bound strict;
    `choices` restricts a str; a default of None means "absent unless given" (optional)."""

    name: str
    kind: str
    default: object
    lo: float | None = None
    hi: float | None = None
    open_lo: bool = False
    open_hi: bool = False
    choices: tuple = ()
    doc: str = ""

    def range_text(self) -> str:
        if self.choices:
            return "one of " + ", ".join(map(str, self.choices))
        lo = "-inf" if self.lo is None else f"{self.lo:g}"
        hi = "inf" if self.hi is None else f"{self.hi:g}"
        return f"{'(' if self.open_lo else '['}{lo}, {hi}{')' if self.open_hi else ']'}"

    def check(self, value: object, where: str) -> object:
        """The value as the service gets it (ints stay ints, a float accepts an int), or
        GraphError naming `where`."""
        def bad(why: str) -> GraphError:
            return GraphError(f"{where} = {value!r} {why}")

        def number(v: object, integer: bool) -> float | int:
            if isinstance(v, bool) or not isinstance(v, (int, float)) or (
                    integer and not isinstance(v, int)):
                raise bad(f"is not {'an integer' if integer else 'a number'}")
            if not math.isfinite(v):
                raise bad("is not finite")
            if ((self.lo is not None and (v < self.lo or (self.open_lo and v == self.lo))) or
                    (self.hi is not None and (v > self.hi or (self.open_hi and v == self.hi)))):
                raise bad(f"is out of range {self.range_text()}")
            return v if integer else float(v)

        if value is None and self.default is None:
            return None
        if self.kind == "float":
            return number(value, False)
        if self.kind == "int":
            return number(value, True)
        if self.kind == "bool":
            if not isinstance(value, bool):
                raise bad("is not true or false")
            return value
        if self.kind == "str":
            if not isinstance(value, str):
                raise bad("is not a string")
            if self.choices and value not in self.choices:
                raise bad(f"is not {self.range_text()}")
            return value
        if self.kind == "point":
            if not isinstance(value, list) or len(value) != 2:
                raise bad("is not a pair [a, b]")
            return [number(v, False) for v in value]
        if self.kind == "strs":
            if not isinstance(value, list) or not value or \
                    not all(isinstance(v, str) for v in value):
                raise bad("is not a non-empty list of strings")
            return list(value)
        raise AssertionError(self.kind)


def P(name: str, kind: str, default: object, lo=None, hi=None, *, open_lo=False, open_hi=False,
      choices=(), doc="") -> Param:
    return Param(name, kind, default, lo, hi, open_lo, open_hi, tuple(choices), doc)


@dataclass(frozen=True)
class NodeKind:
    """What a node of this kind runs (`swerve service <service>`), reads and writes. Topics may
    hold "{robot}", the robot a node of a per-robot kind serves (its name's suffix)."""

    service: str
    inputs: tuple
    outputs: tuple
    params: tuple = ()  # node-specific Params, given in the node's own table

    def topics(self, robot: str | None) -> tuple[tuple, tuple]:
        sub = (lambda t: t.replace("{robot}", robot)) if robot else (lambda t: t)
        return tuple(map(sub, self.inputs)), tuple(map(sub, self.outputs))


@dataclass(frozen=True)
class ScenarioSchema:
    name: str
    params: tuple  # game-wide Params ([game.params])
    kinds: dict  # node name -> NodeKind ("world-{robot}" for one per robot)
    nodes: tuple  # every node name the scenario needs, once each
    optional: tuple = ()  # node names it may have, at most once each

    def default(self, name: str) -> object:
        """The default of a game-wide or node parameter (every parameter is declared once, here;
        a batch run takes its defaults from the same table as the live run)."""
        for prm in self.params + tuple(p for k in self.kinds.values() for p in k.params):
            if prm.name == name:
                return prm.default
        raise KeyError(name)

    def kind_of(self, node: str) -> tuple[NodeKind, str | None] | None:
        for pattern, kind in self.kinds.items():
            if "{robot}" in pattern:
                prefix = pattern.split("{robot}")[0]
                if node.startswith(prefix) and node[len(prefix):] in ROBOTS:
                    return kind, node[len(prefix):]
            elif node == pattern:
                return kind, None
        return None


# ----------------------------------------------------------------------- the two scenarios

PURSUIT = ScenarioSchema(
    "pursuit",
    params=(
        P("vp", "float", 2.0, 0, 100, open_lo=True, doc="pursuer speed"),
        P("ve", "float", 1.0, 0, 100, doc="evader speed (< vp)"),
        P("r", "float", 1.0, 0, 100, open_lo=True, doc="pursuer's minimum turn radius"),
        P("l", "float", 0.75, 0, 100, open_lo=True, doc="capture radius"),
        P("x0", "point", [2.0, 0.0], -1000, 1000, doc="initial relative state (x1, x2)"),
        P("grid", "int", 51, 5, 2001, doc="nodes per axis of the partition grid"),
        P("bound", "float", 10.0, 0, 1000, open_lo=True, doc="grid box [-bound, bound]^2"),
        P("case", "str", "iii", choices=("i", "ii", "iii"), doc="information case, Sec. 6.5.2"),
        P("dT", "float", 0.1, 0, 10, open_lo=True, doc="plant period (s)"),
        P("zeta", "float", 0.3, 0, 100, doc="measurement noise variance"),
        P("seed", "int", 0, 0, 2**32 - 1),
        P("time_limit", "float", 60.0, 0, 3600, open_lo=True, doc="game length bound (s)"),
        P("evader_grid", "int", 101, 5, 2001, doc="grid of the evader's V* (also case i)"),
        P("cache", "str", "~/.cache/swerve", doc="where V* is cached"),
    ),
    kinds={
        "plant": NodeKind("plant", ("u", "d", "event"), ("truth", "measurement", "event"),
                          (P("substeps", "int", 4, 1, 1000, doc="RK4 steps per dT"),)),
        "pursuer": NodeKind("pursuer", ("measurement", "partition", "truth", "event"),
                            ("estimate", "u"),
                            (P("kf_gamma", "float", 10.0, 0, 1e6, open_lo=True, doc="Eq. 6.14"),
                             P("kf_lambda", "float", 40.0, 0, 1e6, open_lo=True, doc="Eq. 6.17"),
                             P("ve_tau_s", "float", 1.0, 0, 60, doc="v_hat average (s)"),
                             P("partition_stale_s", "float", 1.0, 0, 3600, open_lo=True,
                               doc="a partition older than this counts as stale (s)"))),
        "evader": NodeKind("evader", ("truth", "event"), ("d",)),
        "control-update": NodeKind(
            "control-update", ("estimate", "event"), ("partition",),
            (P("update_pause", "float", 0.1, 0, 60, doc="pause between updates (s)"),
             P("ahead_window", "float", 0.1, 0, 100,
               doc="idle time computes the updates for the speeds within this much of the "
                   "last estimate (0: none)"),
             P("ve_hat_max", "float", None, 0, 100, open_lo=True,
               doc="largest evader speed the update assumes (< vp; absent: 0.99 vp); "
                   "estimates above it are clamped and counted"))),
    },
    nodes=("plant", "pursuer", "control-update", "evader"),
)

LEFT_TURN = ScenarioSchema(
    "left-turn",
    params=(
        P("seed", "int", 0, 0, 2**32 - 1),
        P("speedup", "float", 1.0, 0, 12, open_lo=True,
          doc="robots drive this many times faster, periods this many times shorter"),
        # up to the pursuer's start (no turn behind it); absent: drawn from the seed
        P("turn_x1", "float", None, 0.5, SEC_7_4.pursuer0[0], doc="the pursuer's turn point (m)"),
        P("clearance", "float", 0.25, 0, 2, doc="planner's margin beyond l (m)"),
        P("row2", "str", ROW2_FORMS[0], choices=ROW2_FORMS,
          doc="Eq. 7.41's second row in the evader's planner (common/leftturn/planner)"),
    ),
    kinds={
        # only for a simulated robot: its OI simulator and its Cricket listener's simulator,
        # each on a pty of its own that the robot's drivers open as they would the hardware
        "world-{robot}": NodeKind(
            "world", ("event",), ("world", "event"),
            (P("truth_period", "float", 0.05, 0.001, 1, doc="true-pose period (s)"),)),
        # the OI driver (services/irobot; hw/oi_robot): a real robot's port is the graph's, a
        # simulated one's the scenario's (its world's pty); the robot name is the scenario's
        "irobot-{robot}": NodeKind(
            "irobot", ("robot/{robot}/drive", "robot/{robot}/estop"),
            ("robot/{robot}/robot", "robot/{robot}/event"),
            (P("port", "str", None, doc="the robot's serial port, a device path or pyserial "
               "URL (absent: the pty of its world node)"),
             P("model", "str", "create2", choices=IROBOT_MODELS,
               doc="the robot's OI model (a simulated robot's too)"),
             P("mode", "str", "safe", choices=("passive", "safe", "full"),
               doc="OI mode to drive in"),
             # absent: the left turn's 3 command periods, at least 0.5 s (services/leftturn/
             # scenario); `swerve service irobot` alone: hw/oi_robot.Robot's 0.4 s
             P("watchdog_s", "float", None, 0, 60, open_lo=True,
               doc="stop the robot after this long without a drive command (s)"),
             P("reconnect_s", "float", 10.0, 0, 3600,
               doc="keep reopening a lost port this long, then give up (s)"),
             P("guard_s", "float", 1.0, 0, 60,
               doc="dead-man guard process: stop the robot when the driver is dead or frozen "
                   "this long (s); 0: no guard"),
             P("state_period", "float", 0.05, 0.001, 60, doc="RobotState period (s)"))),
        # the robot's Cricket listener driver (hw/cricket_serial) on its serial port
        "cricket-{robot}": NodeKind(
            "cricket", ("event",), ("robot/{robot}/ranges", "robot/{robot}/event"),
            (P("port", "str", None, doc="the listener's serial port, a device path or pyserial "
               "URL (absent: the pty of its world node)"),
             P("beacons", "strs", None, doc="a real listener's beacon ids in the distance "
               "map's order (absent: the simulated listener's)"),
             P("stale_s", "float", 1.0, 0, 60, open_lo=True, doc="beacon unheard -> stale (s)"),
             # well below the beacons' 0.2-0.33 s: a reception reaches the EKF at its next
             # tick (dT), not up to a range_period later
             P("range_period", "float", 0.1, 0.001, 10,
               doc="BeaconRanges period (s); each carries the receptions since the last"))),
        "lt-evader": NodeKind(
            "lt-evader", ("robot/evader/ranges", "robot/evader/robot", "fault", "event"),
            ("robot/evader/drive", "pose", "fault", "event")),
        "lt-pursuer": NodeKind(
            "lt-pursuer", ("robot/pursuer/ranges", "robot/pursuer/robot", "fault", "event"),
            ("robot/pursuer/drive", "pose", "fault", "event")),
    },
    # world-{robot} is optional: present for a simulated robot, absent for a real one
    nodes=("irobot-evader", "irobot-pursuer", "cricket-evader", "cricket-pursuer", "lt-evader",
           "lt-pursuer"),
    optional=("world-evader", "world-pursuer"),
)

SCHEMAS = {"pursuit": PURSUIT, "left-turn": LEFT_TURN}


# ----------------------------------------------------------------------- the parsed graph

@dataclass(frozen=True)
class Machine:
    """A machine: its router's endpoints and, optionally, a user's Zenoh JSON5 file merged
    under the router's generated config (the keys Swerve sets win: services/bus.SWERVE_KEYS,
    and with --secure TLS_KEYS and access_control); a relative path is from the graph's folder
    (services/graph_loader resolves it and has Zenoh read it at load)."""

    listen: tuple
    connect: tuple
    zenoh_config: str | None = None
    rt_priority: int = 0  # MACHINE_PARAMS


@dataclass(frozen=True)
class Node:
    name: str
    machine: str
    service: str
    inputs: tuple
    outputs: tuple
    params: dict  # node-specific, defaults filled
    robot: str | None = None


@dataclass(frozen=True)
class Graph:
    source: str  # the file it came from, for messages
    game: str
    start_on: str
    scenario: str
    params: dict  # game-wide, defaults filled, checked
    machines: dict  # name -> Machine
    nodes: tuple  # Node, in file order
    given: frozenset = field(default_factory=frozenset)  # game params the file set

    def nodes_on(self, machine: str) -> list[Node]:
        return [n for n in self.nodes if n.machine == machine]

    def node(self, name: str) -> Node:
        return next(n for n in self.nodes if n.name == name)

    def node_params(self, node: Node) -> dict:
        """What the node's service gets: the game's parameters and its own."""
        return {**self.params, **node.params}


TOP_KEYS = ("game", "machines", "nodes")
GAME_KEYS = ("id", "start_on", "scenario", "params")
# a machine's own parameters (checked like the game's)
MACHINE_PARAMS = (
    P("rt_priority", "int", 0, 0, 99,
      doc="SCHED_RR priority of the machine's router and services (0: the normal scheduler; "
          "services/realtime)"),
)
MACHINE_PARAM_KEYS = tuple(p.name for p in MACHINE_PARAMS)
MACHINE_KEYS = ("listen", "connect", "zenoh_config", *MACHINE_PARAM_KEYS)
NODE_KEYS = ("name", "machine", "inputs", "outputs")


def _unknown(keys, valid, where: str, source: str) -> None:
    for k in keys:
        if k not in valid:
            near = difflib.get_close_matches(str(k), list(valid), n=1)
            hint = f"; did you mean {near[0]!r}?" if near else f" (valid: {', '.join(valid)})"
            raise GraphError(f"{source}: unknown key {where}{k!r}{hint}")


def _table(value: object, where: str, source: str) -> dict:
    if not isinstance(value, dict):
        raise GraphError(f"{source}: {where} must be a table")
    return value


def _strings(value: object, where: str, source: str) -> tuple:
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise GraphError(f"{source}: {where} must be a list of strings")
    return tuple(value)


def check_params(specs: tuple, given: dict, where: str, source: str) -> dict:
    """Known keys, types and ranges; the defaults filled in."""
    by_name = {s.name: s for s in specs}
    _unknown(given, by_name, where, source)
    out = {}
    for s in specs:
        out[s.name] = s.check(given[s.name], f"{source}: {where}{s.name}") if s.name in given \
            else s.default
    return out


def _check_game(scenario: str, params: dict, source: str) -> None:
    """Relations between parameters that one range cannot say."""
    if scenario == "pursuit":
        if not params["ve"] < params["vp"]:
            raise GraphError(f"{source}: game.params.ve = {params['ve']:g} must be below "
                             f"vp = {params['vp']:g} (else the pursuer never captures)")


def _check_robots(nodes: dict, source: str) -> None:
    """A robot with a world node is simulated: its drivers open the world's ptys (on its
    machine, no port given); one without is real: its drivers need its ports."""
    for r in ROBOTS:
        world = nodes.get(f"world-{r}")
        for dev in (f"irobot-{r}", f"cricket-{r}"):
            n = nodes[dev]
            port = n.params["port"]
            if world is not None and n.machine != world.machine:
                raise GraphError(f"{source}: {dev} must run on world-{r}'s machine "
                                 f"(the simulator's pty is local)")
            if world is not None and port is not None:
                raise GraphError(f"{source}: nodes.{dev}.port = {port!r}, but robot {r} is "
                                 f"simulated by world-{r} (its drivers open its ptys): drop "
                                 f"the port or the world node")
            if world is None and port is None:
                raise GraphError(f"{source}: nodes.{dev}.port is missing: no world-{r} "
                                 f"simulates robot {r}, so its device must be named")
        beacons = nodes[f"cricket-{r}"].params["beacons"]
        if world is not None and beacons is not None:
            raise GraphError(f"{source}: nodes.cricket-{r}.beacons is for a real listener; "
                             f"world-{r}'s simulated one has its own ids")


def validate(raw: dict, source: str, overrides: dict | None = None,
             node_overrides: dict | None = None) -> Graph:
    """The parsed TOML -> Graph, or GraphError with one line naming `source` and the key.
    `overrides` replaces game-wide parameters (the `swerve run` flags), `node_overrides`
    ({node: {key: value}}) a node's own; both are checked the same way."""
    raw = _table(raw, "the file", source)
    _unknown(raw, TOP_KEYS, "", source)
    for k in TOP_KEYS:
        if k not in raw:
            raise GraphError(f"{source}: missing [{k}]" if k != "nodes" else
                             f"{source}: no [[nodes]]")
    game = _table(raw["game"], "[game]", source)
    _unknown(game, GAME_KEYS, "game.", source)
    for k in ("id", "start_on"):
        if not isinstance(game.get(k), str) or not game[k]:
            raise GraphError(f"{source}: game.{k} must be a non-empty string")
    scenario = game.get("scenario", "pursuit")
    if scenario not in SCENARIOS:
        raise GraphError(f"{source}: game.scenario = {scenario!r} is not one of "
                         f"{', '.join(SCENARIOS)}")
    schema = SCHEMAS[scenario]
    given = dict(_table(game.get("params", {}), "[game.params]", source))
    given.update({k: v for k, v in (overrides or {}).items() if v is not None})
    params = check_params(schema.params, given, "game.params.", source)
    _check_game(scenario, params, source)

    machines = {}
    for name, m in _table(raw["machines"], "[machines]", source).items():
        m = _table(m, f"[machines.{name}]", source)
        _unknown(m, MACHINE_KEYS, f"machines.{name}.", source)
        zc = m.get("zenoh_config")
        if zc is not None and (not isinstance(zc, str) or not zc):
            raise GraphError(f"{source}: machines.{name}.zenoh_config = {zc!r} is not a file "
                             f"name (a Zenoh JSON5 file)")
        mp = check_params(MACHINE_PARAMS, {k: m[k] for k in m if k in MACHINE_PARAM_KEYS},
                          f"machines.{name}.", source)
        machines[name] = Machine(_strings(m.get("listen", []), f"machines.{name}.listen", source),
                                 _strings(m.get("connect", []), f"machines.{name}.connect",
                                          source), zc, mp["rt_priority"])
        for key in ("listen", "connect"):
            for e in getattr(machines[name], key):
                try:
                    check_endpoint(e, f"machines.{name}.{key}")
                except InvalidParameter as exc:
                    raise GraphError(f"{source}: {exc}") from None
    if not machines:
        raise GraphError(f"{source}: no machines")
    if game["start_on"] not in machines:
        raise GraphError(f"{source}: game.start_on = {game['start_on']!r} is not a machine "
                         f"({', '.join(machines)})")

    if not isinstance(raw["nodes"], list):
        raise GraphError(f"{source}: nodes must be [[nodes]] tables")
    nodes = []
    for k, n in enumerate(raw["nodes"]):
        n = _table(n, f"nodes[{k}]", source)
        name = n.get("name")
        if not isinstance(name, str):
            raise GraphError(f"{source}: nodes[{k}] has no name")
        found = schema.kind_of(name)
        if found is None:
            known = [*schema.nodes, *schema.optional]
            near = difflib.get_close_matches(name, known, n=1)
            hint = f"; did you mean {near[0]!r}?" if near else ""
            raise GraphError(f"{source}: unknown {scenario} node {name!r}{hint} "
                             f"(nodes: {', '.join(known)})")
        kind, robot = found
        where = f"nodes.{name}."
        _unknown(n, (*NODE_KEYS, *(s.name for s in kind.params)), where, source)
        if n.get("machine") not in machines:
            raise GraphError(f"{source}: node {name} on unknown machine {n.get('machine')!r} "
                             f"({', '.join(machines)})")
        ins, outs = kind.topics(robot)
        for key, declared in (("inputs", ins), ("outputs", outs)):
            if key in n:
                listed = _strings(n[key], where + key, source)
                missing = [t for t in declared if t not in listed]
                extra = [t for t in listed if t not in declared]
                if missing:
                    raise GraphError(f"{source}: {where}{key} lacks {missing[0]!r}: node {name} "
                                     f"{'reads' if key == 'inputs' else 'writes'} it")
                if extra:
                    raise GraphError(f"{source}: {where}{key} has undeclared topic {extra[0]!r}:"
                                     f" node {name} {'reads' if key == 'inputs' else 'writes'} "
                                     f"only {', '.join(declared)}")
        own = {k: v for k, v in n.items() if k not in NODE_KEYS}
        own.update((node_overrides or {}).get(name, {}))
        own = check_params(kind.params, own, where, source)
        if own.get("ve_hat_max") is not None and not own["ve_hat_max"] < params["vp"]:
            raise GraphError(f"{source}: {where}ve_hat_max = {own['ve_hat_max']:g} must be "
                             f"below vp = {params['vp']:g} (the update needs ve_hat < vp)")
        nodes.append(Node(name, n["machine"], kind.service, ins, outs, own, robot))

    names = [n.name for n in nodes]
    for name in node_overrides or {}:
        if name not in names:
            raise GraphError(f"{source}: no node {name!r} to override")
    produced = set(LAUNCHER_OUTPUTS).union(*(n.outputs for n in nodes))
    for n in nodes:
        for t in n.inputs:
            if t not in produced and t.rsplit("/", 1)[-1] not in OPERATOR_OUTPUTS:
                raise GraphError(f"{source}: input {t!r} of node {n.name} is produced by no node")
    for name in schema.nodes:
        if names.count(name) != 1:
            raise GraphError(f"{source}: needs each of {', '.join(schema.nodes)} once "
                             f"({name}: {names.count(name)})")
    for name in schema.optional:
        if names.count(name) > 1:
            raise GraphError(f"{source}: {name} may appear once ({names.count(name)})")
    if scenario == "left-turn":
        _check_robots({n.name: n for n in nodes}, source)
    return Graph(source, game["id"], game["start_on"], scenario, params, machines, tuple(nodes),
                 frozenset(given))
