"""Case (i) of Sec. 6.5.2 / Fig. 6.5a (issue 10 item 6): perfect information, both players
minimax on V* (feedback.pursuer_optimal_u, Eq. 5.3, against the evader's Eq. 6.20 heading),
from uniform random starts in [-R, R]^2 outside the capture disc; vp=2, ve=1, r=1, l=0.75 on
[-10, 10]^2, dT = 0.1 s, t_max = 60 s. Each grid is played on its own V* and, with --refined,
also on nested.solve_hji_refined's (the grid with a finer one near the pursuer, both ways).

Reports, against V*(x0) -- the converged V* of grid 801 (tests/bench/out/hji_reference_801.npy,
written by bench_hji_convergence.py) when it exists, else the grid's own: L1 % = 100
sum|t - V*| / sum V* over the smooth starts (V* does not jump by more than 1 s within 0.2 m of
x0: at a jump V*(x0) interpolates across the barrier, tests/helpers.minimax_errors), the largest
|t - V*| of those, and the starts left out.

    python tests/bench/bench_minimax.py [N_STARTS] [GRID ...] [--half R] [--refined] [--own]
    (defaults 40, 51, 3; --own: against each grid's own V*)
    python tests/bench/bench_minimax.py --ttc DIR/ttc.npz   (case (i) of a Fig. 6.5 run against
    the reference: all starts, those within |x0| <= R and their smooth ones)

Writes tests/bench/out/minimax.json.
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parents[1]))
from helpers import JUMP_S, minimax_errors  # noqa: E402

from swerve.common.grid import Controls, Grid  # noqa: E402
from swerve.common.pursuit.game import Game  # noqa: E402

OUT = Path(__file__).parent / "out"
REF_FILE = OUT / "hji_reference_801.npy"


def main() -> int:
    args = sys.argv[1:]
    half = 3.0
    if "--half" in args:
        k = args.index("--half")
        half = float(args[k + 1])
        del args[k:k + 2]
    if "--ttc" in args:
        return ttc_case_i(Path(args[args.index("--ttc") + 1]), half)
    refined = "--refined" in args
    own = "--own" in args
    args = [a for a in args if a not in ("--refined", "--own")]
    n_starts = int(args[0]) if args else 40
    grids = [int(a) for a in args[1:]] or [51]
    game, controls = Game(), Controls()
    rng = np.random.default_rng(0)
    starts = []
    while len(starts) < n_starts:
        x = rng.uniform(-half, half, 2)
        if math.hypot(*x) > game.l:
            starts.append(x)
    reference, ref_name = None, "own grid"
    if not own and REF_FILE.exists():
        V = np.load(REF_FILE)
        reference, ref_name = (Grid(V.shape[0], 10.0), V), f"grid {V.shape[0]}"
    print(f"V*(x0) from {ref_name}", flush=True)
    out = []
    for n, fine in [(n, p) for n in grids for p in ((False, True) if refined else (False,))]:
        t0 = time.perf_counter()
        rows, left_out = minimax_errors(game, controls, n, starts, refined=fine,
                                        reference=reference)
        err = np.array([r[0] for r in rows])
        v = np.array([r[1] for r in rows])
        cap = np.isfinite(err)
        res = {"grid": n, "refined": fine, "reference": ref_name, "starts": n_starts,
               "box_half_width": half,
               "smooth_starts": len(rows), "left_out_at_a_jump": left_out,
               "not_captured": [r[2] for r in rows if not math.isfinite(r[0])],
               "L1_smooth_pct": float(100 * np.abs(err[cap]).sum() / v[cap].sum()),
               "max_abs_err_smooth_s": float(np.abs(err[cap]).max()),
               "p95_abs_err_smooth_s": float(np.percentile(np.abs(err[cap]), 95)),
               "mean_err_smooth_s": float(err[cap].mean()),
               "off_by_more_than_0.5_s": [(r[2], round(r[0], 2), round(r[1], 2)) for r in rows
                                          if abs(r[0]) > 0.5],
               "wall_s": time.perf_counter() - t0}
        out.append(res)
        print(f"grid {n}{' refined' if fine else ''}: {len(rows)}/{n_starts} smooth starts ({len(left_out)} at a jump of V*), "
              f"captured {int(cap.sum())}; capture time - V*: L1 {res['L1_smooth_pct']:.1f} %, "
              f"mean {res['mean_err_smooth_s']:+.2f} s, p95 |.| {res['p95_abs_err_smooth_s']:.2f}"
              f" s, max |.| {res['max_abs_err_smooth_s']:.2f} s; "
              f"{len(res['off_by_more_than_0.5_s'])} off by > 0.5 s", flush=True)
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "minimax.json").write_text(json.dumps(out, indent=1))
    return 0


def ttc_case_i(path: Path, half: float) -> int:
    """Case (i)'s capture times of a `swerve experiment time-to-capture` run against V*(x0) of
    the grid-801 reference; smooth = V* not jumping by more than JUMP_S within 0.2 m."""
    V = np.load(REF_FILE)
    g = Grid(V.shape[0], 10.0)
    d = np.load(path)
    x0, t = d["x0"], d["ttc_i"]
    steps = ((0.2, 0.0), (-0.2, 0.0), (0.0, 0.2), (0.0, -0.2), (0.0, 0.0))
    around = np.array([[g.interpolate(V, x + np.array(e)) for e in steps] for x in x0])
    v = around[:, -1]
    smooth = around.max(axis=1) - around.min(axis=1) <= JUMP_S
    near = np.hypot(x0[:, 0], x0[:, 1]) <= half
    out = {"file": str(path), "reference": f"grid {V.shape[0]}", "near_radius": half}
    for name, sel in (("all", np.ones(len(t), dtype=bool)), ("near", near),
                      ("near_smooth", near & smooth)):
        m = sel & np.isfinite(t)
        e = t[m] - v[m]
        out[name] = {"starts": int(sel.sum()), "captured": int(m.sum()),
                     "L1_pct": float(100 * np.abs(e).sum() / v[m].sum()),
                     "mean_err_s": float(e.mean()), "max_abs_err_s": float(np.abs(e).max())}
        print(f"case (i) {name}: {int(sel.sum())} starts, captured {int(m.sum())}; t - V*: L1 "
              f"{out[name]['L1_pct']:.2f} %, mean {e.mean():+.3f} s, max |.| "
              f"{np.abs(e).max():.2f} s", flush=True)
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "minimax_ttc.json").write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
