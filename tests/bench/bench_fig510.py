"""Fig. 5.10: partition-update time over gamma = ve/vp in [0, 1) x r in [0.5, 3] (Sec. 5.5.1,
Fig. 5.10a-e), beside the full-HJI FMSL's time on the same cells (Fig. 5.10f), with Isaacs'
curve, for each grid asked for (issue 10 item 5).

vp = 2, l = 0.75 on [-10, 10]^2; the update is the cold update_partition for ve_hat = ve (the
true speed, as in the dissertation's single-update measurement), the HJI is solve_hji. Each
cell is the median of `reps` runs after a warm-up (JIT compile reported apart); the HJI of the
grids above 51 is timed once per cell (its cells take seconds to minutes).

Two averages over the map, and why they differ:
- mean over cells of update/HJI (every cell weighs the same; a cell where the HJI stops at once
  -- the evader escapes, V* = inf almost everywhere -- while the update still grows sigma_2
  gives a ratio far above 1);
- sum(update) / sum(HJI) (the time spent over the whole map; dominated by the slowest HJI
  cells, those near Isaacs' curve where capture takes long);
each also over the capture region only, where Isaacs' condition holds (game.isaacs_capture_
condition: l/r > sqrt(1 - g^2) + g asin(g) - 1; the printed Eq. 5.9 drops the factor g).

    python tests/bench/bench_fig510.py [GRID ...] [--store]     (default 51)

-> tests/bench/out/fig510_<grid>.json and .png (update, HJI and their ratio per cell);
--store also writes the json to tests/data/fig510/ (the committed results the README quotes).
"""

from __future__ import annotations

import json
import os
import statistics
import sys
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.colors import LogNorm  # noqa: E402
import numpy as np  # noqa: E402

from swerve.common.grid import Grid  # noqa: E402
from swerve.common.hj.solvers import solve_hji  # noqa: E402
from swerve.common.pursuit.game import Game, capture_threshold_l, isaacs_capture_condition  # noqa: E402
from swerve.common.pursuit.partition import initial_partition, update_partition  # noqa: E402

OUT = Path(__file__).parent / "out"
STORE = Path(__file__).parents[1] / "data" / "fig510"
VP, L = 2.0, 0.75
GAMMAS = np.linspace(0.0, 0.9, 7)
RADII = np.linspace(0.5, 3.0, 6)


def timed(fn, reps: int):
    ts, res = [], None
    for _ in range(reps):
        t0 = time.perf_counter()
        res = fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts), res


def averages(upd: np.ndarray, hji: np.ndarray, mask: np.ndarray) -> dict:
    return {"mean_of_cell_ratios": float(np.mean(upd[mask] / hji[mask])),
            "ratio_of_sums": float(upd[mask].sum() / hji[mask].sum()),
            "cells": int(mask.sum())}


def run_grid(n: int) -> dict:
    grid = Grid(n, 10.0)
    t0 = time.perf_counter()
    update_partition(Game(VP, 1.0, 1.0, L), 1.0, grid)
    solve_hji(Game(VP, 1.0, 1.0, L), grid)
    compile_s = time.perf_counter() - t0
    shape = (len(RADII), len(GAMMAS))
    upd, hji = np.zeros(shape), np.zeros(shape)
    upd_nodes, hji_nodes = np.zeros(shape, dtype=int), np.zeros(shape, dtype=int)
    capture = np.zeros(shape, dtype=bool)
    for a, r in enumerate(RADII):
        for b, g in enumerate(GAMMAS):
            game = Game(VP, g * VP, float(r), L)
            capture[a, b] = isaacs_capture_condition(game)
            initial_partition(game, grid)  # P0 (Alg. 4) is computed once per game, not per update
            upd[a, b], up = timed(lambda: update_partition(game, game.ve, grid), 3)
            upd_nodes[a, b] = up.nodes_touched
            hji[a, b], vf = timed(lambda: solve_hji(game, grid), 3 if n <= 51 else 1)
            hji_nodes[a, b] = vf.nodes_touched
        print(f"grid {n} r={r:.2f} update ms: " + " ".join(f"{x*1e3:8.2f}" for x in upd[a]) +
              " | HJI ms: " + " ".join(f"{x*1e3:8.1f}" for x in hji[a]) +
              f" | load {os.getloadavg()[0]:.1f}", flush=True)
    every = np.ones(shape, dtype=bool)
    res = {"grid": n, "vp": VP, "l": L, "gammas": GAMMAS.tolist(), "radii": RADII.tolist(),
           "update_s": upd.tolist(), "hji_s": hji.tolist(),
           "update_nodes": upd_nodes.tolist(), "hji_nodes": hji_nodes.tolist(),
           "isaacs_capture": capture.tolist(), "compile_s": compile_s,
           "whole_map": averages(upd, hji, every),
           "capture_region": averages(upd, hji, capture),
           "escape_region": averages(upd, hji, ~capture) if (~capture).any() else None,
           "loadavg_end": os.getloadavg()[0]}
    for k in ("whole_map", "capture_region", "escape_region"):
        v = res[k]
        if v:
            print(f"grid {n} {k:15s} ({v['cells']:2d} cells): mean of update/HJI "
                  f"{v['mean_of_cell_ratios']:.3f}, sum(update)/sum(HJI) {v['ratio_of_sums']:.4f}")
    print(f"grid {n}: first call (JIT compile or cache load) {compile_s:.2f} s", flush=True)
    return res


def picture(res: dict, path: Path) -> None:
    n = res["grid"]
    upd, hji = np.array(res["update_s"]), np.array(res["hji_s"])
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.5), dpi=110)
    gg = np.linspace(0.0, 0.999, 300)
    # Isaacs' curve: capture below it, r < l / (sqrt(1 - g^2) + g asin(g) - 1) (game.py)
    rc = np.array([L / capture_threshold_l(Game(VP, g * VP, 1.0, L)) if g > 0 else np.inf
                   for g in gg])
    panels = ((upd, "partition update (s)", "magma", None),
              (hji, "full HJI FMSL (s)", "magma", None),
              (upd / hji, "update / HJI", "coolwarm", LogNorm(vmin=min(1e-3, (upd / hji).min()),
                                                              vmax=max(10.0, (upd / hji).max()))))
    for ax, (data, title, cmap, norm) in zip(axes, panels):
        im = ax.pcolormesh(res["gammas"], res["radii"], data, shading="nearest", cmap=cmap,
                           norm=norm)
        fig.colorbar(im, ax=ax, label=title)
        ax.plot(gg, rc, "c--", lw=1.5, label="Isaacs' curve (capture below)")
        ax.set_xlim(-0.075, 0.975)
        ax.set_ylim(res["radii"][0] - 0.25, res["radii"][-1] + 0.25)
        ax.set_xlabel("gamma = ve / vp")
        ax.set_ylabel("turn radius r")
        ax.set_title(f"{title}, grid {n}")
        ax.legend(loc="upper left", fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def main() -> int:
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    store = "--store" in sys.argv[1:]
    OUT.mkdir(exist_ok=True)
    for n in [int(a) for a in args] or [51]:
        res = run_grid(n)
        (OUT / f"fig510_{n}.json").write_text(json.dumps(res, indent=1))
        picture(res, OUT / f"fig510_{n}.png")
        if store:
            STORE.mkdir(parents=True, exist_ok=True)
            (STORE / f"fig510_{n}.json").write_text(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
