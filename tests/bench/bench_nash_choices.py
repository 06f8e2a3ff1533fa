"""Ch. 3: which open reading of the text decides the outcome? Plays the three Fig. 3.2 games
(alpha_e = 0.36, 2.12, 3.52; seed 0) for every combination of the readings in
common/games/acoustic.CHOICES (sound on the node index or the speed; N(x3) of Eq. 3.21; where
Eq. 3.27's P_TP, P_TN and the escape set's R_SENSE are evaluated; the evader's propulsion noise
in the next state; O_i; a continuous or lattice state; the tie-break of a pure saddle) at the
default dt = 0.5 s, 10 Euler sub-steps, target 1 ("primary"), and the 384 combinations without
O_i / state again at dt = 0.25, dt = 1, one Euler step, target 3, and one Euler step of 1 s
(target 1 and 3) ("secondary").
Counts the outcome patterns and the rows matching the seed (capture / cycle / escape; a cycle
counted as the seed's limit cycle only when the state recurs while moving, draw_reason
recurrence). Usage: python tests/bench/bench_nash_choices.py [--quick]. Writes
tests/bench/out/nash_choices.json.
"""

from __future__ import annotations

import collections
import itertools
import json
import sys
import time
from pathlib import Path

import numpy as np

from swerve.common.games.acoustic import CHOICES, AcousticParams, play

OUT = Path(__file__).parent / "out"
SEED_ALPHAS = (0.36, 2.12, 3.52)
SEED = ("capture", "cycle", "escape")
MAIN = ("sound_of", "fp_speed", "tp_at", "tn_at", "rs_at", "throttle_sound", "tie")
SECONDARY = ({"dt": 0.25}, {"dt": 1.0}, {"substeps": 1}, {"target": 3.0},
             {"dt": 1.0, "substeps": 1}, {"dt": 1.0, "substeps": 1, "target": 3.0})


def games(choice: dict, t_max: float) -> list[dict]:
    out = []
    for a in SEED_ALPHAS:
        r = play(AcousticParams(alpha_e=a, t_max=t_max, **choice), np.random.default_rng(0))
        out.append({"outcome": r.outcome, "t_end_s": r.t_end_s, "draw_reason": r.draw_reason})
    return out


def score(runs: list[dict]) -> tuple[int, int]:
    """(matches of the outcome names, matches with the cycle a moving recurrence)."""
    loose = sum(r["outcome"] == s for r, s in zip(runs, SEED))
    strict = loose - int(runs[1]["outcome"] == "cycle" and runs[1]["draw_reason"] != "recurrence")
    return loose, strict


def main(quick: bool = False) -> None:
    t0, c0 = time.perf_counter(), time.process_time()
    t_max = 100.0
    rows = []
    main_axes = {k: CHOICES[k] for k in MAIN}
    if quick:
        main_axes = {k: v[:2] for k, v in main_axes.items()}
    combos = [dict(zip(main_axes, v)) for v in itertools.product(*main_axes.values())]
    for c in combos:
        for tr, st in itertools.product(CHOICES["transition"], CHOICES["state"]):
            ch = dict(c, transition=tr, state=st)
            rows.append({"set": "primary", "choice": ch, "runs": games(ch, t_max)})
        if quick:
            continue
        for extra in SECONDARY:
            ch = dict(c, **extra)
            rows.append({"set": "secondary", "choice": ch, "runs": games(ch, t_max)})
    for r in rows:
        r["loose"], r["strict"] = score(r["runs"])
        r["alpha_matters"] = len({x["outcome"] for x in r["runs"]}) > 1
    patterns = collections.Counter(
        " / ".join(x["outcome"] if x["outcome"] != "cycle" else f"cycle:{x['draw_reason']}"
                   for x in r["runs"]) for r in rows)
    full = [r for r in rows if r["loose"] == 3]
    res = {
        "combinations": len(rows), "games": 3 * len(rows), "t_max_s": t_max,
        "patterns": patterns.most_common(),
        "alpha_matters": sum(r["alpha_matters"] for r in rows),
        "matching_3": full,
        "matching_3_strict": [r for r in full if r["strict"] == 3],
        "capture_at_0.36_by_choice": {
            k: {str(v): sum(1 for r in rows if r["choice"].get(k, AcousticParams.__dataclass_fields__[k].default) == v
                            and r["runs"][0]["outcome"] == "capture") for v in vals}
            for k, vals in CHOICES.items()},
        "rows": rows,
        "wall_s": time.perf_counter() - t0, "cpu_s": time.process_time() - c0,
        "loadavg": open("/proc/loadavg").read().split()[:3],
    }
    OUT.mkdir(exist_ok=True)
    (OUT / "nash_choices.json").write_text(json.dumps(res, indent=1))
    print(f"{len(rows)} combinations, {3 * len(rows)} games, {res['wall_s']:.0f} s wall, "
          f"{res['cpu_s']:.0f} s CPU, load {' '.join(res['loadavg'])}")
    print(f"outcome depends on alpha_e in {res['alpha_matters']} combinations")
    for pat, n in patterns.most_common(8):
        print(f"  {n:5d}  {pat}")
    near = [r for r in rows if r["runs"][0]["outcome"] == "capture"
            and r["runs"][1]["draw_reason"] == "recurrence"]
    print(f"capture at 0.36 and a moving cycle at 2.12: {len(near)} combinations; their "
          f"fp_speed: {sorted({r['choice']['fp_speed'] for r in near})}")
    print(f"capture / cycle / escape: {len(full)} combinations "
          f"({len(res['matching_3_strict'])} with a moving cycle)")
    for r in full:
        ch = {k: v for k, v in r["choice"].items()
              if v != AcousticParams.__dataclass_fields__[k].default}
        print("  ", r["set"], ch, [(x["outcome"], x["t_end_s"], x["draw_reason"]) for x in r["runs"]])


if __name__ == "__main__":
    main(quick="--quick" in sys.argv[1:])
