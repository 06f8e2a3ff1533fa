"""`swerve topics` and `swerve echo TOPIC` (issue 15 item 2): what a running game has on its bus,
like `ros2 topic list` / `ros2 topic echo`. Both join the game as a Zenoh client of its router
(by endpoint, or by a `swerve run` folder's bus.json) and only listen; a secure game (`tls/`,
mutual TLS + the graph's access control) as the `monitor` identity (`--secure DIR`), which the
list lets read everything and put nothing.

topics: every topic heard within `--duration` seconds, its message type, rate, count, and its
publishers (the senders in the messages' headers), each marked alive or not by the game's
liveliness tokens (`swerve/<game>/**/alive/<name>`, what every service declares).
echo: each message of the topic decoded (common/msgjson), one JSON object per line."""

from __future__ import annotations

import json
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from ..common import messages as M
from ..common.endpoints import check_endpoint
from ..common.errors import MessageError, SwerveError
from ..common.msgjson import to_json


class TargetError(SwerveError, ValueError):
    """No game to join: a bad --run / --connect / --game (exit 2)."""


class NoLiveGame(TargetError):
    """Nothing of the game answered (exit 4, as `swerve stop`)."""


def target(run: Path | None, connect: str | None, secure: str | Path | None = None,
           game: str | None = None) -> tuple[dict, str | None]:
    """(bus config, game id or None) from --run DIR or --connect ENDPOINT, checked before any
    session is opened. A secure game (a `tls/` endpoint, or a run whose bus.json names TLS)
    is joined as the monitor with the credentials of `secure` (default: the run's folder);
    `--connect` with `secure` needs the `game` (the monitor may query only its game)."""
    from ..common.access import MONITOR
    from .security import check_monitor, monitor_bus

    if (run is None) == (connect is None):
        raise TargetError("give exactly one of --run DIR and --connect ENDPOINT")
    if game is not None and (not game or set(game) & set("*$?#/ ")):
        raise TargetError(f"--game {game!r} is not a game id (one key chunk: no / * $ ? #)")
    d = None if secure is None else check_monitor(secure)
    if run is not None:
        try:
            bus = json.loads((Path(run) / "bus.json").read_text())
            cfg, run_game = dict(bus["bus"]), str(bus["game"])
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise TargetError(f"--run {run}: no readable bus.json ({type(exc).__name__}); "
                              f"is it a `swerve run` folder?") from None
        tls = cfg.get("tls")
        if d is not None:
            if tls is None:
                raise TargetError(f"--secure {secure}: the game of --run {run} is not secure "
                                  f"(its bus.json names no TLS)")
            cfg["tls"] = {"dir": str(d), "identity": MONITOR}
        elif tls is not None:
            if not isinstance(tls, dict) or not isinstance(tls.get("dir"), str):
                raise TargetError(f"--run {run}: bus.json's tls is not {{\"dir\": FOLDER, ...}}")
            cfg["tls"] = {"dir": str(check_monitor(tls["dir"], f"--run {run}: bus.json's tls.dir")),
                          "identity": MONITOR}
        return cfg, run_game
    check_endpoint(connect, "--connect")
    tls_endpoint = connect.startswith("tls/")
    if tls_endpoint and d is None:
        raise TargetError(f"--connect {connect} is a tls/ endpoint: give --secure DIR (the "
                          f"game's `swerve certs` folder with the monitor's credentials)")
    if d is not None and not tls_endpoint:
        raise TargetError(f"--secure needs a tls/ endpoint (--connect {connect})")
    if d is not None and game is None:
        raise TargetError("--connect with --secure needs --game ID (the monitor may query "
                          "only its game's liveliness)")
    return monitor_bus([connect], d), game


def open_session(bus_cfg: dict):
    import zenoh

    from .bus import session_config
    try:
        return zenoh.open(session_config(**bus_cfg))
    except Exception as exc:  # zenoh's own ZError
        why = str(exc).splitlines()[0] if str(exc) else str(exc)
        refused = (f" (no router there, or it refused the {bus_cfg['tls']['identity']}'s "
                   f"certificate: another CA?)" if bus_cfg.get("tls") else "")
        raise NoLiveGame(f"cannot reach {', '.join(bus_cfg.get('connect', []))}: "
                         f"{why}{refused}") from None


def alive(session, game: str, timeout: float = 1.0) -> list[str]:
    """The live services of a game, scoped ones as "robot/evader/irobot"."""
    prefix = f"swerve/{game}/"
    out = set()
    for r in session.liveliness().get(f"{prefix}**/alive/*", timeout=timeout):
        if r.ok:
            scope, _, svc = str(r.ok.key_expr)[len(prefix):].rpartition("alive/")
            out.add(scope + svc)
    return sorted(out)


def pick_game(session, game: str | None) -> str:
    """The game to join: `game` if it has a live service, else the one live game. (A named
    game is asked for its own tokens only: that is all a secure router lets the monitor
    query.)"""
    games = sorted({str(r.ok.key_expr).split("/")[1] for r in session.liveliness().get(
        "swerve/**/alive/*" if game is None else f"swerve/{game}/**/alive/*", timeout=1.0)
        if r.ok})
    if game is not None:
        if game not in games:
            raise NoLiveGame(f"no live service of game {game!r} answered"
                              + (f" (live: {', '.join(games)})" if games else ""))
        return game
    if len(games) != 1:
        raise (NoLiveGame if not games else TargetError)(
            "no live game answered" if not games else
                          f"{len(games)} games are live ({', '.join(games)}): pick one with "
                          f"--game")
    return games[0]


