"""The manual e-stop (issue 17 item 8): `swerve stop [--run DIR | --connect ENDPOINT]` puts a
GameEvent `end` {"by": "estop", "reason"} on swerve/<game>/**/estop (every subscriber of the game, scoped or not); the
launcher of each machine that hears it stops every robot it drives at once -- straight to the
robot's port (hw.oi_robot.stop_robot), again over the next 0.5 s in case an agent's last drive
command was still under way -- and the referee ends the game with the reason. Who may publish
on `estop` is the access control's job (the networked-deployment issue)."""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path

from ..common import messages as M
from ..common.endpoints import check_endpoint
from ..common.errors import SwerveError

REPEAT_S = (0.0, 0.1, 0.25, 0.5)  # the stops after an e-stop (the first one at once)


class StopError(SwerveError, ValueError):
    pass


class NoGame(SwerveError, RuntimeError):
    """Nothing of the game answered: exit 4 (peers never ready)."""


def target(run: Path | None, connect: str | None, game: str | None,
           secure: Path | None = None) -> tuple[dict, str]:
    """(bus config, game key part) of `swerve stop`'s arguments, checked before any session.
    A secure game is joined as the `operator` (its access control lets it put the e-stop):
    with --run from the folder bus.json names, with --connect from --secure DIR."""
    if (run is None) == (connect is None):
        raise StopError("give exactly one of --run DIR and --connect ENDPOINT")
    if run is not None:
        if not run.is_dir():
            raise StopError(f"--run {run} is not a run folder")
        try:
            bus = json.loads((run / "bus.json").read_text())
            cfg, gid = dict(bus["bus"]), str(bus["game"])
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise StopError(f"--run {run}: no readable bus.json ({type(exc).__name__}); "
                            f"is it a `swerve run` folder?") from None
        if secure is not None:
            cfg["tls"] = {"dir": str(secure.resolve())}
        if "tls" in cfg:
            cfg["tls"] = {**cfg["tls"], "identity": "operator"}
            _check_credentials(Path(cfg["tls"]["dir"]))
        return cfg, game or gid
    check_endpoint(connect, "--connect")
    cfg = {"mode": "client", "connect": [connect]}
    if connect.startswith("tls/") and secure is None:
        raise StopError(f"--connect {connect} is a tls/ endpoint: give --secure DIR")
    if secure is not None:
        if game is None:  # the operator may ask only its own game's liveliness
            raise StopError("--secure with --connect needs --game ID")
        _check_credentials(secure)
        cfg["tls"] = {"dir": str(secure.resolve()), "identity": "operator"}
    return cfg, game or "*"


def _check_credentials(folder: Path) -> None:
    for f in ("ca.pem", "operator.pem", "operator.key"):
        if not (folder / f).is_file():
            raise StopError(f"--secure {folder}: lacks {f} (swerve certs makes it)")


def send(bus_cfg: dict, game: str, reason: str, wait_s: float = 2.0) -> dict:
    """Publish the e-stop and wait (at most `wait_s`) for the game's `end` event; returns
    {"games": [...], "ended": {game: detail}}. NoGame when no service of it is alive."""
    import zenoh

    from .bus import TOPICS, session_config

    try:
        s = zenoh.open(session_config(**bus_cfg))
    except Exception as exc:
        raise NoGame(f"cannot reach {', '.join(bus_cfg.get('connect', []))}: "
                     f"{str(exc).splitlines()[0] if str(exc) else exc}") from None
    try:
        alive = s.liveliness().get(f"swerve/{game}/**/alive/*", timeout=1.0)
        games = sorted({str(r.ok.key_expr).split("/")[1] for r in alive if r.ok})
        if not games:
            raise NoGame(f"no live service of game {game!r} answered")
        ended: dict = {}
        done = threading.Event()

        def on_end(sample) -> None:
            try:
                m = M.decode(sample.payload.to_bytes(), M.GameEvent)
            except SwerveError:
                return
            if m.kind == "end":
                ended[str(sample.key_expr).split("/")[1]] = m.detail
                if set(ended) >= set(games):
                    done.set()
        sub = s.declare_subscriber(f"swerve/{game}/event", on_end)
        _, cc, prio, express = TOPICS["estop"]
        for k, g in enumerate(games):
            # kind "end" (the schema's kinds are fixed): on the estop topic it means stop now
            msg = M.GameEvent(M.stamp("estop", k + 1), "end", {"by": "estop", "reason": reason})
            s.put(f"swerve/{g}/**/estop", M.encode(msg), congestion_control=cc, priority=prio,
                  express=express)
        done.wait(wait_s)
        sub.undeclare()
        return {"games": games, "ended": ended}
    finally:
        s.close()


def stop_robots_now(stops: list) -> None:
    """Call every robot stop at once and again at REPEAT_S (a thread; returns at once)."""
    def run() -> None:
        t0 = time.monotonic()
        for at in REPEAT_S:
            time.sleep(max(0.0, t0 + at - time.monotonic()))
            for stop in stops:
                stop()
    threading.Thread(target=run, name="estop", daemon=True).start()
