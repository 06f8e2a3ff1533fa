"""Solve time of Ch. 6's V* at run start (issue 10 item 6): nested.solve_hji_refined (the grid,
and dx 0.1 on |x|_inf <= 5.2 coupled both ways: what services/pursuit/value_cache solves for the
evader, the case-(i) pursuer and the Fig. 6.5 batch) against solve_hji on the grid alone, in the
same run; vp=2, ve=1, r=1, l=0.75 on [-10, 10]^2. Wall and CPU (thread) medians after a warm-up
call per configuration (numba's cache load / compile, reported apart), the Schwarz rounds and the
node evaluations, the load average at start and end.

    python tests/bench/bench_vstar.py [GRID ...] [--repeats N]   (defaults 51 101, 5)

Writes tests/bench/out/vstar.json.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from pathlib import Path

from swerve.common.grid import Controls, Grid
from swerve.common.hj.nested import solve_hji_refined
from swerve.common.hj.solvers import solve_hji
from swerve.common.pursuit.game import Game

OUT = Path(__file__).parent / "out"


def _timed(fn, repeats: int) -> tuple[float, dict, object]:
    t0, c0 = time.perf_counter(), time.thread_time()
    res = fn()  # the first call: numba's cache load (or compile)
    first = {"wall_s": time.perf_counter() - t0, "cpu_s": time.thread_time() - c0}
    walls, cpus = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.thread_time()
        res = fn()
        walls.append(time.perf_counter() - t0)
        cpus.append(time.thread_time() - c0)
    return first, {"wall_median_s": statistics.median(walls), "cpu_median_s":
                   statistics.median(cpus), "wall_min_s": min(walls)}, res


def main() -> int:
    ap = argparse.ArgumentParser(description="solve time of Ch. 6's V* at run start")
    ap.add_argument("grids", type=int, nargs="*", default=[51, 101], help="grid sizes")
    ap.add_argument("--repeats", type=int, default=5, help="timed calls after the warm-up")
    args = ap.parse_args()
    grids, repeats = args.grids, args.repeats
    game, controls = Game(), Controls()
    load0 = os.getloadavg()
    rows = []
    for n in grids:
        g = Grid(n, 10.0)
        for name, fn in (("grid alone (solve_hji)", lambda: solve_hji(game, g, controls)),
                         ("refined (solve_hji_refined)",
                          lambda: solve_hji_refined(game, g, controls))):
            first, med, res = _timed(fn, repeats)
            row = {"grid": n, "solve": name, "first_call": first, **med, "repeats": repeats}
            if hasattr(res, "levels"):
                row.update(rounds=res.rounds, levels=[v.grid.as_dict() for v in res.levels],
                           evaluations=[v.iterations for v in res.levels])
            rows.append(row)
            print(f"grid {n} {name}: wall median {med['wall_median_s']:.3f} s, CPU median "
                  f"{med['cpu_median_s']:.3f} s (first call {first['wall_s']:.2f} s wall)"
                  + (f", {res.rounds} rounds" if hasattr(res, "levels") else ""), flush=True)
    load1 = os.getloadavg()
    print(f"load average {load0[0]:.2f} -> {load1[0]:.2f}")
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "vstar.json").write_text(json.dumps({"rows": rows, "load_start": load0,
                                                "load_end": load1}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
