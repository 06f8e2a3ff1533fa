"""The default run's bus round trip without the update (issue 10 item 7): a SpeedEstimate from a
"pursuer" through a router to a "control update", which answers at once with a grid-51
PartitionMsg back through the router, at 10 Hz like the game -- three processes and the
router's, each its own OS process, the real Bus and messages. Zenoh's default runtimes
(ZENOH_RUNTIME="()": rx 2 workers, tx, acc, app, net; what Swerve runs) against all of them in
one worker thread per process (handed over to app), interleaved round by round in the same run.
The one worker was tried and not adopted (README, design notes: "The bus path").

Usage: python tests/bench/bench_hops.py [MESSAGES_PER_ROUND] [ROUNDS]  (default 150 3).
Prints per round and variant p50/p99 of the estimate's hop, the partition's hop and the round
trip (ms; monotonic clock, one machine), the ratio of the round trips' medians, the load
average at start and end; writes tests/bench/out/hops.json."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

OUT = Path(__file__).parent / "out"
PERIOD_S = 0.1  # the game's dT
VARIANTS = {"zenoh default": "()", "one worker": "(rx: (handover: app), tx: (handover: app), "
                                                 "acc: (handover: app), net: (handover: app))"}
if os.environ.get("BENCH_HOPS_VARIANTS"):  # exploring: name=RON;name=RON
    VARIANTS = dict(v.split("=", 1) for v in os.environ["BENCH_HOPS_VARIANTS"].split(";"))


def _router(port: int) -> None:
    from swerve.services.bus import Bus
    bus = Bus("launcher", "bench", {"mode": "router", "listen": [f"tcp/127.0.0.1:{port}"]})
    print("ready", flush=True)
    sys.stdin.readline()
    bus.close()


def _update(port: int) -> None:
    """Answers each estimate with a grid-51 partition: its receipt stamp in est_meas_t_mono."""
    from swerve.common import messages as M
    from swerve.common.grid import Grid
    from swerve.common.pursuit.game import Game
    from swerve.common.pursuit.partition import initial_partition
    from swerve.services.bus import Bus
    part = initial_partition(Game(), Grid(51, 10.0))
    labels = M.pack_labels(part.labels)
    bus = Bus("control-update", "bench", {"mode": "client", "connect": [f"tcp/127.0.0.1:{port}"]})

    def on_est(m: M.SpeedEstimate) -> None:
        t_in = time.monotonic()
        bus.publish("partition", lambda h: M.PartitionMsg(
            h, m.hdr.seq, 51, 10.0, labels, part.laws, part.lookahead, 1.0, 0.0, m.hdr.seq,
            t_in, 1, "", 0.0))
    bus.subscribe("estimate", on_est)
    print("ready", flush=True)
    sys.stdin.readline()
    bus.close()


def _pursuer(port: int, count: int) -> None:
    from swerve.common import messages as M
    from swerve.services.bus import Bus
    bus = Bus("pursuer", "bench", {"mode": "client", "connect": [f"tcp/127.0.0.1:{port}"]})
    sent: dict[int, float] = {}
    rows: list[tuple[float, float, float]] = []
    done = threading.Event()

    def on_part(m: M.PartitionMsg) -> None:
        now = time.monotonic()
        t0 = sent.get(m.est_seq)
        if t0 is not None:
            rows.append(((m.est_meas_t_mono - t0) * 1e3, (now - m.hdr.t_mono) * 1e3,
                         (now - t0) * 1e3))
        if len(rows) >= count + 10:
            done.set()
    bus.subscribe("partition", on_part)
    time.sleep(1.0)  # the routes settle
    t_next = time.monotonic()
    for _ in range(count + 30):  # the first 10 answers are dropped below (warm-up)
        if done.is_set():
            break
        msg = bus.publish("estimate", lambda h: M.SpeedEstimate(h, 0.0, 1.0, 0.01, 1.0, 2.0, 0,
                                                                time.monotonic()))
        sent[msg.hdr.seq] = msg.hdr.t_mono
        t_next += PERIOD_S
        time.sleep(max(0.0, t_next - time.monotonic()))
    print(json.dumps(rows[10:]), flush=True)
    bus.close()


def _child(role: str, port: int, env: dict, count: int = 0) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, __file__, role, str(port), str(count)], env=env,
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)


def one_round(env: dict, count: int) -> np.ndarray:
    from swerve.services.supervisor import free_port
    port = free_port()
    procs = []
    try:
        for role in ("router", "update"):
            p = _child(role, port, env)
            procs.append(p)
            if p.stdout.readline().strip() != "ready":
                raise RuntimeError(f"{role} did not start")
        src = _child("pursuer", port, env, count)
        procs.append(src)
        out, _ = src.communicate(timeout=60 + 2 * count * PERIOD_S)
        return np.array(json.loads(out.strip().splitlines()[-1]))
    finally:
        for p in procs:
            if p.poll() is None:
                try:
                    p.stdin.close()
                except OSError:
                    pass
        for p in procs:
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                p.kill()


def main() -> int:
    count = int(sys.argv[1]) if len(sys.argv) > 1 else 150
    rounds = int(sys.argv[2]) if len(sys.argv) > 2 else 3
    load0 = open("/proc/loadavg").read().split()[:3]
    print(f"load {' '.join(load0)}, {count} messages per round at {1 / PERIOD_S:g} Hz")
    res: dict = {"load_start": load0, "count": count, "rounds": []}
    for r in range(rounds):
        order = list(VARIANTS) if r % 2 == 0 else list(reversed(VARIANTS))
        row = {}
        for name in order:
            env = {k: v for k, v in os.environ.items() if k != "ZENOH_RUNTIME"}
            if VARIANTS[name]:
                env["ZENOH_RUNTIME"] = VARIANTS[name]
            a = one_round(env, count)
            s = {k: {"p50": float(np.percentile(a[:, i], 50)),
                     "p99": float(np.percentile(a[:, i], 99))}
                 for i, k in enumerate(("estimate_hop", "partition_hop", "round_trip"))}
            row[name] = s
            print(f"round {r} {name:14s}: " + "  ".join(
                f"{k} p50 {v['p50']:.3f} p99 {v['p99']:.3f}" for k, v in s.items())
                + f" (n {len(a)})", flush=True)
        if "one worker" in row and "zenoh default" in row:
            ratio = (row["one worker"]["round_trip"]["p50"] /
                     row["zenoh default"]["round_trip"]["p50"])
            row["ratio_round_trip_p50"] = ratio
            print(f"round {r}: round trip p50 one worker / zenoh default = {ratio:.2f}")
        res["rounds"].append(row)
    res["load_end"] = open("/proc/loadavg").read().split()[:3]
    print(f"load {' '.join(res['load_end'])}")
    OUT.mkdir(exist_ok=True)
    (OUT / "hops.json").write_text(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] in ("router", "update", "pursuer"):
        role, port, count = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
        {"router": lambda: _router(port), "update": lambda: _update(port),
         "pursuer": lambda: _pursuer(port, count)}[role]()
        sys.exit(0)
    raise SystemExit(main())
