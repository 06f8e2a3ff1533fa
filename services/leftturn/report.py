"""What the left-turn referee sees and leaves behind: the true poses (from the simulators; a
real robot's is its agent's EKF estimate, `truth_source` "ekf"), the agents' estimates and
fault broadcasts, the services' final stats (files when local,
`stats` events when they ran on another machine); report.json and trajectories.npz (the
Fig. 7.10-like trajectory.png is services/leftturn/figures)."""

from __future__ import annotations

import json
import math
import threading
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ...common import messages as M
from ...common.graph import ROBOTS
from ...common.leftturn.road import success_definition
from ..runtime import read_stats, summary


@dataclass
class Referee:
    """Latest true poses -> outcome, separation; and everything the picture needs."""

    l: float
    sources: dict = field(default_factory=lambda: {r: "sim" for r in ROBOTS})  # robot -> sim|ekf
    truth: dict = field(default_factory=lambda: {r: [] for r in ROBOTS})
    est: dict = field(default_factory=lambda: {r: [] for r in ROBOTS})
    faults: list = field(default_factory=list)
    states: dict = field(default_factory=dict)
    stats: dict = field(default_factory=dict)  # service name -> its final stats
    lock: threading.Lock = field(default_factory=threading.Lock)

    log: object = None  # truth.csv, written as the poses come (a killed launcher leaves it)

    def open_log(self, run_dir: Path) -> None:
        self.log = open(run_dir / "truth.csv", "w", buffering=1)  # line-buffered
        self.log.write("robot,t,x1,x2,x3\n")

    def close_log(self) -> None:
        with self.lock:
            if self.log is not None:
                self.log.close()
                self.log = None

    def _truth(self, m: M.WorldPose) -> None:
        self.truth[m.robot].append((m.t, m.x1, m.x2, m.x3))
        if self.log is not None:
            self.log.write(f"{m.robot},{m.t:.6g},{m.x1:.9g},{m.x2:.9g},{m.x3:.9g}\n")

    def on_world(self, m: M.WorldPose) -> None:
        if self.sources.get(m.robot) == "sim":
            with self.lock:
                self._truth(m)

    def on_pose(self, m: M.WorldPose) -> None:
        if m.robot in self.est:
            with self.lock:
                self.est[m.robot].append((m.t, m.x1, m.x2, m.x3))
                if self.sources.get(m.robot) == "ekf":  # no simulator: the best there is
                    self._truth(m)

    def on_fault(self, m: M.FaultBroadcast) -> None:
        with self.lock:
            self.faults.append((m.robot, m.t, m.x1, m.x2))

    def on_event(self, m: M.GameEvent) -> None:
        if m.kind == "stats" and isinstance(m.detail.get("name"), str):
            with self.lock:
                self.stats[m.detail["name"]] = m.detail.get("stats", {})

    def stats_of(self, run_dir: Path, name: str) -> dict:
        with self.lock:
            got = self.stats.get(name)
        return got if got is not None else read_stats(run_dir, name)

    def latest(self) -> tuple | None:
        with self.lock:
            if not (self.truth["evader"] and self.truth["pursuer"]):
                return None
            return self.truth["evader"][-1], self.truth["pursuer"][-1]


def _ekf_error(truth: list, est: list) -> dict:
    """|estimate - truth| at each estimate, truth interpolated in scenario time."""
    if len(truth) < 2 or not est:
        return summary([])
    tr, es = np.array(truth), np.array(est)
    x1 = np.interp(es[:, 0], tr[:, 0], tr[:, 1])
    x2 = np.interp(es[:, 0], tr[:, 0], tr[:, 2])
    return summary(list(np.hypot(es[:, 1] - x1, es[:, 2] - x2)))


