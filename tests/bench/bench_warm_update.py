"""Cold vs warm-started partition updates (issue 10 item 7), in the same run.

A sequence of speed estimates like a game's (a rise from a poor start, then noise about ve = 1
shrinking as the filter settles; seeded) is updated cold (update_partition, each from scratch)
and warm (partition.PartitionUpdater: ve-free parts once, the FMSL started from the kept value
of the largest estimate below), each with the fixed-law foot tables (kernels.feet_row, the
default) and with session 4's direct evaluation (solvers.FOOT_TABLES = 0) as the same-run
baseline, the four interleaved call by call so all see the same load. Times are of the whole
call, wall and this thread's CPU (the machine is shared: the wall p99 is mostly the load),
medians and p99 after a warm-up (compile apart); node evaluations per call; the load average
at the start and end of each grid.

    python tests/bench/bench_warm_update.py [GRID ...]     (default 51 201)
-> tests/bench/out/warm_update.json
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from swerve.common.grid import Grid
from swerve.common.hj import solvers
from swerve.common.pursuit.game import Game
from swerve.common.pursuit.partition import PartitionUpdater, update_partition

OUT = Path(__file__).parent / "out"


def estimates(count: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    k = np.arange(count)
    rise = np.minimum(1.0, 0.3 + 0.7 * k / 10)
    noise = 0.05 * np.exp(-k / 60) * rng.standard_normal(count)
    return np.round(rise + noise, 6)


def stats(ms: list[float]) -> dict:
    a = np.asarray(ms)
    return {"median": float(np.median(a)), "p99": float(np.percentile(a, 99)),
            "max": float(a.max()), "n": int(a.size)}


def main() -> int:
    game = Game(2.0, 1.0, 1.0, 0.75)
    rows = []
    for n in [int(a) for a in sys.argv[1:]] or [51, 201]:
        grid = Grid(n, 10.0)
        load0 = os.getloadavg()[0]
        t0 = time.perf_counter()
        update_partition(game, 1.0, grid)
        PartitionUpdater(game, grid).update(1.0)
        first_s = time.perf_counter() - t0
        seq = estimates(200 if n <= 101 else 100)
        variants = {}
        for tables in (1, 0):
            solvers.FOOT_TABLES = tables
            w = PartitionUpdater(game, grid)  # warm-up both paths on another sequence
            for ve in estimates(20, seed=1):
                update_partition(game, ve, grid)
                w.update(ve)
            variants[tables] = PartitionUpdater(game, grid)
        ms = {key: [] for key in VARIANTS}
        cpu = {key: [] for key in VARIANTS}
        evals = {key: [] for key in VARIANTS}
        worst = 0.0
        try:
            for ve in seq:  # interleaved, so all see the same load
                out = {}
                for key in VARIANTS:
                    kind, tables = key.split("/")
                    solvers.FOOT_TABLES = int(tables == "tables")
                    t, c = time.perf_counter(), time.thread_time()
                    up = (update_partition(game, ve, grid) if kind == "cold"
                          else variants[solvers.FOOT_TABLES].update(ve))
                    cpu[key].append((time.thread_time() - c) * 1e3)
                    ms[key].append((time.perf_counter() - t) * 1e3)
                    evals[key].append(up.value.iterations if up.value is not None else 0)
                    out[key] = up
                ref = out["cold/direct"]
                for key, up in out.items():
                    if not np.array_equal(ref.partition.labels, up.partition.labels):
                        raise SystemExit(f"grid {n} ve {ve}: {key} labels differ from cold/direct")
                    if ref.value is not None:
                        f = np.isfinite(ref.value.V)
                        worst = max(worst, float(np.max(np.abs(up.value.V[f] - ref.value.V[f]))))
        finally:
            solvers.FOOT_TABLES = 1
        row = {"grid": n, "first_call_s": first_s, "worst_dV_s": worst,
               "starts": dict(variants[1].counts), "loadavg": [load0, os.getloadavg()[0]]}
        for key in VARIANTS:
            row[key] = {"wall_ms": stats(ms[key]), "cpu_ms": stats(cpu[key]),
                        "evals_median": float(np.median(evals[key]))}
        row["ratio_warm_tables_vs_cold_direct"] = float(
            np.median(np.asarray(ms["cold/direct"]) / np.asarray(ms["warm/tables"])))
        rows.append(row)
        print(f"grid {n}, {len(seq)} estimates, load {load0:.1f}-{row['loadavg'][1]:.1f}, "
              f"max |dV| vs cold/direct {worst:.1e} s, labels identical; warm starts "
              f"{variants[1].counts}", flush=True)
        for key in VARIANTS:
            r = row[key]
            print(f"  {key:13s} wall median {r['wall_ms']['median']:7.2f} p99 "
                  f"{r['wall_ms']['p99']:7.2f} ms | CPU median {r['cpu_ms']['median']:7.2f} p99 "
                  f"{r['cpu_ms']['p99']:7.2f} ms | evaluations median {r['evals_median']:.0f}",
                  flush=True)
    OUT.mkdir(exist_ok=True)
    (OUT / "warm_update.json").write_text(json.dumps(rows, indent=2))
    return 0


VARIANTS = ("cold/direct", "warm/direct", "cold/tables", "warm/tables")


if __name__ == "__main__":
    sys.exit(main())