def topic_qos(topic: str) -> tuple:
    """(type, congestion control, priority, express) of a topic as the bus has it (its last
    part names it); a node's final counts on `<scope>stats/<name>` are GameEvents like
    `event`. KeyError for a topic the bus does not know."""
    from .bus import Bus
    try:
        return Bus.qos(topic)
    except KeyError:
        parts = topic.split("/")
        if len(parts) >= 2 and parts[-2] == "stats":
            return Bus.qos("event")
        raise


def topic_type(topic: str) -> type:
    return topic_qos(topic)[0]


def decode_sample(prefix: str, sample):
    """(topic, message) of a sample, MessageError when it does not decode."""
    key = str(sample.key_expr)
    topic = key[len(prefix):] if key.startswith(prefix) else key
    try:
        typ = topic_type(topic)
    except KeyError:
        raise MessageError(f"unknown topic {topic!r}") from None
    return topic, M.decode(sample.payload.to_bytes(), typ)


@dataclass
class TopicInfo:
    type_name: str = ""
    n: int = 0
    rejected: int = 0
    first: float = 0.0
    last: float = 0.0
    senders: set = field(default_factory=set)


def topics(bus_cfg: dict, game: str | None, duration: float) -> dict:
    """Listen for `duration` s: {"game", "alive": [...], "topics": {topic: {type, n, rate_hz,
    rejected, publishers: [{name, alive}]}}}."""
    s = open_session(bus_cfg)
    try:
        game = pick_game(s, game)
        prefix = f"swerve/{game}/"
        info: dict[str, TopicInfo] = {}
        lock = threading.Lock()

        def on_sample(sample) -> None:
            now = time.monotonic()
            try:
                topic, msg = decode_sample(prefix, sample)
            except MessageError:
                with lock:
                    k = str(sample.key_expr)[len(prefix):]
                    info.setdefault(k, TopicInfo()).rejected += 1
                return
            with lock:
                t = info.setdefault(topic, TopicInfo(first=now))
                t.type_name = type(msg).__name__
                t.n += 1
                t.first = t.first or now
                t.last = now
                t.senders.add(msg.hdr.sender)
        sub = s.declare_subscriber(f"{prefix}**", on_sample)
        t0 = time.monotonic()
        time.sleep(duration)
        sub.undeclare()
        elapsed = time.monotonic() - t0
        live = alive(s, game)
        live_names = {a.rsplit("/", 1)[-1] for a in live} | set(live)
        with lock:
            out = {}
            for topic, t in sorted(info.items()):
                out[topic] = {"type": t.type_name, "n": t.n, "rejected": t.rejected,
                              "rate_hz": round(t.n / elapsed, 2),
                              "publishers": [{"name": p, "alive": p in live_names}
                                             for p in sorted(t.senders)]}
        return {"game": game, "alive": live, "seconds": round(elapsed, 2), "topics": out}
    finally:
        s.close()


def print_topics(res: dict, out=sys.stdout) -> None:
    print(f"game {res['game']}: {len(res['topics'])} topics in {res['seconds']} s; alive: "
          f"{', '.join(res['alive']) or '-'}", file=out)
    width = max([len(t) for t in res["topics"]] + [5])
    for topic, t in res["topics"].items():
        pubs = ", ".join(p["name"] + ("" if p["alive"] else " (gone)") for p in t["publishers"])
        print(f"{topic:<{width}}  {t['type'] or '-':<17} {t['rate_hz']:8.2f} Hz  {t['n']:6d}  "
              f"{pubs}" + (f"  rejected {t['rejected']}" if t["rejected"] else ""), file=out)


def echo(bus_cfg: dict, game: str | None, topic: str, stop: threading.Event,
         count: int | None = None, duration: float | None = None, out=sys.stdout) -> int:
    """Print each message of `topic` (a key expression below the game: `truth`,
    `robot/*/drive`, `**`) as one JSON object per line; returns how many were printed."""
    s = open_session(bus_cfg)
    try:
        game = pick_game(s, game)
        prefix = f"swerve/{game}/"
        lock = threading.Lock()
        printed = [0]

        def on_sample(sample) -> None:
            try:
                t, msg = decode_sample(prefix, sample)
            except MessageError as exc:
                print(f"swerve: warning: {exc}", file=sys.stderr)
                return
            line = json.dumps({"topic": t, "type": type(msg).__name__, **to_json(msg)})
            with lock:
                if count is not None and printed[0] >= count:
                    return
                print(line, file=out, flush=True)
                printed[0] += 1
                if count is not None and printed[0] >= count:
                    stop.set()
        try:
            sub = s.declare_subscriber(prefix + topic, on_sample)
        except Exception as exc:
            raise TargetError(f"not a topic expression: {topic!r} "
                              f"({str(exc).splitlines()[0][:80]})") from None
        end = None if duration is None else time.monotonic() + duration
        while not stop.wait(0.1):
            if end is not None and time.monotonic() >= end:
                break
        sub.undeclare()
        return printed[0]
    finally:
        s.close()
