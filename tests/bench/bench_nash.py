"""Ch. 3 speed targets: one 200-step acoustic game (draw test off, so all 200 steps are
played; median of 5 after one warm-up) < 2 s, and the alpha_e sweep 0:4:0.02 (201 games with
the default choices) < 60 s. Usage: python tests/bench/bench_nash.py.
Writes tests/bench/out/nash.json.
"""

from __future__ import annotations

import json
import statistics
import time
from pathlib import Path

import numpy as np

from swerve.common.games.acoustic import AcousticParams, play
from swerve.sim.games.acoustic import run_alphas, sweep_values

OUT = Path(__file__).parent / "out"


def main() -> None:
    p = AcousticParams(alpha_e=2.12, settle=1e9, t_max=100.0)
    play(p, np.random.default_rng(0))
    times = []
    for k in range(5):
        t0 = time.perf_counter()
        r = play(p, np.random.default_rng(k))
        times.append(time.perf_counter() - t0)
    assert r.series["t"].size == 201
    game_s = statistics.median(times)
    t0 = time.perf_counter()
    c0 = time.process_time()
    runs = run_alphas(sweep_values(0, 4, 0.02))
    sweep_s, sweep_cpu = time.perf_counter() - t0, time.process_time() - c0
    steps = sum(r.series["t"].size - 1 for r in runs)
    res = {"game_200_steps_s": game_s, "sweep_s": sweep_s, "sweep_cpu_s": sweep_cpu,
           "sweep_games": len(runs), "sweep_steps": steps,
           "loadavg": open("/proc/loadavg").read().split()[:3]}
    print(f"200-step game {game_s:.3f} s median (target < 2 s); sweep of {len(runs)} games, "
          f"{steps} steps: {sweep_s:.2f} s wall, {sweep_cpu:.2f} s CPU (target < 60 s); "
          f"load average {' '.join(res['loadavg'])}")
    OUT.mkdir(exist_ok=True)
    (OUT / "nash.json").write_text(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
