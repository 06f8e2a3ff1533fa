"""What every service process shares: config loading, a wall-clock pacer, latency summaries,
a stop flag wired to SIGINT/SIGTERM, and the stats file it leaves behind."""

from __future__ import annotations

import json
import logging
import os
import signal
import threading
import time
from pathlib import Path

import numpy as np

from ..common.errors import SwerveError


class ConfigError(SwerveError, ValueError):
    pass


def load_config(path: str | Path) -> dict:
    try:
        cfg = json.loads(Path(path).read_text())
    except (OSError, ValueError) as exc:
        raise ConfigError(f"cannot read config {path}: {exc}") from None
    for key in ("game", "bus", "params", "out"):
        if key not in cfg:
            raise ConfigError(f"config {path} lacks {key!r}")
    return cfg


def stop_flag() -> threading.Event:
    ev = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: ev.set())
    return ev


class Pacer:
    """Ticks at absolute deadlines t0 + k dT (no drift); counts misses, records jitter."""

    def __init__(self, period: float) -> None:
        self.period = period
        self.t0 = time.monotonic()
        self.k = 0
        self.misses = 0
        self.jitter_ms: list[float] = []

    def at(self, fraction: float) -> float:
        """The monotonic time `fraction` of the way through the current period (1.0: the next
        deadline)."""
        return self.t0 + (self.k + fraction) * self.period

    def wait(self, stop: threading.Event) -> bool:
        self.k += 1
        deadline = self.t0 + self.k * self.period
        now = time.monotonic()
        if now > deadline + self.period:
            behind = int((now - deadline) / self.period)
            self.misses += behind
            self.k += behind
            deadline = self.t0 + self.k * self.period
        while True:
            now = time.monotonic()
            if now >= deadline:
                break
            if stop.wait(min(deadline - now, 0.002) if deadline - now > 0.002 else 0):
                return False
            if deadline - time.monotonic() <= 0.002:
                while time.monotonic() < deadline:  # last 2 ms: spin for precision
                    pass
                break
        self.jitter_ms.append((time.monotonic() - deadline) * 1e3)
        return not stop.is_set()


class ScenarioClock:
    """Scenario time for the Ch. 7 services: 0 until the game's start event, then `speedup`
    times the wall-clock seconds since it (the robots drive `speedup` times faster, so every
    distance is the same and every duration shorter). Feed it the `event` topic."""

    def __init__(self, speedup: float = 1.0) -> None:
        self.speedup = speedup
        self.t0: float | None = None
        self.late = False  # joined a game already under way (a restarted service)
        self.ended = threading.Event()
        self.end_detail: dict = {}

    @property
    def started(self) -> bool:
        return self.t0 is not None

    def now(self) -> float:
        return 0.0 if self.t0 is None else self.speedup * (time.monotonic() - self.t0)

    def on_event(self, m) -> None:
        if m.kind == "start" and self.t0 is None:
            # the referee repeats the start with how long ago it was: a service restarted
            # mid-game picks up the game's clock (to the one-way latency) instead of t = 0
            ago = float(m.detail.get("t_game", 0.0)) / self.speedup
            self.t0 = time.monotonic() - ago
            self.late = ago > 0.0
        elif m.kind == "end":
            self.end_detail = dict(m.detail)
            self.ended.set()


def summary(values: list[float]) -> dict:
    if not values:
        return {"p50": None, "p99": None, "max": None, "n": 0}
    a = np.asarray(values, dtype=float)
    return {"p50": float(np.percentile(a, 50)), "p99": float(np.percentile(a, 99)),
            "max": float(a.max()), "n": int(a.size)}


_PRIOR: dict = {}  # name -> what this node's earlier incarnations counted


def write_stats(out: str | Path, name: str, stats: dict) -> None:
    """The node's stats file. A restarted node (incarnation > 1) adds its predecessors'
    counts (services/failsafe.accumulate): a report then counts every incarnation's messages,
    not just the last one's; a node on a router gets `router_outages` (when its link to the
    router expired and came back, services/failsafe.RouterWatch); every node its scheduling
    policy (`sched`). Safe to call repeatedly (periodic writes)."""
    from .failsafe import accumulate, incarnation, router_outages
    from .realtime import policy

    if name not in _PRIOR:  # the first write of this process: the file is a predecessor's
        _PRIOR[name] = read_stats(out, name) if incarnation() > 1 else {}
    outages = router_outages()  # a client of a router: when it lost it (a frozen launcher)
    # sched: the writing thread's scheduling policy (services/realtime: "rr 10" or "other")
    stats = accumulate(_PRIOR[name], {**stats, "incarnation": incarnation(), "sched": policy(),
                                      **({} if outages is None else
                                         {"router_outages": outages})})
    p = Path(out) / f"{name}.json"
    tmp = p.with_suffix(".tmp")
    tmp.write_text(json.dumps(stats, indent=1, default=float))
    tmp.replace(p)


def read_stats(out: str | Path, name: str) -> dict:
    """A service's stats file, {} if it left none (it crashed, or never started)."""
    try:
        return json.loads((Path(out) / f"{name}.json").read_text())
    except (OSError, ValueError):
        return {}


def setup_logging(out: str | Path, name: str) -> logging.Logger:
    """The service's <out>/<name>.log (services/logs: created on the first record), and the
    console when it runs on its own rather than under a launcher."""
    from .failsafe import ENV_PARENT
    from .logs import service_file

    return service_file(out, name, supervised=ENV_PARENT in os.environ)
