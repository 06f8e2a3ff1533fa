"""What recording costs per message: the recorder callback's own work (services/recording:
decode with the bus's checks, to JSON, json.dumps, MCAP add_message into LZ4 chunks flushed
every 0.2 s), for a PlantTruth and partitions at grids 51 and 201, against the bus decode alone
(what every subscriber pays anyway) in the same run; medians after warm-up. And the size on
disk per message.

Usage: python tests/bench/bench_recording.py [n]   (default 2000 messages per case)
Writes tests/bench/out/recording.json.
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

OUT = Path(__file__).parent / "out"


def main(n: int) -> dict:
    from swerve.common import messages as M
    from swerve.common.msgjson import to_json
    from swerve.services.recording import McapSink

    h = M.stamp("bench", 1)
    cases = {"truth": M.PlantTruth(h, 1.0, 2.0, -1.0, 0.5, 3.1)}
    for g in (51, 201):
        labels = M.pack_labels(np.random.default_rng(0).integers(0, 3, (g, g)))
        cases[f"partition_{g}"] = M.PartitionMsg(h, 1, g, 10.0, labels, ("a", "b"), 0.5, 1.0,
                                                 1.2, 6, 123.4)
    res = {}
    with tempfile.TemporaryDirectory() as d:
        for name, msg in cases.items():
            data = M.encode(msg)
            typ = type(msg)
            path = Path(d) / f"{name}.mcap"
            sink = McapSink(path, {"game": "bench"})
            rec_us, dec_us = [], []
            for k in range(n + 200):
                t0 = time.perf_counter()
                m = M.decode(data, typ)
                t1 = time.perf_counter()
                js = json.dumps(to_json(m), separators=(",", ":")).encode()
                sink.write(name, typ.__name__, time.time_ns(), time.time_ns(), k, js)
                t2 = time.perf_counter()
                if k >= 200:  # warm-up
                    dec_us.append((t1 - t0) * 1e6)
                    rec_us.append((t2 - t0) * 1e6)
            sink.close()
            res[name] = {"decode_us_p50": round(float(np.median(dec_us)), 1),
                         "record_us_p50": round(float(np.median(rec_us)), 1),
                         "record_us_p99": round(float(np.percentile(rec_us, 99)), 1),
                         "wire_bytes": len(data),
                         "file_bytes_per_msg": round(path.stat().st_size / (n + 200), 1)}
    return res


if __name__ == "__main__":
    res = main(int(sys.argv[1]) if len(sys.argv) > 1 else 2000)
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "recording.json").write_text(json.dumps(res, indent=1))
    print(json.dumps(res, indent=1))
