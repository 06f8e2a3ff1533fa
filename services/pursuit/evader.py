"""The evader (Sec. 6.3.3): V* by FMSL at start, refined near the capture disc (value_cache;
cached on disk by its parameters), then the worst-case heading of Eq. 6.20 from each true
state."""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np

from ...common import messages as M
from ...common.pursuit.feedback import evader_heading
from ...common.pursuit.game import Game
from ...common.grid import Controls, Grid
from ..bus import Bus
from ..runtime import write_stats
from .value_cache import cached_value


def run(cfg: dict, stop: threading.Event) -> int:
    p = cfg["params"]
    game = Game(p["vp"], p["ve"], p["r"], p["l"])
    grid = Grid(int(p["evader_grid"]), float(p["bound"]))
    controls = Controls()
    vf = cached_value(game, grid, controls, Path(p["cache"]).expanduser())
    evader_heading(np.array([2.0, 0.0]), vf, game, controls)  # warm-up
    bus = Bus("evader", cfg["game"], cfg["bus"], announce=False)

    def on_truth(m: M.PlantTruth) -> None:
        d = evader_heading(np.array([m.x1, m.x2]), vf, game, controls)
        bus.publish("d", lambda h: M.EvaderControl(h, m.t, float(d)))

    def on_event(m: M.GameEvent) -> None:
        if m.kind == "end":
            stop.set()
    bus.subscribe("truth", on_truth)
    bus.subscribe("event", on_event)
    bus.announce()  # alive once it hears what it reads (the launcher then starts)
    try:
        while not stop.wait(0.1):
            pass
        write_stats(cfg["out"], "evader", {"messages": bus.stats_dict(),
                                           "latency_ms": bus.latency_summary()})
        return 0
    finally:
        bus.close()

