"""The `swerve` command. Bad input: one line on stderr and exit code 2, never a traceback."""

from __future__ import annotations

import argparse
import contextlib
import importlib
import json
import statistics
import sys
import time
from pathlib import Path

from ..common.errors import SwerveError
from ..common.graph import PURSUIT

# the game's parameters have their one default in the launch graph's schema
GAME_DEFAULTS = {spec.name: spec.default for spec in PURSUIT.params}


from .graph_loader import find_graph, shipped_names
from .logs import DEFAULT_LEVEL, LEVELS
from .recording_cli import add_launch_options, sidecars
from .usage import OneLineParser as _Parser
from .usage import UsageError, interval, number, out_file


def _spec(scenario: str, name: str, flag: str):
    """An argparse type checked by the launch-graph schema's Param (common/graph): the one
    place each parameter's type and range live; the message says the range."""
    from ..common.graph import SCHEMAS

    spec = next(s for s in SCHEMAS[scenario].params if s.name == name)

    def conv(text: str):
        try:
            value = int(text) if spec.kind == "int" else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{text!r} is not {'an integer' if spec.kind == 'int' else 'a number'} "
                f"(range {spec.range_text()})") from None
        try:
            return spec.check(value, flag)
        except SwerveError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
    return conv


def _count(hi: int):
    """An integer in [1, hi] (a count with no graph parameter behind it)."""
    return number(int, f"not an integer: {{text!r}} (range [1, {hi}])",
                  (interval(1, hi), f"{{value}} is out of range [1, {hi}]"))


def _d(name: str, scenario: str = "pursuit") -> str:
    """'default: the graph's, X' for a `swerve run` option that overrides a graph parameter."""
    from ..common.graph import SCHEMAS

    spec = next(s for s in SCHEMAS[scenario].params if s.name == name)
    shown = "drawn from --seed" if spec.default is None else \
        " ".join(map(str, spec.default)) if isinstance(spec.default, list) else spec.default
    return f"default: the graph's, {shown}"


