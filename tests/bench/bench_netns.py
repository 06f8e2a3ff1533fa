"""The two-computer game across two network namespaces per link condition (issue 14 item 1):
outcome and latencies for a plain veth link, 20 ms +- 5 ms delay, 5 % loss, and a 3 s cut.
Needs root. One game per condition, one after the other; netem where the kernel has it, else
sim/netns's relay.

    python tests/bench/bench_netns.py [--x0 2 0] [--conditions veth,delay,loss,cut]
Results: a table on stdout, tests/bench/out/netns.json."""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from swerve.sim.netns import NetnsPair, netem_available, unavailable  # noqa: E402
from netns_game import play, write_graph  # noqa: E402

CONDITIONS = {
    "veth": ("veth", {}, None),
    "delay": (None, {"delay_ms": 20.0, "jitter_ms": 5.0}, None),
    "loss": (None, {"loss": 0.05}, None),
    "cut": ("veth", {}, 4.0),
}


def fmt(s: dict | None) -> str:
    if not s or s.get("p50") is None:
        return "-"
    return f"{s['p50']:.1f} / {s['p99']:.1f}"


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--x0", type=float, nargs=2, default=[2.0, 0.0])
    ap.add_argument("--conditions", default=",".join(CONDITIONS))
    ap.add_argument("--seed", type=int, default=7)
    a = ap.parse_args()
    if (why := unavailable()) is not None:
        print(f"skipped: {why}")
        return 0
    shaped = "netem" if netem_available() else "relay"
    rows = []
    for name in a.conditions.split(","):
        kind, link, cut = CONDITIONS[name]
        load0 = open("/proc/loadavg").read().split()[0]
        with tempfile.TemporaryDirectory() as tmp, \
                NetnsPair(kind or shaped, seed=a.seed, **link) as pair:
            out = Path(tmp)
            graph = write_graph(out / "graph.toml", pair.addr_a, pair.addr_b,
                                x0=tuple(a.x0), time_limit=90.0)
            r = play(pair, graph, out, cut_at=cut, ready_timeout=120.0, timeout=300.0)
            link_kind = pair.kind
        rep = r.report or {}
        corr = rep.get("latency_corrected_ms", {})
        row = {"condition": name, "link": link_kind, "exit": r.rc,
               "captured": rep.get("captured"), "capture_time_s": rep.get("capture_time_s"),
               "e2e_estimate_to_partition_ms": rep.get("e2e_estimate_to_partition_ms"),
               "partition_at_pursuer_ms": corr.get("partition@pursuer"),
               "estimate_at_update_ms": corr.get("estimate@control-update"),
               "clock": rep.get("clock_offset_ms"), "outages": rep.get("outages"),
               "partition_stale": rep.get("partition_stale"), "wall_s": r.wall_s,
               "load": [load0, open("/proc/loadavg").read().split()[0]]}
        rows.append(row)
        print(json.dumps(row, default=float), flush=True)
    print()
    print("| link | exit (sim, update) | outcome | e2e estimate->partition p50 / p99 ms | "
          "partition at pursuer p50 / p99 ms | estimate at update p50 / p99 ms | stale s | "
          "outage | load |")
    print("|---|---|---|---|---|---|---|---|---|")
    for w in rows:
        o = w["outages"] or []
        outage = "; ".join(f"{x['duration_s']:.1f} s, lost {x['lost']}" if x["end_s"] else
                           "not back" for x in o) or "-"
        stale = (w["partition_stale"] or {}).get("seconds")
        print(f"| {w['condition']} ({w['link']}) | {w['exit']['sim-host']}, "
              f"{w['exit']['update-host']} | "
              + (f"captured {w['capture_time_s']:.1f} s" if w["captured"] else "not captured")
              + f" | {fmt(w['e2e_estimate_to_partition_ms'])} | "
              f"{fmt(w['partition_at_pursuer_ms'])} | {fmt(w['estimate_at_update_ms'])} | "
              f"{'-' if stale is None else f'{stale:.1f}'} | {outage} | "
              f"{w['load'][0]}-{w['load'][1]} |")
    os.makedirs(HERE / "out", exist_ok=True)
    (HERE / "out" / "netns.json").write_text(json.dumps(rows, indent=1, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
