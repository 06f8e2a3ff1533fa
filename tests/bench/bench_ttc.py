"""Issue 11: the cost of the time-to-capture Monte Carlo (sim/pursuit_ttc), in one process.

- the lockstep batch (Batch: games as arrays, the numba kernels of sim/pursuit_ttc_kernels, the
  services' filterpy estimator) on GAMES games x 4 cases: games/s with an empty partition memo
  (as a run's first chunk) and with a full one (steady state), and one lane-tick split into
  evader (Eq. 6.20 on V*, with case i's Eq. 5.3 from the same candidates) / estimator (KF +
  Eq. 6.21 + average) / update (memo under the v_hat quantum, partitions computed on a miss,
  the latency model) / law (switched law) / plant (RK4 + capture check);
- per case alone (full memo);
- the per-game Python path (Player: the services' functions, one call per tick) on a sample of
  the same games, with its split, the batch's speed-up over it in the same run, and how many
  capture times are equal (they must all be);
- the numba kernels' first call (JIT: a cache load, or a compile after a source change) apart.

    python tests/bench/bench_ttc.py [GAMES] [GRID] [EVADER_GRID] [REF_GAMES]   (200 51 101 6)

Latency `model` (the cached table, as the default command). Writes tests/bench/out/ttc.json;
prints the load average: absolute times scale with it.
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

from swerve.common.grid import Controls, Grid
from swerve.common.pursuit.game import Game
from swerve.services.experiment_ttc import _latency_model
from swerve.services.pursuit.value_cache import cached_value
from swerve.sim import pursuit_ttc as T

OUT = Path(__file__).parent / "out"
CACHE = Path("~/.cache/swerve").expanduser()
PARTS = ("evader", "estimator", "update", "law", "plant")


def _split(player: T.Player, wall: float) -> dict:
    ticks = max(1, player.ticks)
    return {"lane_ticks": player.ticks, "us_per_lane_tick": 1e6 * wall / ticks,
            **{f"{k}_us": 1e6 * player.timing[k] / ticks for k in PARTS}}


def _reset(player: T.Player) -> None:
    player.timing = {k: 0.0 for k in player.timing}
    player.ticks = 0


def main() -> int:
    games = int(sys.argv[1]) if len(sys.argv) > 1 else 200
    grid = int(sys.argv[2]) if len(sys.argv) > 2 else 51
    egrid = int(sys.argv[3]) if len(sys.argv) > 3 else 101
    ref_games = int(sys.argv[4]) if len(sys.argv) > 4 else 6
    load0 = os.getloadavg()[0]
    vf = cached_value(Game(), Grid(egrid, 10.0), Controls(), CACHE)
    p = T.TTCParams(grid=grid, evader_grid=egrid)
    p = T.replace_latency(p, "model", _latency_model(p, CACHE))
    ks = list(range(games))

    t0 = time.perf_counter()
    warm = T.Batch(T.Player(p, vf))
    warm.play([10_000], ("i", "ii"))  # the kernels' first calls: JIT cache load (or compile)
    first_call_s = time.perf_counter() - t0

    res: dict = {"games": games, "grid": grid, "evader_grid": egrid, "cpus": os.cpu_count(),
                 "first_call_s": first_call_s}
    pl = T.Player(p, vf)
    batch = T.Batch(pl)
    for label in ("batch_empty_memo", "batch_full_memo"):
        _reset(pl)
        t = time.perf_counter()
        out = batch.play(ks, T.CASES, timed=True)
        wall = time.perf_counter() - t
        res[label] = {"games_per_s": games / wall, "wall_s": wall,
                      "partitions_computed": pl.source.computed, **_split(pl, wall)}
    res["per_case"] = {}
    for c in T.CASES:
        _reset(pl)
        t = time.perf_counter()
        batch.play(ks, (c,), timed=True)
        wall = time.perf_counter() - t
        res["per_case"][c] = {"games_per_s": games / wall, **_split(pl, wall)}
    # the per-game Python path on the services' functions (its memo already full, as the batch's)
    _reset(pl)
    same = 0
    t = time.perf_counter()
    for k in ks[:ref_games]:
        for c in T.CASES:
            same += pl.play(k, c, timed=True) == out[k][c]
    wall = time.perf_counter() - t
    res["player"] = {"games": ref_games, "games_per_s": ref_games / wall, **_split(pl, wall)}
    res["speedup_batch_vs_player"] = (res["batch_full_memo"]["games_per_s"]
                                      / res["player"]["games_per_s"])
    res["same_capture_time_batch_vs_player"] = f"{same} of {4 * ref_games}"
    res["load_avg_1min"] = [load0, os.getloadavg()[0]]
    OUT.mkdir(exist_ok=True)
    (OUT / "ttc.json").write_text(json.dumps(res, indent=1))

    print(f"load {load0:.1f} -> {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; {games} games "
          f"x 4 cases, grid {grid}, V* grid {egrid}; kernels' first call {first_call_s:.2f} s")
    print(f"{'path':<22} {'games/s':>8} {'us/lane-tick':>12} " + " ".join(f"{k:>9}" for k in PARTS))
    rows = [("batch, empty memo", res["batch_empty_memo"]), ("batch, full memo", res["batch_full_memo"])]
    rows += [(f"batch, case {c} alone", r) for c, r in res["per_case"].items()]
    rows += [(f"player ({ref_games} games)", res["player"])]
    for name, r in rows:
        print(f"{name:<22} {r['games_per_s']:8.2f} {r['us_per_lane_tick']:12.1f} "
              + " ".join(f"{r[k + '_us']:9.1f}" for k in PARTS))
    print(f"batch / player: {res['speedup_batch_vs_player']:.1f}x; same capture time: "
          f"{res['same_capture_time_batch_vs_player']}; partitions computed (empty memo run): "
          f"{res['batch_empty_memo']['partitions_computed']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
