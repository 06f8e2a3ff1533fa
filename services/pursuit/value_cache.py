"""V* of the pursuit game cached on disk by its parameters: the evader needs it at start, and so
does the pursuer under information case (i); solving it takes seconds. V* is
common/hj/nested.solve_hji_refined's: the FMSL (Sec. 5.3) on the grid, with the finer grid near
the capture disc the minimax players need there (issue 10 item 6)."""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import numpy as np

from ...common.pursuit.game import Game
from ...common.grid import Controls, Grid
from ...common.hj.nested import NestedValue, refined_grids, solve_hji_refined
from ...common.hj.solvers import ValueFunction

VERSION = 6  # of the cached file: 6 = the refined (nested) V*, every level's z and V


def cached_value(game: Game, grid: Grid, controls: Controls, cache_dir: Path) -> NestedValue:
    grids = refined_grids(grid)
    key = hashlib.sha1(json.dumps([game.as_dict(), [g.as_dict() for g in grids],
                                   controls.as_dict(), VERSION],
                                  sort_keys=True).encode()).hexdigest()[:16]
    path = cache_dir / f"V_{key}.npz"
    if path.exists():
        data = np.load(path)
        levels = tuple(ValueFunction(g, data[f"V{k}"], 0, 0, "cache", 0.0,
                                     float(data["horizon"]), float(data["lam"]), data[f"z{k}"])
                       for k, g in enumerate(grids))
        return NestedValue(levels, float(data["overlap"]), int(data["rounds"]),
                           float(data["seconds"]), start=str(data["start"]))
    nv = solve_hji_refined(game, grid, controls)
    cache_dir.mkdir(parents=True, exist_ok=True)
    # a file per process: the evader and the case-(i) pursuer may solve the same V* at once
    tmp = path.with_name(f"{path.stem}.{os.getpid()}.tmp.npz")
    arrays = {f"{a}{k}": getattr(vf, a) for k, vf in enumerate(nv.levels) for a in ("V", "z")}
    np.savez(tmp, horizon=nv.coarse.horizon, lam=nv.coarse.lam, overlap=nv.overlap,
             rounds=nv.rounds, seconds=nv.seconds, start=nv.start, **arrays)
    tmp.replace(path)
    return nv
