"""One LP of the Ch. 3 size (a 2 x 2 game: accelerate or coast for each agent) and of the
Sec. 2.2 size (3 x 3), through both HiGHS backends of common/games/matrix.saddle in the same
run, public APIs only: highspy's `Highs` class with a reused solver object, and
scipy.optimize.linprog(method="highs").
Medians of 2000 solves of random games after 50 warm-up solves. Target: < 1 ms median.
Usage: python tests/bench/bench_matrix_lp.py. Writes tests/bench/out/matrix_lp.json.
"""

from __future__ import annotations

import json
import statistics
import time
from pathlib import Path

import numpy as np

from swerve.common.games.matrix import BACKENDS, saddle

OUT = Path(__file__).parent / "out"
N, WARM = 2000, 50


def bench(shape, backend, rng) -> float:
    games = [rng.normal(size=shape) for _ in range(N + WARM)]
    for B in games[:WARM]:
        saddle(B, backend)
    times = []
    for B in games[WARM:]:
        t0 = time.perf_counter()
        saddle(B, backend)
        times.append(time.perf_counter() - t0)
    return statistics.median(times) * 1e3


def main() -> None:
    rng = np.random.default_rng(0)
    res = {}
    for shape in ((2, 2), (3, 3)):
        row = {b: bench(shape, b, rng) for b in BACKENDS}
        row["linprog_over_highs"] = row["linprog"] / row["highs"]
        res[f"{shape[0]}x{shape[1]}"] = row
        print(f"{shape[0]}x{shape[1]}: highs {row['highs']:.3f} ms, linprog {row['linprog']:.3f}"
              f" ms median (ratio {row['linprog_over_highs']:.1f}); target < 1 ms")
    res["loadavg"] = open("/proc/loadavg").read().split()[:3]
    print(f"load average {' '.join(res['loadavg'])}")
    OUT.mkdir(exist_ok=True)
    (OUT / "matrix_lp.json").write_text(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