def _build() -> argparse.ArgumentParser:
    from .. import __version__

    p = _Parser(prog="swerve", description="Partition-based pursuit-evasion control after "
                "Goode's dissertation: the games in real time over Zenoh, the batch experiments, "
                "the solvers. Exit codes: 0 done, 2 bad input, 3 a service failed, 4 not ready, "
                "130 interrupted (README, Exit codes).")
    p.add_argument("--version", action="version", version=f"swerve {__version__}",
                   help="print the version and exit")
    p.add_argument("--log-level", choices=LEVELS, default=DEFAULT_LEVEL,
                   help="console (stderr) log level of this command and the services it starts "
                   "(given anywhere on the line); the services' own <name>.log files keep INFO")
    sub = p.add_subparsers(dest="cmd", parser_class=_Parser, metavar="COMMAND")
    solve = sub.add_parser("solve", help="compute a value function or a partition",
                           description="Solve the HJI problem for V* (Eq. 2.38/5.32) or the "
                           "sigma_2 partition update for an estimate of ve (Sec. 5.4).")
    ssub = solve.add_subparsers(dest="what", parser_class=_Parser, metavar="WHAT")
    for name in ("hji", "partition"):
        s = ssub.add_parser(name, help="V* of the game by FMSL or value iteration" if
                            name == "hji" else "the partition for an estimate ve_hat")
        s.add_argument("--vp", type=_spec("pursuit", "vp", "--vp"), default=GAME_DEFAULTS["vp"],
                       help="pursuer speed")
        if name == "hji":
            s.add_argument("--ve", type=_spec("pursuit", "ve", "--ve"),
                           default=GAME_DEFAULTS["ve"], help="evader speed (< vp)")
            s.add_argument("--method", choices=("fmsl", "classic"), default="fmsl",
                           help="fmsl: heap march + Gauss-Seidel sweeps; classic: value "
                           "iteration over the whole grid")
        else:
            s.add_argument("--ve-hat", type=_spec("pursuit", "ve", "--ve-hat"),
                           default=GAME_DEFAULTS["ve"], help="the estimate of ve (< vp)")
        s.add_argument("--r", type=_spec("pursuit", "r", "--r"), default=GAME_DEFAULTS["r"],
                       help="the pursuer's minimum turn radius")
        s.add_argument("--l", type=_spec("pursuit", "l", "--l"), default=GAME_DEFAULTS["l"],
                       help="capture radius")
        s.add_argument("--grid", type=_spec("pursuit", "grid", "--grid"),
                       default=GAME_DEFAULTS["grid"], help="nodes per axis")
        s.add_argument("--bound", type=_spec("pursuit", "bound", "--bound"),
                       default=GAME_DEFAULTS["bound"], help="the box [-bound, bound]^2")
        s.add_argument("--n-u", type=_count(101), default=3,
                       help="pursuer controls u in [-1, 1] (at least 2)")
        s.add_argument("--n-d", type=_count(720), default=36,
                       help="evader headings (at least 4)")
        s.add_argument("--repeat", type=_count(1000), default=1,
                       help="solve this many times after a warm-up; print the timing JSON")
        s.add_argument("--out", type=Path, required=True, help="the .npz to write")
    run = sub.add_parser("run", help="play a launch graph on this machine, every node its own "
                         "process (the Sec. 6.5.1 game: deploy/one-machine.toml)",
                         description="Play a game in real time on this machine: a Zenoh "
                         "router in the launcher, every node its own supervised process, a "
                         "free port and a fresh game id; writes runs/<stamp>/report.json and "
                         "the figures. Options override the graph's [game.params].")
    # scenario-specific options default to None so that one given to the other scenario is
    # an error, not silently ignored; given ones override the graph's [game.params]
    run.add_argument("--graph", help="launch graph to play: a file or a shipped graph's name "
                     "(default: deploy/one-machine.toml, --scenario left-turn: "
                     "deploy/left-turn.toml)")
    run.add_argument("--x0", type=float, nargs=2, metavar=("X1", "X2"),
                     help=f"pursuit: the initial relative state ({_d('x0')})")
    run.add_argument("--seed", type=int, help=f"noise seed ({_d('seed')})")
    run.add_argument("--grid", type=int,
                     help=f"pursuit: nodes per axis of the partition grid ({_d('grid')})")
    run.add_argument("--case", choices=("i", "ii", "iii"),
                     help="pursuit: information case of Sec. 6.5.2, i perfect, ii estimated "
                     f"speed, iii estimated position and speed ({_d('case')})")
    run.add_argument("--headless", action="store_true",
                     help="no status line, only the result line")
    run.add_argument("--out", type=Path, help="a new or empty folder for the run "
                     "(default: a new runs/<stamp>)")
    run.add_argument("--time-limit", type=float,
                     help=f"pursuit: game length bound in s ({_d('time_limit')})")
    run.add_argument("--secure", type=Path, metavar="DIR",
                     help="mutual TLS + the graph's access control (DIR: swerve certs)")
    run.add_argument("--update-pause", type=float, help="pursuit: seconds between control "
                     "updates (default: the graph's, 0 = on every new estimate; the seed's is 0.1)")
    run.add_argument("--scenario", choices=("pursuit", "left-turn"),
                     help="pursuit: the Sec. 6.5.1 game (the default); left-turn: Ch. 7 on two "
                     "simulated robots")
    run.add_argument("--speedup", type=float, help="left-turn: robots drive this many times "
                     f"faster, <= 12 ({_d('speedup', 'left-turn')})")
    run.add_argument("--turn-x1", type=float, help="left-turn: where the pursuer turns (m), in "
                     f"[0.5, 5.35] ({_d('turn_x1', 'left-turn')} in [4.5, 5.35])")
    add_launch_options(run)  # --record FILE.mcap, --foxglove [PORT] (issue 15)
    _add_no_figures(run)
    ex = sub.add_parser("experiment", help="batch experiments (no wall clock)",
                        description="Batch experiments: each has its own options "
                        "(`swerve experiment NAME --help`).")
    exsub = ex.add_subparsers(dest="experiment", parser_class=_Parser, metavar="NAME")
    lt = exsub.add_parser("left-turn-region", help="Ch. 7: left-turn success over the starts "
                          "Omega (Fig. 7.8), a batch Monte Carlo",
                          description="Ch. 7 / Fig. 7.8: play the left turn in batch from "
                          "random starts; writes DIR/region.json and the figure.")
    lt.add_argument("--samples", type=_count(100000), default=100, help="starts to play")
    lt.add_argument("--turn", choices=("start", "random"), default="start",
                    help="start: Fig. 7.8's setup; random: a random turn point + fault broadcast")
    lt.add_argument("--clearance", type=_spec("left-turn", "clearance", "--clearance"),
                    help="the planner's margin beyond l in m (default: 0.15)")
    lt.add_argument("--no-guard", action="store_true",
                    help="drop the planner's clearance term (Eq. 7.41 as printed)")
    lt.add_argument("--omega", default="road", help="the starts' region: road (Fig. 7.6's "
                    "Omega, x1 in [0, 5.8], x2 in [0, 2.14]; default) or lane (the evader's lane "
                    "only, x1 in [0, 3.5], x2 in [0.1, 1.0])")
    lt.add_argument("--row2", default="printed", help="Eq. 7.41's second row: printed (the "
                    "rate of V_-hc along the evader's velocity; default) or difference "
                    "((V(tf) - V(t0))/T, the earlier form)")
    lt.add_argument("--seed", type=_spec("left-turn", "seed", "--seed"), default=0,
                    help="seed of the starts and the noise")
    lt.add_argument("--out", type=Path, required=True, help="a new or empty folder")
    la = sub.add_parser("launch", help="start one machine's services of a launch graph",
                        description="One machine's share of a launch graph: its router, its "
                        "nodes as supervised processes; the graph's start_on machine referees "
                        "and writes the report.")
    la.add_argument("graph", help="the launch graph: a file or a shipped graph's name "
                    f"({', '.join(shipped_names())})")
    la.add_argument("--machine", required=True, help="which of the graph's machines this is")
    la.add_argument("--out", type=Path, help="a new or empty folder (default: a new "
                    "runs/<machine>-<stamp>)")
    la.add_argument("--ready-timeout", type=float, default=120.0, metavar="S",
                    help="give up (exit 4) after waiting this long for the peers (s)")
    la.add_argument("--node", help="start this one node of the machine alone (joins the "
                    "machine's router if one runs)")
    la.add_argument("--secure", type=Path, metavar="DIR",
                    help="mutual TLS + the graph's access control (DIR: swerve certs)")
    add_launch_options(la)
    _add_no_figures(la)
    svc = sub.add_parser("service", help="run one service process",
                         description="One node of a game as a process (the launcher starts "
                         "these; run by hand for a node on a machine of its own).")
    svc.add_argument("name", choices=("plant", "pursuer", "control-update", "evader", "irobot",
                                      "world", "lt-evader", "lt-pursuer", "cricket"),
                     help="the node kind")
    svc.add_argument("--config", type=Path, help="service config (JSON, as a launcher writes "
                     "it); irobot may do without")
    svc.add_argument("--port", help="irobot: serial device path or pyserial URL")
    svc.add_argument("--model", choices=("create", "roomba500", "create2"),
                     help="irobot: the robot's OI model")
    svc.add_argument("--connect", action="append", default=[],
                     help="irobot: Zenoh endpoint to connect to (repeatable)")
    svc.add_argument("--game", default="swerve", help="irobot: game id (key prefix)")
    svc.add_argument("--robot", default="robot0", help="irobot: robot name")
    svc.add_argument("--out", type=Path, default=Path("."), help="irobot: folder for stats/log")
    rs = sub.add_parser("robot-sim", help="a simulated iRobot on a pseudo-terminal",
                        description="A byte-accurate iRobot OI simulator behind a pty; runs "
                        "until Ctrl-C.")
    rs.add_argument("--model", choices=("create", "roomba500", "create2"), default="create2",
                    help="the OI model to simulate")
    rs.add_argument("--print-port", action="store_true", help="print the device path first")
    rs.add_argument("--link", type=Path, help="stable symlink to create for the device")
    rs.add_argument("--record", type=Path, help="the simulator's own CSV record of the robot "
                    "(time, mode, wheel speeds, pose every 15 ms)")
    st = sub.add_parser("stop", help="e-stop: stop every robot of a game now, end the game")
    st.add_argument("--run", type=Path, help="the game of this `swerve run` folder (bus.json)")
    st.add_argument("--connect", help="a Zenoh endpoint of the game's router (every game on it, "
                    "or --game)")
    st.add_argument("--game", help="only this game id")
    st.add_argument("--reason", default="operator", help="recorded in the report")
    st.add_argument("--secure", type=Path, metavar="DIR",
                    help="a secure game: the operator's credentials in DIR (swerve certs)")
    plot = sub.add_parser("plot", help="draw a .npz written by `swerve solve`")
    plot.add_argument("file", type=Path, help="the .npz (V or partition labels)")
    plot.add_argument("--out", type=Path, required=True, help="the .png to write")
    _graft(sub, exsub)
    return p


