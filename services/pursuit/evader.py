"""The evader (Sec. 6.3.3): V* by FMSL at start, refined near the capture disc (value_cache;
cached on disk by its parameters), then the worst-case heading of Eq. 6.20 from each true
state, carried one period ahead to where the heading will act (the plant's one-tick hold)."""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np

from ...common import messages as M
from ...common.pursuit.feedback import evader_heading
from ...common.pursuit.game import Game
from ...common.grid import Controls, Grid
from ...common.integrate import rk4_hold
from ..bus import Bus
from ..runtime import write_stats
from .value_cache import cached_value


# One RK4 step over dT for the lead: the turn is vp dT / r = 0.2 rad per period, RK4's error
# O((vp dT / r)^5) is ~1e-5 m, far below a cell of V*.
LEAD_RK4_STEPS = 1


def run(cfg: dict, stop: threading.Event) -> int:
    p = cfg["params"]
    game = Game(p["vp"], p["ve"], p["r"], p["l"])
    grid = Grid(int(p["evader_grid"]), float(p["bound"]))
    controls = Controls()
    vf = cached_value(game, grid, controls, Path(p["cache"]).expanduser())
    dyn, dT = game.dynamics(), float(p["dT"])
    evader_heading(np.array([2.0, 0.0]), vf, game, controls)  # warm-up
    bus = Bus("evader", cfg["game"], cfg["bus"], announce=False)

    def on_truth(m: M.PlantTruth) -> None:
        # a d sent on the truth of t_k acts over [t_k+1, t_k+2] (plant.CONTROL_DELAY_TICKS): the
        # heading is chosen at x(t_k+1), the truth carried over the (u, d) the plant holds now.
        # At the truth itself the evader on the refined V* turned one tick late near the disc
        # and was caught in 1.0 s from (2, 0) in 3 of 5 default runs (V*(2, 0) = 6.3 s).
        x_act = rk4_hold(dyn, np.array([m.x1, m.x2]), m.u, m.d, dT, LEAD_RK4_STEPS)
        d = evader_heading(x_act, vf, game, controls)
        bus.publish("d", lambda h: M.EvaderControl(h, m.t, float(d)))

    def on_event(m: M.GameEvent) -> None:
        if m.kind == "end":
            stop.set()
    bus.subscribe("truth", on_truth)
    bus.subscribe("event", on_event)
    try:
        # alive once it hears what it reads (the launcher then starts); inside the try: a
        # failed announce still closes the bus (its callback threads would keep the process)
        bus.announce()
        while not stop.wait(0.1):
            pass
        write_stats(cfg["out"], "evader", {"messages": bus.stats_dict(),
                                           "latency_ms": bus.latency_summary()})
        return 0
    finally:
        bus.close()

