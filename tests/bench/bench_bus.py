"""Bus latency: publish -> decoded message in another process, p50/p99, for the speed estimate
and for partitions at grids 51 and 201; raw Zenoh (same bytes, no decode) and raw UDP baselines
in the same run. One-way latency from monotonic stamps (same host, same clock). Loopback only.

Usage: python tests/bench/bench_bus.py [rate_hz] [seconds]   (defaults 20 Hz, 5 s per case)
Writes tests/bench/out/bus.json.
"""

from __future__ import annotations

import json
import socket
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

OUT = Path(__file__).parent / "out"


def payload(kind: str):
    from swerve.common import messages as M
    if kind == "estimate":
        return lambda h: M.SpeedEstimate(h, 1.0, 0.98, 0.01, 2.0, -1.0, 6, time.monotonic())
    n = int(kind.split("_")[1])
    labels = M.pack_labels(np.random.default_rng(0).integers(0, 3, (n, n)))
    return lambda h: M.PartitionMsg(h, 1, n, 10.0, labels, ("min_distance", "max_distance"),
                                    0.5, 1.0, 1.0, 1, 0.0)


def receiver(mode: str, port: int, count: int) -> None:
    """Child: receive `count` messages, print one JSON list of one-way latencies (ms)."""
    lat = []
    if mode == "udp":
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", port))
        s.settimeout(30)
        print("ready", flush=True)
        while len(lat) < count:
            data, _ = s.recvfrom(1 << 20)
            lat.append((time.monotonic() - struct.unpack_from("<d", data)[0]) * 1e3)
    else:
        import threading
        import zenoh

        from swerve.services.bus import Bus, session_config
        done = threading.Event()
        cfg = {"mode": "peer", "connect": [f"tcp/127.0.0.1:{port}"]}
        if mode == "zenoh":
            s = zenoh.open(session_config(**cfg))

            def cb(sample):
                t = struct.unpack_from("<d", sample.payload.to_bytes())[0]
                lat.append((time.monotonic() - t) * 1e3)
                if len(lat) >= count:
                    done.set()
            sub = s.declare_subscriber("swerve/bench/estimate", cb)  # noqa: F841 keep alive
        else:
            bus = Bus("bench-rx", "bench", cfg)

            def on(msg):
                lat.append((time.monotonic() - msg.hdr.t_mono) * 1e3)
                if len(lat) >= count:
                    done.set()
            bus.subscribe("estimate" if mode == "bus-estimate" else "partition", on)
        print("ready", flush=True)
        done.wait(60)
        (s if mode == "zenoh" else bus.session).close()  # an open session can hang the exit
    print(json.dumps(lat), flush=True)


def run_case(mode: str, kind: str, rate: float, seconds: float) -> dict:
    import zenoh

    from swerve.common import messages as M
    from swerve.services.bus import Bus, session_config
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    count = int(rate * seconds)
    warm = 20
    child_mode = mode if mode in ("udp", "zenoh") else ("bus-estimate" if kind == "estimate" else "bus-partition")
    child = subprocess.Popen([sys.executable, __file__, "--recv", child_mode, str(port),
                              str(count + warm)], stdout=subprocess.PIPE, text=True)
    build = payload(kind)
    body = M.encode(build(M.stamp("bench", 0)))
    tx = None
    if mode == "udp":
        assert child.stdout.readline().strip() == "ready"
        tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        send = lambda: tx.sendto(struct.pack("<d", time.monotonic()) + body[8:], ("127.0.0.1", port))
    elif mode == "zenoh":
        from swerve.services.bus import TOPICS
        _, cc, prio, express = TOPICS["estimate" if kind == "estimate" else "partition"]
        sess = zenoh.open(session_config(mode="peer", listen=[f"tcp/127.0.0.1:{port}"]))
        # the same QoS the bus gives this topic, so the ratio measures the bus layer alone
        pub = sess.declare_publisher("swerve/bench/estimate", congestion_control=cc,
                                     priority=prio, express=express)
        assert child.stdout.readline().strip() == "ready"
        time.sleep(1.0)
        send = lambda: pub.put(struct.pack("<d", time.monotonic()) + body[8:])
    else:
        bus = Bus("bench-tx", "bench", {"mode": "peer", "listen": [f"tcp/127.0.0.1:{port}"]})
        assert child.stdout.readline().strip() == "ready"
        time.sleep(1.0)
        topic = "estimate" if kind == "estimate" else "partition"
        send = lambda: bus.publish(topic, build)
    t0 = time.monotonic()
    for k in range(count + warm):
        deadline = t0 + k / rate
        while time.monotonic() < deadline:
            time.sleep(min(0.001, max(0.0, deadline - time.monotonic())))
        send()
    out = child.communicate(timeout=90)[0].strip().splitlines()[-1]
    if mode == "zenoh":
        sess.close()
    elif mode != "udp":
        bus.close()
    lat = np.array(json.loads(out)[warm:])
    return {"mode": mode, "payload": kind, "bytes": len(body), "n": int(lat.size),
            "p50_ms": float(np.percentile(lat, 50)), "p99_ms": float(np.percentile(lat, 99))}


def main() -> int:
    if len(sys.argv) > 1 and sys.argv[1] == "--recv":
        receiver(sys.argv[2], int(sys.argv[3]), int(sys.argv[4]))
        return 0
    rate = float(sys.argv[1]) if len(sys.argv) > 1 else 20.0
    secs = float(sys.argv[2]) if len(sys.argv) > 2 else 5.0
    rows = []
    for kind in ("estimate", "partition_51", "partition_201"):
        for mode in ("udp", "zenoh", "bus"):
            r = run_case(mode, kind, rate, secs)
            rows.append(r)
            print(f"{kind:14s} {mode:6s} {r['bytes']:6d} B  p50 {r['p50_ms']:7.3f} ms  "
                  f"p99 {r['p99_ms']:7.3f} ms  (n={r['n']})", flush=True)
        z = next(x for x in rows if x["mode"] == "zenoh" and x["payload"] == kind)
        b = next(x for x in rows if x["mode"] == "bus" and x["payload"] == kind)
        print(f"{kind:14s} bus/zenoh p50 ratio {b['p50_ms'] / z['p50_ms']:.2f}", flush=True)
    OUT.mkdir(exist_ok=True)
    (OUT / "bus.json").write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