def _graft(top, experiments) -> None:
    """Add the self-parsing subcommands' parsers (SUBCOMMAND_MODULES) to `swerve --help` and
    `swerve experiment --help`, placed by their prog ("swerve NAME", "swerve experiment NAME",
    or "swerve"/"swerve experiment" with subcommands of their own). Running them goes through
    their module's dispatch; this is the listing and `--help`."""
    places = {"swerve": top, "swerve experiment": experiments}
    for module in SUBCOMMAND_MODULES:
        mod = importlib.import_module(f"{__package__}.{module}")
        build = getattr(mod, "parser", None) or getattr(mod, "_build")
        parser = build()
        subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
        if subs:
            action = subs[0]
            helps = {c.dest: c.help for c in action._choices_actions}
            members = [(parser.prog, n, sp, helps.get(n)) for n, sp in action.choices.items()]
        else:
            prefix, _, name = parser.prog.rpartition(" ")
            members = [(prefix, name, parser, parser.description)]
        for prefix, name, sp, text in members:
            place = places.get(prefix)
            if place is None or name in place.choices:
                continue
            place.choices[name] = sp  # argparse's own map (name -> parser)
            place._choices_actions.append(place._ChoicesPseudoAction(name, (), text))


def _solve(args) -> dict:
    import numpy as np

    from ..common.pursuit.game import Game
    from ..common.grid import Controls, Grid
    from ..common.pursuit.partition import update_partition
    from ..common.hj.solvers import solve_hji

    ve = args.ve if args.what == "hji" else args.ve_hat
    flag = "--ve" if args.what == "hji" else "--ve-hat"
    if not ve < args.vp:
        raise UsageError(f"{flag} {ve:g} must be below --vp {args.vp:g} (the game needs ve < vp)")
    out_file(args.out, "--out", ".npz")
    game = Game(args.vp, ve, args.r, args.l)
    grid = Grid(args.grid, args.bound)
    controls = Controls(args.n_u, args.n_d)
    times: list[float] = []
    compile_s = 0.0
    runs = args.repeat + (1 if args.repeat > 1 else 0)
    from .progress import progress
    # --repeat: a bar over the solves (one solve is one numba call holding the GIL: its
    # time is printed when it is done)
    with contextlib.nullcontext() if runs == 1 else \
            progress(runs, f"solve {args.what} (grid {grid.n})", "solves") as bar:
        for k in range(runs):
            t0 = time.perf_counter()
            if args.what == "hji":
                result = solve_hji(game, grid, controls, method=args.method)
            else:
                result = update_partition(game, ve, grid, controls)
            touched = result.nodes_touched
            dt = time.perf_counter() - t0
            if bar is not None:
                bar.update(1)
            if k == 0:
                compile_s = dt  # first call: JIT compile (or cache load) + one solve
            if k > 0 or args.repeat == 1:
                times.append(dt)
    params = {**game.as_dict(), **grid.as_dict(), **controls.as_dict()}
    if args.what == "hji":
        params["method"] = args.method
        np.savez_compressed(args.out, x1=grid.axis, x2=grid.axis, V=result.V,
                            params=json.dumps(params))
    else:
        params.update(ve_hat=ve, laws=list(result.partition.laws),
                      lookahead=result.partition.lookahead)
        np.savez_compressed(args.out, x1=grid.axis, x2=grid.axis, labels=result.partition.labels,
                            params=json.dumps(params))
    first_solve = min(times) if times else 0.0
    return {
        "compile_s": round(max(compile_s - first_solve, 0.0), 6),
        "median_s": statistics.median(times),
        "min_s": min(times),
        "nodes_touched": int(touched),
        "grid": grid.n,
    }


