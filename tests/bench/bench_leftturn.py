"""The left turn in real time (`swerve run --scenario left-turn`) N times: outcome, separation,
plan time, the EKF error and the ranges it used, the agents' tick jitter and misses, and the drive-command latency from the evader's
agent to its OI driver over the bus. `bench_leftturn.py [RUNS] [SPEEDUP] [CLEARANCE] [ROW2]`
(default 3 runs at speedup 8, the run's 0.25 m clearance and Eq. 7.41's printed row 2, turn
points from seeds 1..RUNS). Writes tests/bench/out/leftturn.json.
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
from pathlib import Path

from swerve.services.graph_loader import SHIPPED, load_graph
from swerve.services.launcher import run
from swerve.services.runtime import read_stats

OUT = Path(__file__).parent / "out"


def main() -> int:
    runs = int(sys.argv[1]) if len(sys.argv) > 1 else 3
    speedup = float(sys.argv[2]) if len(sys.argv) > 2 else 8.0
    clearance = float(sys.argv[3]) if len(sys.argv) > 3 else 0.25
    row2 = sys.argv[4] if len(sys.argv) > 4 else "printed"
    rows = []
    load0 = os.getloadavg()[0]
    for seed in range(1, runs + 1):
        with tempfile.TemporaryDirectory() as tmp:
            g = load_graph(SHIPPED["left-turn"], {"seed": seed, "speedup": speedup,
                                                  "clearance": clearance, "row2": row2})
            code, run_dir = run(g, out=tmp, headless=True, ready_timeout=120.0)
            rep = json.loads((run_dir / "report.json").read_text())
            ev = read_stats(run_dir, "lt-evader")
            pu = read_stats(run_dir, "lt-pursuer")
            drv = read_stats(run_dir, "irobot-evader")
        lat = drv.get("latency_ms", {}).get("drive", {})
        row = {"seed": seed, "exit": code, "turn_x1": rep["params"]["turn_x1"],
               "outcome": rep["outcome"], "min_separation_m": rep["min_separation_m"],
               "plan_ms_p50": rep["plan_ms"]["p50"], "plan_ms_max": rep["plan_ms"]["max"],
               "tick_jitter_ms_p99": ev.get("tick_jitter_ms", {}).get("p99"),
               "tick_misses": rep["tick_misses"], "stale_ranges": rep["stale_ranges"],
               "drive_latency_ms_p50": lat.get("p50"), "drive_latency_ms_p99": lat.get("p99"),
               "ekf_error_m_p50": {r: rep["ekf_error_m"][r]["p50"] for r in rep["ekf_error_m"]},
               "ekf_error_m_p99": {r: rep["ekf_error_m"][r]["p99"] for r in rep["ekf_error_m"]},
               "ranges_used": {"evader": ev.get("ranges_used"), "pursuer": pu.get("ranges_used")},
               "t_first_tick_s": rep.get("t_first_tick_s"),
               "wall_s": rep["wall_s"], "load_avg_1min": os.getloadavg()[0]}
        rows.append(row)
        print(f"seed {seed}: turn {row['turn_x1']:.2f} m -> {row['outcome']:9s} "
              f"sep {row['min_separation_m']:.3f} m  plan p50 {row['plan_ms_p50']:.2f} ms "
              f"max {row['plan_ms_max']:.2f}  tick p99 {row['tick_jitter_ms_p99']:.3f} ms  "
              f"drive latency p50 {row['drive_latency_ms_p50']:.2f} p99 "
              f"{row['drive_latency_ms_p99']:.2f} ms  misses {sum(row['tick_misses'].values())}"
              f"  ekf p50 e/p {row['ekf_error_m_p50']['evader']:.3f}/"
              f"{row['ekf_error_m_p50']['pursuer']:.3f} m  ranges used "
              f"{row['ranges_used']['evader']}/{row['ranges_used']['pursuer']}  stale "
              f"{sum(v or 0 for v in row['stale_ranges'].values())}"
              f"  first ticks e/p {row['t_first_tick_s']['evader']:.2f}/"
              f"{row['t_first_tick_s']['pursuer']:.2f} s"
              f"  wall {row['wall_s']:.1f} s  load {row['load_avg_1min']:.1f}", flush=True)
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "leftturn.json").write_text(json.dumps({"speedup": speedup, "clearance": clearance,
                                                   "row2": row2, "load_avg_1min_start": load0,
                                                   "runs": rows}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
