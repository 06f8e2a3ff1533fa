"""What the pursuit game leaves behind: report.json (outcome, update times, latencies, message
counts, restarts; the same keys as ever) and trajectories.npz, from the launcher's Recorder and
the services' stats files; the figures are services/pursuit/figures."""

from __future__ import annotations

import threading
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ...common import messages as M
from ..report_json import write
from ..runtime import read_stats, summary
from ..supervisor import Supervisor

SERVICES = ("plant", "pursuer", "control-update", "evader")


@dataclass
class Recorder:
    """What the launcher's own session sees of the game, for the report and the pictures."""

    truth: list = field(default_factory=list)
    estimates: list = field(default_factory=list)
    partitions: list = field(default_factory=list)
    partition_t: list = field(default_factory=list)  # game time each snapshot arrived at
    # the partition (0 target, 1 sigma_1, 2 sigma_2; -1 before the first one) the newest
    # partition gives each truth row's state: Fig. 6.4's phases (services/pursuit/figures)
    sigma: list = field(default_factory=list)
    events: list = field(default_factory=list)
    last_update_ms: float | None = None
    lock: threading.Lock = field(default_factory=threading.Lock)
    ended: threading.Event = field(default_factory=threading.Event)
    log: object = None  # truth.csv, written as the rows come (a killed launcher leaves it)
    current: tuple | None = None  # the newest partition: (labels, bound)

    def open_log(self, run_dir: Path) -> None:
        self.log = open(run_dir / "truth.csv", "w", buffering=1)  # line-buffered
        self.log.write("t,x1,x2,u,d\n")

    def on_truth(self, m: M.PlantTruth) -> None:
        with self.lock:
            self.truth.append((m.t, m.x1, m.x2, m.u, m.d))
            self.sigma.append(_label_at(self.current, m.x1, m.x2))
            if self.log is not None:
                self.log.write(f"{m.t:.6g},{m.x1:.9g},{m.x2:.9g},{m.u:.6g},{m.d:.9g}\n")

    def close_log(self) -> None:
        with self.lock:
            if self.log is not None:
                self.log.close()
                self.log = None

    def on_estimate(self, m: M.SpeedEstimate) -> None:
        with self.lock:
            self.estimates.append((m.t, m.ve_hat))

    def on_partition(self, m: M.PartitionMsg) -> None:
        labels = M.unpack_labels(m.labels, m.n)
        with self.lock:
            self.last_update_ms = m.compute_ms
            self.current = (labels, m.bound)
            # snapshots for Fig. 6.3: the first few and then one per 0.25 of ve_hat change
            if (len(self.partitions) < 3 or
                    abs(m.ve_hat - self.partitions[-1][0]) > 0.25) and len(self.partitions) < 8:
                self.partitions.append((m.ve_hat, labels, m.bound))
                self.partition_t.append(self.truth[-1][0] if self.truth else 0.0)

    def on_event(self, m: M.GameEvent) -> None:
        with self.lock:
            self.events.append((m.kind, m.detail))
        if m.kind == "end":
            self.ended.set()


def _label_at(current: tuple | None, x1: float, x2: float) -> int:
    """The label of the grid node nearest (x1, x2) in `current`, -1 without a partition or
    outside its box."""
    if current is None:
        return -1
    labels, bound = current
    n = labels.shape[0]
    i = round((x1 + bound) / (2 * bound) * (n - 1))
    j = round((x2 + bound) / (2 * bound) * (n - 1))
    return int(labels[i, j]) if 0 <= i < n and 0 <= j < n else -1


def build_report(run_dir: Path, rec: Recorder, params: dict, sup: Supervisor,
                 remote: dict | None = None) -> dict:
    """report.json: the plant's outcome and timing, the services' message counts and
    latencies (their stats files in run_dir, or for nodes on other machines the final stats
    their launchers sent: `remote`, name -> stats, with "launch-<machine>" their shares),
    restarts."""
    remote = remote or {}
    st = {n: read_stats(run_dir, n) or remote.get(n, {}) for n in (*SERVICES, "launcher")}
    restarts = {p.name: p.restarts for p in sup.procs}
    for name, share in remote.items():
        if name.startswith("launch-"):
            restarts.update(share.get("restarts") or {})
    failed = list(sup.failed) + [f for name, share in remote.items()
                                 if name.startswith("launch-") for f in share.get("failed") or []]
    plant = st["plant"]
    topics: dict[str, dict] = {}
    latency: dict[str, dict] = {}
    for name, s in st.items():
        for topic, m in s.get("messages", {}).items():
            agg = topics.setdefault(topic, {"sent": 0, "received": 0, "dropped": 0, "rejected": 0})
            for k in agg:
                agg[k] += m.get(k, 0)
        for topic, lat in s.get("latency_ms", {}).items():
            latency[f"{topic}@{name}"] = lat
    captured = bool(plant.get("captured", False))
    return {
        "captured": captured,
        "capture_time_s": plant.get("capture_time_s"),
        "update_ms": st["control-update"].get("update_ms", summary([])),
        # Fig. 5.9 at run time: Theorem 10 verdicts (ok / failed counts, the last failure's
        # reason) and the check's time, part of update_ms (common/pursuit/fig59)
        "thm10": st["control-update"].get("thm10"),
        "check_ms": st["control-update"].get("check_ms", summary([])),
        "update_starts": st["control-update"].get("update_starts"),
        # the updates computed in the idle time before an estimate asked for them
        "ahead": st["control-update"].get("ahead"),
        # estimates outside the update's declared range [0, ve_hat_max], clamped (counted)
        "ve_hat_clamped": st["control-update"].get("ve_hat_clamped"),
        "latency_ms": latency,
        "e2e_estimate_to_partition_ms": st["pursuer"].get("e2e_estimate_to_partition_ms",
                                                          summary([])),
        # the same in its parts (services/pursuit/pursuer.E2E_PARTS) and, of the bus round
        # trip, the control update's wake-up (estimate arrived -> update started)
        "e2e_parts_ms": st["pursuer"].get("e2e_parts_ms"),
        "update_wake_ms": st["control-update"].get("wake_ms", summary([])),
        # ticks the pursuer's law played on a partition older than partition_stale_s
        "partition_stale": st["pursuer"].get("partition_stale"),
        "tick_jitter_ms": plant.get("tick_jitter_ms", summary([])),
        "deadline_misses": plant.get("deadline_misses"),
        "stale_inputs": plant.get("stale_inputs"),
        "messages": topics,
        # each node's scheduling policy (services/realtime): "rr <priority>" or "other"
        "sched": {n: s.get("sched") for n, s in st.items()},
        "restarts": restarts,
        "failed": failed,
        "params": params,
    }


def save(run_dir: Path, rec: Recorder, params: dict, sup: Supervisor,
         remote: dict | None = None) -> None:
    """report.json and trajectories.npz: truth rows (t, x1, x2, u, d), estimate rows
    (t, ve_hat)."""
    report = build_report(run_dir, rec, params, sup, remote)
    write(run_dir / "report.json", report)
    with rec.lock:
        np.savez(run_dir / "trajectories.npz", truth=np.array(rec.truth).reshape(-1, 5),
                 estimates=np.array(rec.estimates).reshape(-1, 2),
                 sigma=np.array(rec.sigma, dtype=np.int8))