def _robot_sim(args) -> int:
    import signal
    import threading

    from ..sim.oi.pty import RobotSim

    if args.link is not None:
        out_file(args.link, "--link")
    if args.record is not None:
        out_file(args.record, "--record", ".csv")
    done = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: done.set())
    sim = RobotSim(args.model, link=str(args.link) if args.link else None,
                   record=str(args.record) if args.record else None).start()
    try:
        if args.print_port:
            print(sim.port, flush=True)
        while not done.wait(0.5):
            pass
    finally:
        sim.stop()
    return 0


# `swerve run` flag -> the graph parameter it overrides (checked by the graph's schema)
RUN_FLAGS = {"pursuit": ("x0", "seed", "grid", "case", "time_limit"),
             "left-turn": ("seed", "speedup", "turn_x1")}


def _run(args) -> int:
    """`swerve run`: a launch of the scenario's graph (or --graph) on this machine."""
    from ..common.graph import SCHEMAS
    from .graph_loader import SHIPPED, load_graph
    from .launcher import outcome_line, run

    if args.graph is not None:
        path = find_graph(args.graph)
        g = load_graph(path)
        if args.scenario is not None and args.scenario != g.scenario:
            raise UsageError(f"--scenario {args.scenario} but {args.graph} is a {g.scenario} "
                             f"graph")
        scenario = g.scenario
    else:
        scenario = args.scenario or "pursuit"
        path = SHIPPED[scenario]
    other = "left-turn" if scenario == "pursuit" else "pursuit"
    _only_for(args, other, tuple(n for n in RUN_FLAGS[other] if n not in RUN_FLAGS[scenario]))
    specs = {s.name: s for s in SCHEMAS[scenario].params}
    overrides = {}
    for name in RUN_FLAGS[scenario]:
        value = getattr(args, name)
        if value is not None:
            if isinstance(value, tuple):
                value = list(value)
            overrides[name] = specs[name].check(value, "--" + name.replace("_", "-"))
    node_overrides = None
    if args.update_pause is not None:
        if scenario != "pursuit":
            raise UsageError("--update-pause is a pursuit option")
        node_overrides = {"control-update": {"update_pause": args.update_pause}}
    g = load_graph(path, overrides, node_overrides)
    code, run_dir = run(g, args.out, args.headless,
                        ready_timeout=120.0 if scenario == "left-turn" else 300.0,
                        secure=args.secure, sidecars=sidecars(args), figures=args.figures)
    line = outcome_line(run_dir, scenario)
    if line:  # else not started; the reason is already on stderr
        print(line)
    return code


