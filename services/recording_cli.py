"""The bus tools' commands (issue 15 items 1-5), each with its own parser:

  swerve record FILE.mcap (--run DIR | --connect ENDPOINT) [--game ID] [--secure DIR] [--until end|signal] [--duration S]
  swerve topics (--run DIR | --connect ENDPOINT) [--game ID] [--secure DIR] [--duration S] [--json]
  swerve echo TOPIC (--run DIR | --connect ENDPOINT) [--game ID] [--secure DIR] [--count N] [--duration S]
  swerve replay FILE.mcap (--connect ENDPOINT | --listen ENDPOINT) [--game ID] [--speed K] [--topics T ...] [--wait-for NAME ...]
  swerve report FILE.mcap --out DIR
  swerve foxglove (--run DIR | --connect ENDPOINT) [--game ID] [--secure DIR] [--port P] [--until end|signal]

and the `--record FILE.mcap` / `--foxglove [PORT]` options of `swerve run` and `swerve launch`
(add_launch_options, sidecars). `--secure DIR` joins a secure game as the `monitor` identity
(services/topics.target); replay publishes, so it plays into plain games only. Bad input: one
line on stderr, exit 2, before any work."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .usage import OneLineParser as _Parser
from .usage import UsageError, check_out, command_line, interval, number, one_line, out_file

COMMANDS = ("record", "topics", "echo", "replay", "report", "foxglove")
EXIT_INTERRUPTED = 130


def _positive(hi: float):
    """An argparse type: a number in (0, hi]."""
    return number(float, "{text!r} is not a number",
                  (interval(0, hi, lo_open=True), f"{{text}} is out of range (0, {hi:g}]"))


def _integer(lo: int, hi: int, note: str = ""):
    """An argparse type: an integer in [lo, hi]."""
    return number(int, "{text!r} is not an integer",
                  (interval(lo, hi), f"{{value}} is out of range [{lo}, {hi}]{note}"))


_port = _integer(0, 65535, " (0: any free port)")
_count = _integer(1, 10**9)


def new_mcap(path: Path, flag: str) -> Path:
    """A recording to write: ends in .mcap, does not exist yet, its folder writable."""
    return out_file(path, flag, ".mcap", new=True)


def add_launch_options(p: argparse.ArgumentParser) -> None:
    """--record and --foxglove on `swerve run` / `swerve launch`."""
    p.add_argument("--record", type=Path, metavar="FILE.mcap",
                   help="record every message of the game into this new MCAP file")
    p.add_argument("--foxglove", type=_port, nargs="?", const=8765, metavar="PORT",
                   help="serve a live Foxglove view on ws://127.0.0.1:PORT (default 8765)")


def sidecars(args):
    """The Sidecars of parsed --record / --foxglove (checked: exit 2 before any work)."""
    from .sidecars import Sidecars

    if args.record is not None:
        new_mcap(args.record, "--record")
    return Sidecars(record=args.record.absolute() if args.record else None,
                    foxglove=args.foxglove)


def _target_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--run", type=Path, help="a `swerve run` folder (its bus.json)")
    p.add_argument("--connect", help="a Zenoh endpoint of the game's router, tcp/HOST:PORT "
                   "(tls/HOST:PORT with --secure)")
    p.add_argument("--game", help="the game id (default: the run's, or the one live game)")
    p.add_argument("--secure", type=Path, metavar="DIR",
                   help="a secure game's `swerve certs` folder: join as the monitor (its "
                        "ca.pem, monitor.pem, monitor.key; default for --run: its bus.json's)")


def _build() -> argparse.ArgumentParser:
    ap = _Parser(prog="swerve")
    sub = ap.add_subparsers(dest="cmd", parser_class=_Parser)
    rec = sub.add_parser("record", help="record a running game into an MCAP file")
    rec.add_argument("file", type=Path, metavar="FILE.mcap", help="the new recording")
    _target_args(rec)
    rec.add_argument("--until", choices=("end", "signal"), default="end",
                     help="end: stop 1 s after the game's end event; signal: only on "
                          "SIGINT/SIGTERM")
    rec.add_argument("--duration", type=_positive(86400.0), help="stop after S seconds")
    top = sub.add_parser("topics", help="the live topics of a game: rates, publishers")
    _target_args(top)
    top.add_argument("--duration", type=_positive(600.0), default=2.0,
                     help="seconds to listen")
    top.add_argument("--json", action="store_true", help="one JSON object instead of a table")
    ech = sub.add_parser("echo", help="print a topic's messages, one JSON object per line")
    ech.add_argument("topic", help="a topic below the game: truth, robot/evader/drive, ...")
    _target_args(ech)
    ech.add_argument("--count", type=_count, help="stop after N messages")
    ech.add_argument("--duration", type=_positive(86400.0), help="stop after S seconds")
    rep = sub.add_parser("replay", help="republish a recording at its recorded pace")
    rep.add_argument("file", type=Path, metavar="FILE.mcap", help="a recording")
    rep.add_argument("--connect", help="publish through this router (tcp/HOST:PORT)")
    rep.add_argument("--listen", help="be the router, listening here (tcp/HOST:PORT)")
    rep.add_argument("--game", help="the game id to publish under (default: the recorded one)")
    rep.add_argument("--speed", type=_positive(1000.0), default=1.0,
                     help="K times the recorded pace")
    rep.add_argument("--topics", nargs="+", metavar="TOPIC",
                     help="only these topics (fnmatch patterns; default all)")
    rep.add_argument("--wait-for", nargs="+", default=[], metavar="NAME",
                     help="start once these services of the game are alive")
    rep.add_argument("--wait-s", type=_positive(3600.0), default=300.0,
                     help="longest wait for --wait-for")
    rpt = sub.add_parser("report", help="latency/jitter report and timing picture of a "
                         "recording")
    rpt.add_argument("file", type=Path, metavar="FILE.mcap", help="a recording")
    rpt.add_argument("--out", type=Path, required=True,
                     help="new or empty folder for report.json and timing.png")
    fox = sub.add_parser("foxglove", help="serve a live Foxglove view of a running game")
    _target_args(fox)
    fox.add_argument("--port", type=_port, default=8765, help="WebSocket port (0: any)")
    fox.add_argument("--until", choices=("end", "signal"), default="end",
                     help="end: stop 0.5 s after the game's end event; signal: only on "
                          "SIGINT/SIGTERM")
    return ap


def _stop_event():
    from .failsafe import die_with_parent
    from .runtime import stop_flag

    stop = stop_flag()
    die_with_parent(stop)  # under a launcher: dies with it (a clean close first)
    return stop


def _target(a, resolve: bool = False):
    """(bus config, game) of --run/--connect/--game; `resolve`: the one live game when none
    was named (NoLiveGame: exit 4)."""
    from .topics import open_session, pick_game, target
    cfg, game = target(a.run, a.connect, a.secure, a.game)
    game = a.game or game
    if resolve and game is None:
        s = open_session(cfg)
        try:
            game = pick_game(s, None)
        finally:
            s.close()
    return cfg, game


def _record(a) -> int:
    import time

    from .recording import Recorder

    new_mcap(a.file, "FILE.mcap")
    cfg, game = _target(a, resolve=True)
    stop = _stop_event()
    rec = Recorder(cfg, game, a.file)
    end = None if a.duration is None else time.monotonic() + a.duration
    by_signal = False
    try:
        while True:
            if stop.wait(0.1):
                by_signal = True
                break
            if end is not None and time.monotonic() >= end:
                break
            if a.until == "end" and rec.ended.is_set():
                stop.wait(1.0)  # the last events (stats) after the end
                break
    finally:
        st = rec.close()
    n = sum(c["received"] for c in st["messages"].values())
    print(f"recorded {n} messages on {len(st['messages'])} topics of game {game} -> {a.file}")
    return EXIT_INTERRUPTED if by_signal else 0


def _replay(a) -> int:
    from .recording import read_recording
    from .replay import open_bus, replay, wait_alive

    if (a.connect is None) == (a.listen is None):
        raise UsageError("give exactly one of --connect ENDPOINT and --listen ENDPOINT")
    from ..common.endpoints import check_endpoint
    check_endpoint(a.connect or a.listen, "--connect" if a.connect else "--listen")
    if (a.connect or a.listen).startswith("tls/"):
        raise UsageError(f"{a.connect or a.listen}: swerve replay publishes, and a secure "
                         f"game's list lets only the graph's nodes put; replay into a plain game")
    rec = read_recording(a.file)
    from .replay import select
    select(rec, a.topics)  # an unknown topic is exit 2 before the bus is opened
    game = a.game or rec.game
    stop = _stop_event()
    s = open_bus(a.connect, a.listen)
    try:
        if a.wait_for:
            missing = wait_alive(s, game, a.wait_for, stop, a.wait_s)
            if missing:
                print(f"swerve: error: not alive after {a.wait_s:g} s: {', '.join(missing)}",
                      file=sys.stderr)
                return 4
        res = replay(rec, s, game, a.speed, a.topics, stop)
    finally:
        s.close()
    n = sum(res["published"].values())
    print(f"replayed {n} messages on {len(res['published'])} topics in {res['seconds']} s "
          f"(latest {res['late_ms_max']} ms behind its time) as game {game}")
    return EXIT_INTERRUPTED if stop.is_set() else 0


def _report(a) -> int:
    from .recording import read_recording
    from .recording_report import write_report

    if not a.file.is_file():
        raise UsageError(f"no such recording: {a.file}")
    check_out(a.out)
    rec = read_recording(a.file)
    rep = write_report(rec, a.out)
    e2e = rep["e2e_estimate_to_partition_ms"]
    print(f"{len(rec.messages)} messages{'' if rec.complete else ' (file cut short)'}; e2e "
          f"p50 {e2e['p50'] if e2e['p50'] is None else round(e2e['p50'], 2)} ms -> "
          f"{a.out / 'report.json'}, {a.out / 'timing.png'}")
    return 0


def _foxglove(a) -> int:
    from .live_view import serve

    cfg, game = _target(a, resolve=True)
    stop = _stop_event()
    sent = serve(cfg, game, a.port, stop, until_end=a.until == "end")
    print(f"served {json.dumps(sent, sort_keys=True)}")
    return 0


def _command(a) -> int:
    if a.cmd == "record":
        return _record(a)
    if a.cmd == "topics":
        from .topics import print_topics, topics
        cfg, game = _target(a)
        res = topics(cfg, game, a.duration)
        if a.json:
            print(json.dumps(res))
        else:
            print_topics(res)
        return 0
    if a.cmd == "echo":
        from .topics import echo
        cfg, game = _target(a)
        stop = _stop_event()
        echo(cfg, game, a.topic, stop, a.count, a.duration)
        return EXIT_INTERRUPTED if stop.is_set() and a.count is None else 0
    if a.cmd == "replay":
        return _replay(a)
    if a.cmd == "report":
        return _report(a)
    return _foxglove(a)


def dispatch(argv: list[str] | None) -> int | None:
    """Run one of COMMANDS; None when argv is some other command."""
    if (argv := command_line(argv, COMMANDS)) is None:
        return None

    def command() -> int:
        from .topics import NoLiveGame
        a = _build().parse_args(argv)
        try:
            return _command(a)
        except NoLiveGame as exc:
            print(f"swerve: error: {exc}", file=sys.stderr)
            return 4
    return one_line(command)
