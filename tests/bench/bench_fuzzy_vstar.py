"""V* of Sec. 4.4's game (vp = 2, ve = 1, r = 1, l = 0.15; 3 pursuer controls, 36 evader headings)
on one uniform grid and on nested grids (common/hj/nested), with the bilinear and the ENO foot
interpolation (settings.Interp): the convergence table of the README's Ch. 4 section -- V* at the states of sim/games/fuzzy.V_POINTS per grid, the difference to the
finest, wall and CPU time per solve -- and the closed form it is checked against: on the
universal line, the positive x2 axis, V* = (x2 - l) / (vp - ve) (the pursuer drives straight,
the evader flees straight ahead), for l = 0.3 as well, whose capture channel is wide.

Usage: python tests/bench/bench_fuzzy_vstar.py [--quick] [--eno]
(--quick: the cheaper cases; --eno: only the ENO cases, the experiment's)
Writes tests/bench/out/fuzzy_vstar.json.
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

from swerve.common.grid import Grid
from swerve.common.hj.settings import Interp
from swerve.common.pursuit.game import Game
from swerve.sim.games import fuzzy as S

OUT = Path(__file__).parent / "out"

# (label, l, grids coarse to fine, interp); one grid = solve_hji on it alone
B, E = Interp.BILINEAR, Interp.ENO
L1, L2, L3, L4 = Grid(101, 10.0), Grid(201, 2.5), Grid(401, 1.25), Grid(401, 0.625)
CASES = (
    ("uniform dx 0.1", 0.15, (Grid(201, 10.0),), B),
    ("nested dx 0.2 / 0.05", 0.15, (L1, Grid(101, 2.5)), B),
    ("nested dx 0.2 / 0.025", 0.15, (L1, L2), B),
    ("nested dx 0.1 / 0.025", 0.15, (Grid(201, 10.0), L2), B),
    ("nested dx 0.2 / 0.025 / 0.0125", 0.15, (L1, L2, Grid(201, 1.25)), B),
    ("nested dx 0.2 / 0.025 / 0.00625", 0.15, (L1, L2, L3), B),
    ("l = 0.3: uniform dx 0.1", 0.3, (Grid(151, 7.5),), B),
    ("l = 0.3: nested dx 0.2 / 0.05", 0.3, (L1, Grid(101, 2.5)), B),
    ("ENO nested dx 0.2 / 0.05", 0.15, (L1, Grid(101, 2.5)), E),
    ("ENO nested dx 0.2 / 0.025", 0.15, (L1, L2), E),
    ("ENO nested dx 0.2 / 0.025 / 0.0125", 0.15, (L1, L2, Grid(201, 1.25)), E),
    ("ENO nested dx 0.2 / 0.025 / 0.00625", 0.15, (L1, L2, L3), E),
    ("ENO nested dx 0.2 / 0.025 / 0.00625 / 0.003125", 0.15, (L1, L2, L3, L4), E),
    ("ENO l = 0.3: nested dx 0.2 / 0.05", 0.3, (L1, Grid(101, 2.5)), E),
)
QUICK = {0, 1, 2, 6, 7, 8, 9, 13}


def universal_line(game: Game, x2: float) -> float:
    """V* on the positive x2 axis: the distance closes at vp - ve down to l."""
    return (x2 - game.l) / (game.vp - game.ve)


def main() -> None:
    quick = "--quick" in sys.argv[1:]
    eno = "--eno" in sys.argv[1:]
    rows = []
    for k, (label, l, grids, interp) in enumerate(CASES):
        if (quick and k not in QUICK) or (eno and interp != Interp.ENO):
            continue
        game = Game(vp=S.GAME.vp, ve=S.GAME.ve, r=S.GAME.r, l=l)
        t0, c0 = time.perf_counter(), time.process_time()
        vf = (S.value_function(game, grids[0]) if len(grids) == 1
              else S.nested_value(game, grids, interp=interp))
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        d = S.describe_v_star(vf, wall)
        row = {"label": label, "l": l, "interp": interp.name.lower(), "wall_s": round(wall, 1),
               "cpu_s": round(cpu, 1),
               "loadavg": open("/proc/loadavg").read().split()[:3], **d,
               "universal_line_0_1": universal_line(game, 1.0)}
        rows.append(row)
        vals = "  ".join(f"{key[5:]}={row[key]:.3f}" for key in row if key.startswith("V_at_"))
        print(f"{label:34s} {vals}  ({wall:.0f} s wall, {cpu:.0f} s CPU, load "
              f"{' '.join(row['loadavg'])})", flush=True)
    # differences to the finest l = 0.15 row of the same interpolation
    for r in rows:
        same = [q for q in rows if q["l"] == 0.15 and q["interp"] == r["interp"]]
        finest = same[-1] if same else None
        if r["l"] == 0.15 and finest is not None:
            r["minus_finest"] = {key: (r[key] - finest[key] if math.isfinite(r[key])
                                       and math.isfinite(finest[key]) else None)
                                 for key in r if key.startswith("V_at_")}
    OUT.mkdir(exist_ok=True)
    (OUT / "fuzzy_vstar.json").write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