def _add_no_figures(p: argparse.ArgumentParser) -> None:
    p.add_argument("--no-figures", dest="figures", action="store_false",
                   help="write report.json, the trajectories and the logs, not the pictures "
                   "(3-4 s of matplotlib after the game)")


def _only_for(args, scenario: str, names: tuple) -> None:
    given = [n for n in names if getattr(args, n) is not None]
    if given:
        opts = ", ".join("--" + n.replace("_", "-") for n in given)
        raise UsageError(f"{opts} only for --scenario {scenario}")


# Subcommands that parse their own arguments; each module's dispatch(argv) returns None for a
# command that is not its own: experiment static-game|nash|fuzzy (Ch. 2.2-4), experiment
# time-to-capture (Sec. 6.5.2), experiment sensors (Ch. 8), cricket-sim and check-hw (Ch. 7).
SUBCOMMAND_MODULES = ("experiments_early", "experiment_ttc", "experiment_sensors", "hw_tools",
                      "certs", "recording_cli")


def _log_level(argv: list[str]) -> list[str]:
    """Take `--log-level LEVEL` (or `=LEVEL`) out of argv wherever it stands (before `--`),
    make it this process's and its children's level (services/logs); argv without it."""
    from .logs import set_level

    rest, k = [], 0
    while k < len(argv):
        a = argv[k]
        if a == "--":
            rest.extend(argv[k:])
            break
        if a == "--log-level" or a.startswith("--log-level="):
            if "=" in a:
                value = a.split("=", 1)[1]
            elif k + 1 < len(argv):
                value, k = argv[k + 1], k + 1
            else:
                raise UsageError("--log-level needs a level: " + ", ".join(LEVELS))
            if value.upper() not in LEVELS:
                raise UsageError(f"--log-level {value!r} is not one of {', '.join(LEVELS)}")
            set_level(value)
        else:
            rest.append(a)
        k += 1
    return rest


def main(argv: list[str] | None = None) -> int:
    try:
        return _main(list(sys.argv[1:] if argv is None else argv))
    except SystemExit as exc:  # --help, --version: argparse's exit, as a return code
        return exc.code if isinstance(exc.code, int) else 0