def build_report(run_dir: Path, ref: Referee, p: dict, restarts: dict, failed: list,
                 outcome: str | None, t_end: float | None, min_sep: float,
                 wall_s: float) -> dict:
    ev, pu = ref.stats_of(run_dir, "lt-evader"), ref.stats_of(run_dir, "lt-pursuer")
    drivers, listeners = {}, {}
    for r in ROBOTS:
        cr = ref.stats_of(run_dir, f"cricket-{r}")
        listeners[r] = {k: cr.get(k) for k in ("lines", "bad_lines", "ranges_sent",
                                                "receptions_sent",
                                                "empty_periods", "reconnects", "stale",
                                                "unknown_beacons", "faults")}
        st = ref.stats_of(run_dir, f"irobot-{r}")
        stream = st.get("stream") or {}
        # the driver's counts are its last incarnation's (see restarts); the simulator's count
        # is every frame the robot sent
        world = ref.stats_of(run_dir, f"world-{r}")
        drivers[r] = {"model": st.get("model"), "baud": st.get("baud"),
                      "frames": stream.get("frames"), "bytes_dropped": stream.get("bytes_dropped"),
                      "sim_frames_sent": world.get("sim", {}).get("frames"),
                      # a simulated robot's view of the driver's bytes (None for a real one)
                      "sim_line": world.get("host_side"),
                      "bad_checksum": stream.get("bad_checksum"),
                      "reconnects": st.get("reconnects"), "watchdog_stops": st.get("watchdog_stops"),
                      "faults": st.get("faults"), "rejected": st.get("rejected")}
    with ref.lock:
        faults = list(ref.faults)
        # a real robot's "truth" is its estimate: no error to measure
        err = {r: _ekf_error(ref.truth[r], ref.est[r]) if ref.sources[r] == "sim"
               else summary([]) for r in ROBOTS}
    first_fault = next((t for who, t, *_ in faults if who == "pursuer"), None)
    return {
        # road.judge_t_a's success | collision | left_omega, or timeout | interrupted | estop |
        # ended | failed; success_definition says what success was (the batch's region.json too)
        "outcome": outcome,
        "success_definition": success_definition(p["l"], p["t_max"]),
        "min_separation_m": None if not math.isfinite(min_sep) else min_sep,
        "maneuver_time_s": t_end if outcome == "success" else None,
        "plan_ms": ev.get("plan_ms", summary([])),
        "drivers": drivers,
        "listeners": listeners,  # the Cricket listener drivers' counts
        "truth_source": dict(ref.sources),
        "t_fault_s": first_fault,
        # each agent's first game tick (scenario time): when it began to drive its robot
        "t_first_tick_s": {"evader": ev.get("t_first_tick"), "pursuer": pu.get("t_first_tick")},
        "t_star_s": ev.get("t_star"),
        "plans_against_pursuer": ev.get("plans_against_pursuer"),
        "ekf_error_m": err,
        "tick_misses": {"lt-evader": ev.get("tick_misses"), "lt-pursuer": pu.get("tick_misses"),
                        **{f"world-{r}": ref.stats_of(run_dir, f"world-{r}").get("tick_misses")
                           for r in ROBOTS if ref.sources[r] == "sim"}},
        "stale_ranges": {"lt-evader": ev.get("stale_ranges"), "lt-pursuer": pu.get("stale_ranges")},
        "wall_s": wall_s,
        "restarts": restarts,  # this machine's processes
        "failed": failed,
        "params": {k: v for k, v in p.items() if k != "cricket_map"},
    }


def save(run_dir: Path, ref: Referee, report: dict, p: dict) -> None:
    """report.json and trajectories.npz ((t, x1, x2, x3) rows, scenario time)."""
    (run_dir / "report.json").write_text(json.dumps(report, indent=1, default=float))
    with ref.lock:
        np.savez(run_dir / "trajectories.npz",
                 **{f"{kind}_{r}": np.array(src[r]).reshape(-1, 4)
                    for kind, src in (("true", ref.truth), ("ekf", ref.est)) for r in ROBOTS},
                 faults=np.array([(t, x1, x2) for who, t, x1, x2 in ref.faults
                                  if who == "pursuer"]).reshape(-1, 3))
