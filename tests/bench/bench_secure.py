"""What the security profile costs (issue 14 item 3), plain against secure side by side in one
run, the cases interleaved so a change of load hits both:

  bus   a node's publish -> the decoded message at another node, both clients of one router
        (as in a launch): plain TCP vs mutual TLS + the graph's access control; the speed
        estimate (148 B) and a grid-201 partition (10 kB) at 20 Hz; one-way latency from the
        monotonic stamps (same host, same clock), medians and p99 over the rounds.
  game  `swerve run --headless` plain vs `--secure` (the same x0 and seed): the report's
        per-topic latencies and e2e estimate -> partition, and the capture.

Usage: python tests/bench/bench_secure.py [rounds] [games]   (defaults 4 bus rounds of 200
messages per case, 1 game each; games 0 skips them). Writes tests/bench/out/secure.json.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

OUT = Path(__file__).parent / "out"
RATE_HZ = 20.0


def build(kind: str):
    from swerve.common import messages as M
    if kind == "estimate":
        return lambda h: M.SpeedEstimate(h, 1.0, 0.98, 0.01, 2.0, -1.0, 6, time.monotonic())
    n = 201
    labels = M.pack_labels(np.random.default_rng(0).integers(0, 3, (n, n)))
    return lambda h: M.PartitionMsg(h, 1, n, 10.0, labels, ("min_distance", "max_distance"),
                                    0.5, 1.0, 1.0, 1, 0.0)


def bus_round(secure: Path | None, topic: str, count: int) -> list[float]:
    """One router (plain or secure) and two node clients; `count` messages on `topic` at 20 Hz
    from the node that writes it to the node that reads it; one-way latencies (ms)."""
    import zenoh

    from swerve.services.bus import Bus
    from swerve.services.graph_loader import SHIPPED, load_graph, on_this_machine
    from swerve.services.security import as_identity, client_bus, router_config
    from swerve.services.supervisor import free_port

    port = free_port()
    g = on_this_machine(load_graph(SHIPPED["pursuit"]), port,
                        proto="tls" if secure else "tcp")
    router = zenoh.open(router_config(g, g.start_on, secure))
    ep = g.machines[g.start_on].listen[0]
    writer, reader = ("pursuer", "control-update") if topic == "estimate" else \
        ("control-update", "pursuer")

    def bus(node: str) -> Bus:
        n = g.node(node)
        cfg = {**as_identity(client_bus([ep], secure, node), node),
               "declared": {"game": g.game, "inputs": list(n.inputs),
                            "outputs": list(n.outputs)}}
        return Bus(node, g.game, cfg)
    rx, tx = bus(reader), bus(writer)
    got = threading.Event()
    rx.subscribe(topic, lambda m: got.set() if rx.stats[topic].received >= count else None)
    make = build(topic)
    try:
        time.sleep(0.5)
        for _ in range(20):  # warm-up, not counted
            tx.publish(topic, make)
            time.sleep(1 / RATE_HZ)
        time.sleep(0.3)
        rx.stats[topic].latency_ms.clear()
        rx.stats[topic].received = 0
        t0 = time.monotonic()
        for k in range(count):  # absolute deadlines: 20 Hz without drift
            time.sleep(max(0.0, t0 + k / RATE_HZ - time.monotonic()))
            tx.publish(topic, make)
        got.wait(5.0)
        return list(rx.stats[topic].latency_ms)
    finally:
        tx.close()
        rx.close()
        router.close()


def game(secure: Path | None, out: Path) -> dict:
    cmd = [sys.executable, "-m", "swerve.services.cli", "run", "--headless", "--x0", "1.5", "1.0",
           "--seed", "1", "--time-limit", "60", "--out", str(out)]
    if secure:
        cmd += ["--secure", str(secure)]
    t = time.monotonic()
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    rep = json.loads((out / "report.json").read_text()) if (out / "report.json").exists() else {}
    lat = rep.get("latency_ms", {})
    return {"exit": p.returncode, "wall_s": round(time.monotonic() - t, 1),
            "captured": rep.get("captured"), "capture_time_s": rep.get("capture_time_s"),
            "e2e_estimate_to_partition_ms": rep.get("e2e_estimate_to_partition_ms"),
            **{f"{k}_p50": round(lat[k]["p50"], 3) for k in lat},
            **{f"{k}_p99": round(lat[k]["p99"], 3) for k in lat}}


def pct(xs: list[float], q: float) -> float:
    return round(float(np.percentile(xs, q)), 3) if xs else float("nan")


def main(rounds: int = 4, games: int = 1) -> dict:
    from swerve.services.certs import make_certs
    from swerve.services.graph_loader import SHIPPED, load_graph

    tmp = Path(tempfile.mkdtemp(prefix="bench-secure-"))
    creds = tmp / "certs"
    make_certs(creds, load_graph(SHIPPED["pursuit"]))
    with open("/proc/loadavg") as f:
        load_before = f.read().split()[:3]
    res: dict = {"rate_hz": RATE_HZ, "rounds": rounds, "load_before": load_before, "bus": {}}
    for topic in ("estimate", "partition"):
        lat: dict = {"plain": [], "secure": []}
        for _ in range(rounds):
            for case in ("plain", "secure"):
                lat[case] += bus_round(creds if case == "secure" else None, topic, 200)
        res["bus"][topic] = {
            case: {"n": len(v), "p50": pct(v, 50), "p99": pct(v, 99)} for case, v in lat.items()}
        b = res["bus"][topic]
        b["ratio_p50"] = round(b["secure"]["p50"] / b["plain"]["p50"], 2)
        print(f"bus {topic}: plain p50 {b['plain']['p50']} p99 {b['plain']['p99']} ms, secure "
              f"p50 {b['secure']['p50']} p99 {b['secure']['p99']} ms (x{b['ratio_p50']})",
              flush=True)
    res["games"] = []
    for k in range(games):
        for case in ("plain", "secure"):
            r = game(creds if case == "secure" else None, tmp / f"{case}-{k}")
            res["games"].append({"case": case, **r})
            e2e = r.get("e2e_estimate_to_partition_ms") or {}
            print(f"game {case}: exit {r['exit']} captured {r['captured']} at "
                  f"{r['capture_time_s']} s; u@plant p50 {r.get('u@plant_p50')} ms, "
                  f"partition@pursuer p50 {r.get('partition@pursuer_p50')} ms, e2e estimate->"
                  f"partition p50 {e2e.get('p50')} / p99 {e2e.get('p99')} ms", flush=True)
    with open("/proc/loadavg") as f:
        res["load_after"] = f.read().split()[:3]
    print(f"load average before {' '.join(load_before)}, after {' '.join(res['load_after'])}")
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "secure.json").write_text(json.dumps(res, indent=1))
    return res


if __name__ == "__main__":
    main(*(int(a) for a in sys.argv[1:3]))