def _main(argv: list[str]) -> int:
    from .logs import console

    try:
        argv = _log_level(argv)
    except UsageError as exc:
        print(f"swerve: error: {exc}", file=sys.stderr)
        return 2
    console()
    for module in SUBCOMMAND_MODULES:
        if (code := importlib.import_module(f"{__package__}.{module}").dispatch(argv)) is not None:
            return code
    parser = _build()
    try:
        args = parser.parse_args(argv)
        if args.cmd is None or (args.cmd == "solve" and args.what is None):
            raise UsageError("missing command; try `swerve --help`")
        if args.cmd == "experiment" and args.experiment is None:
            raise UsageError("missing experiment name; try `swerve experiment --help`")
        if args.cmd == "solve":
            summary = _solve(args)
            if args.repeat > 1:
                print(json.dumps(summary))
            else:
                print(f"wrote {args.out} ({summary['nodes_touched']} nodes touched, "
                      f"{summary['median_s']:.3f} s)")
        elif args.cmd == "run":
            return _run(args)
        elif args.cmd == "experiment":
            from ..sim.leftturn.experiment import run as run_experiment
            from .failsafe import fresh_out
            if args.no_guard and args.clearance is not None:
                raise UsageError("--clearance and --no-guard exclude each other")
            if args.omega not in ("road", "lane"):
                raise UsageError(f"--omega {args.omega!r}: one of road, lane")
            if args.row2 not in ("printed", "difference"):
                raise UsageError(f"--row2 {args.row2!r}: one of printed, difference")
            fresh_out(args.out)
            from .progress import progress
            with progress(args.samples, "left-turn-region", "starts") as bar:
                res = run_experiment(args.samples, args.seed, args.out, progress=bar.callback,
                                     turn=args.turn, guard=not args.no_guard,
                                     clearance=args.clearance, omega=args.omega,
                                     row2=args.row2)
            lo, hi = res["ci95"]
            print(f"success_fraction={res['success_fraction']:.3f} (95% CI {lo:.3f}-{hi:.3f}, "
                  f"n={res['samples']}) -> {args.out / 'region.json'}")
            return 0
        elif args.cmd == "launch":
            from .graph_loader import load_graph
            from .launcher import launch
            if not 0 < args.ready_timeout <= 86400:
                raise UsageError(f"--ready-timeout {args.ready_timeout:g} is out of range "
                                 f"(0, 86400] s")
            g = load_graph(find_graph(args.graph))
            return launch(g, args.machine, args.out, ready_timeout=args.ready_timeout,
                          node=args.node, secure=args.secure,
                          sidecars=sidecars(args), figures=args.figures)[0]
        elif args.cmd == "service":
            from .service import run_service
            if args.config is None:
                if args.name != "irobot" or not (args.port and args.model):
                    raise UsageError("--config is required (irobot: or --port and --model)")
                from ..common.endpoints import check_endpoint
                for e in args.connect:
                    check_endpoint(e, "--connect")
                if args.out.exists() and not args.out.is_dir():
                    raise UsageError(f"--out {args.out} is not a folder")
                try:
                    args.out.mkdir(parents=True, exist_ok=True)
                except OSError as exc:
                    raise UsageError(f"--out {args.out}: {exc.strerror}") from None
                cfg = {"game": args.game, "out": str(args.out),
                       "bus": {"mode": "peer", "connect": args.connect},
                       "params": {"port": args.port, "model": args.model, "robot": args.robot}}
                args.config = args.out / f"irobot-{args.robot}.config.json"
                args.config.write_text(json.dumps(cfg))
            if not args.config.is_file():
                raise UsageError(f"no such config file: {args.config}")
            return run_service(args.name, str(args.config))
        elif args.cmd == "stop":
            from .estop import NoGame, send, target
            bus_cfg, game = target(args.run, args.connect, args.game, args.secure)
            try:
                res = send(bus_cfg, game, args.reason)
            except NoGame as exc:
                print(f"swerve: error: {exc}", file=sys.stderr)
                return 4
            for g in res["games"]:
                end = res["ended"].get(g)
                print(f"estop sent to game {g}: " + (f"ended ({end.get('reason') or end})"
                                                      if end is not None else
                                                      "no end event within 2 s"))
            return 0
        elif args.cmd == "robot-sim":
            return _robot_sim(args)
        elif args.cmd == "plot":
            from .plots import plot_npz

            if not args.file.is_file():
                raise UsageError(f"no such file: {args.file}")
            out_file(args.out, "--out", ".png")
            try:
                out = plot_npz(args.file, args.out)
            except Exception as exc:  # whatever numpy/matplotlib make of a foreign file
                raise UsageError(f"{args.file} is not a swerve .npz "
                                 f"({type(exc).__name__}: {str(exc)[:80]})") from None
            print(f"wrote {out}")
        return 0
    except (UsageError, SwerveError) as exc:
        print(f"swerve: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
