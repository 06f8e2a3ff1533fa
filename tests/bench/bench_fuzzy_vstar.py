"""V* of Sec. 4.4's game (vp = 2, ve = 1, r = 1, l = 0.15; 3 pursuer controls, 36 evader headings)
on one uniform grid and on nested grids (common/hj/nested): the convergence table of the README's
Ch. 4 section -- V* at the states of sim/games/fuzzy.V_POINTS per grid, the difference to the
finest, wall and CPU time per solve -- and the closed form it is checked against: on the
universal line, the positive x2 axis, V* = (x2 - l) / (vp - ve) (the pursuer drives straight,
the evader flees straight ahead), for l = 0.3 as well, whose capture channel is wide.

Usage: python tests/bench/bench_fuzzy_vstar.py [--quick]   (--quick: the coarser half)
Writes tests/bench/out/fuzzy_vstar.json.
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

from swerve.common.grid import Grid
from swerve.common.pursuit.game import Game
from swerve.sim.games import fuzzy as S

OUT = Path(__file__).parent / "out"

# (label, l, grids coarse to fine); one grid = solve_hji on it alone
CASES = (
    ("uniform dx 0.1", 0.15, (Grid(201, 10.0),)),
    ("nested dx 0.2 / 0.05", 0.15, (Grid(101, 10.0), Grid(101, 2.5))),
    ("nested dx 0.2 / 0.025", 0.15, (Grid(101, 10.0), Grid(201, 2.5))),
    ("nested dx 0.1 / 0.025", 0.15, (Grid(201, 10.0), Grid(201, 2.5))),
    ("nested dx 0.2 / 0.025 / 0.0125", 0.15, (Grid(101, 10.0), Grid(201, 2.5), Grid(201, 1.25))),
    ("nested dx 0.2 / 0.025 / 0.00625", 0.15,
     (Grid(101, 10.0), Grid(201, 2.5), Grid(401, 1.25))),
    ("l = 0.3: uniform dx 0.1", 0.3, (Grid(151, 7.5),)),
    ("l = 0.3: nested dx 0.2 / 0.05", 0.3, (Grid(101, 10.0), Grid(101, 2.5))),
)
QUICK = {0, 1, 2, 6, 7}


def universal_line(game: Game, x2: float) -> float:
    """V* on the positive x2 axis: the distance closes at vp - ve down to l."""
    return (x2 - game.l) / (game.vp - game.ve)


def main() -> None:
    quick = "--quick" in sys.argv[1:]
    rows = []
    for k, (label, l, grids) in enumerate(CASES):
        if quick and k not in QUICK:
            continue
        game = Game(vp=S.GAME.vp, ve=S.GAME.ve, r=S.GAME.r, l=l)
        t0, c0 = time.perf_counter(), time.process_time()
        vf = (S.value_function(game, grids[0]) if len(grids) == 1
              else S.nested_value(game, grids))
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        d = S.describe_v_star(vf, wall)
        row = {"label": label, "l": l, "wall_s": round(wall, 1), "cpu_s": round(cpu, 1),
               "loadavg": open("/proc/loadavg").read().split()[:3], **d,
               "universal_line_0_1": universal_line(game, 1.0)}
        rows.append(row)
        vals = "  ".join(f"{key[5:]}={row[key]:.3f}" for key in row if key.startswith("V_at_"))
        print(f"{label:34s} {vals}  ({wall:.0f} s wall, {cpu:.0f} s CPU, load "
              f"{' '.join(row['loadavg'])})", flush=True)
    # differences to the finest l = 0.15 row
    finest = [r for r in rows if r["l"] == 0.15][-1]
    for r in rows:
        if r["l"] == 0.15:
            r["minus_finest"] = {key: (r[key] - finest[key] if math.isfinite(r[key])
                                       and math.isfinite(finest[key]) else None)
                                 for key in r if key.startswith("V_at_")}
    OUT.mkdir(exist_ok=True)
    (OUT / "fuzzy_vstar.json").write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
