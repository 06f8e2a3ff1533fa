"""`swerve run --scenario left-turn`: the Ch. 7 left turn in real time on two simulated robots.

Processes (each its own, supervised, on a Zenoh router inside the launcher):
  world-<robot>   sim/robot_world: the OI simulator on a pty + the Cricket listener (truth, ranges)
  irobot-<robot>  services/irobot: the real OI driver on that pty (drive in, robot state out)
  lt-evader       EKF + path generator + tracker (services/leftturn_agents)
  lt-pursuer      EKF + the left-turn script, fault broadcast while off course
The launcher is the referee: from the simulators' true poses it judges the outcome (common/road)
and ends the game; it writes report.json and a Fig. 7.10-like trajectory.png.
"""

from __future__ import annotations

import json
import math
import os
import signal
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..common import messages as M
from ..common.road import EVADER_LANE, ROAD_X2, judge
from ..sim.cricket import CricketSystem
from .launcher import (EXIT_NOT_READY, EXIT_OK, EXIT_SERVICE_FAILED, LaunchError, Supervisor,
                       free_port, service_proc)
from .runtime import read_stats, summary

ROBOTS = ("evader", "pursuer")
TURN_X1 = (4.5, 5.35)  # the pursuer's random turn point (as the Monte Carlo)
MAX_SPEEDUP = 12.0  # 0.038 m/s x 12 plus the turn stays under the OI's 500 mm/s wheel limit


def scenario_params(seed: int, speedup: float, turn_x1: float | None) -> dict:
    """Sec. 7.4's parameters and start poses; the turn point drawn from the seed."""
    if not (0.0 < speedup <= MAX_SPEEDUP):
        raise LaunchError(f"--speedup must be in (0, {MAX_SPEEDUP:g}], got {speedup:g}")
    rng = np.random.default_rng(seed)
    tx = float(rng.uniform(*TURN_X1)) if turn_x1 is None else float(turn_x1)
    if not (0.5 <= tx <= 5.35):
        raise LaunchError(f"--turn-x1 must be in [0.5, 5.35] m, got {tx:g}")
    return {"ve": 0.038, "vp": 0.038, "re": 1.0, "rp": 3.0, "l": 0.33, "dT": 0.5,
            "plan_every_s": 4.0, "meas_period": 0.5, "t_max": 400.0, "turn_x1": tx,
            "speedup": float(speedup), "seed": seed,
            # beyond l: the batch's 0.15 m (true states) plus what the EKFs and the tracker miss
            "clearance": 0.25,
            "start": {"evader": [0.46, 0.53, math.pi / 2], "pursuer": [5.35, 1.58, -math.pi / 2]}}


@dataclass
class Referee:
    """Latest true poses -> outcome, separation; and everything the picture needs."""

    l: float
    truth: dict = field(default_factory=lambda: {r: [] for r in ROBOTS})
    est: dict = field(default_factory=lambda: {r: [] for r in ROBOTS})
    faults: list = field(default_factory=list)
    states: dict = field(default_factory=dict)
    lock: threading.Lock = field(default_factory=threading.Lock)

    def on_world(self, m: M.WorldPose) -> None:
        if m.robot in self.truth:
            with self.lock:
                self.truth[m.robot].append((m.t, m.x1, m.x2, m.x3))

    def on_pose(self, m: M.WorldPose) -> None:
        if m.robot in self.est:
            with self.lock:
                self.est[m.robot].append((m.t, m.x1, m.x2, m.x3))

    def on_fault(self, m: M.FaultBroadcast) -> None:
        with self.lock:
            self.faults.append((m.robot, m.t, m.x1, m.x2))

    def latest(self) -> tuple | None:
        with self.lock:
            if not (self.truth["evader"] and self.truth["pursuer"]):
                return None
            return self.truth["evader"][-1], self.truth["pursuer"][-1]


def run_left_turn(seed: int = 0, speedup: float = 1.0, turn_x1: float | None = None,
                  out: str | None = None, headless: bool = False,
                  ready_timeout: float = 120.0) -> tuple[int, Path]:
    """Play the scenario once; returns (exit code, run folder)."""
    from .bus import Bus, session_config
    import zenoh

    p = scenario_params(seed, speedup, turn_x1)
    run_dir = Path(out) if out else Path("runs") / f"left-turn-{time.strftime('%Y%m%d-%H%M%S')}"
    run_dir.mkdir(parents=True, exist_ok=True)
    # the calibration walk of Sec. 7.3.1, done once before the game: the empirical map h(x)
    hmap = CricketSystem(rng=np.random.default_rng(seed + 1000)).calibrate(25, 17, 4)
    map_path = run_dir / "cricket_map.npz"
    np.savez(map_path, gx=hmap.gx, gy=hmap.gy, table=hmap.table)
    p["cricket_map"] = str(map_path)
    port = free_port()
    router = zenoh.open(session_config(mode="router", listen=[f"tcp/127.0.0.1:{port}"]))
    game_id = f"lt{os.getpid()}"
    bus_cfg = {"mode": "client", "connect": [f"tcp/127.0.0.1:{port}"]}
    (run_dir / "bus.json").write_text(json.dumps({"game": game_id, "bus": bus_cfg}))
    worlds, drivers = [], []
    for k, r in enumerate(ROBOTS):
        link = str(run_dir / f"{r}.tty")
        if os.path.lexists(link):
            os.unlink(link)  # a previous run's: its pty is gone
        worlds.append(service_proc(f"world-{r}", "world", run_dir, game_id, bus_cfg, {
            "robot": r, "link": link, "start": p["start"][r], "seed": seed * 10 + k,
            "meas_period": p["meas_period"], "speedup": speedup, "model": "create2"}))
        drivers.append(service_proc(f"irobot-{r}", "irobot", run_dir, game_id, bus_cfg, {
            "robot": r, "port": link, "model": "create2", "mode": "safe",
            # commands come every dT / speedup; the watchdog must outlast a late one
            "watchdog_s": max(0.5, 3 * p["dT"] / speedup)}))
    agents = [service_proc(f"lt-{r}", f"lt-{r}", run_dir, game_id, bus_cfg, p) for r in ROBOTS]
    sup = Supervisor(worlds)
    stop = threading.Event()
    old = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    ref = Referee(p["l"])
    bus = None
    outcome, t_end_s, min_sep = None, None, math.inf
    wall0 = time.monotonic()
    try:
        sup.start_all()
        deadline = time.monotonic() + ready_timeout
        # the drivers need the simulators' ports: start them once the links exist
        while not all((run_dir / f"{r}.tty").exists() for r in ROBOTS):
            sup.poll(False)
            if stop.is_set() or time.monotonic() > deadline or sup.failed:
                print("swerve: error: robot simulators did not start", file=sys.stderr)
                return EXIT_NOT_READY, run_dir
            time.sleep(0.1)
        for pr in drivers + agents:
            sup.add(pr)
        bus = Bus("launcher", game_id, bus_cfg)
        bus.subscribe("world", ref.on_world)
        bus.subscribe("pose", ref.on_pose)
        bus.subscribe("fault", ref.on_fault)
        for r in ROBOTS:
            bus.subscribe(f"robot/{r}/robot", lambda m, r=r: ref.states.__setitem__(r, m))
        need = {"world-evader", "world-pursuer", "lt-evader", "lt-pursuer",
                "robot/evader/irobot", "robot/pursuer/irobot"}
        while not (need <= set(bus.alive_scoped(0.5)) and all(
                getattr(ref.states.get(r), "mode", "") == "safe" for r in ROBOTS)):
            sup.poll(False)
            if stop.is_set() or time.monotonic() > deadline or sup.failed:
                missing = sorted(need - set(bus.alive_scoped(0.5)))
                print(f"swerve: error: services not ready: {', '.join(missing) or 'robots'}",
                      file=sys.stderr)
                return EXIT_NOT_READY, run_dir
            time.sleep(0.2)
        if not headless:
            print(f"ready: {', '.join(sorted(need))}; turn at y1 = {p['turn_x1']:.2f} m, "
                  f"speedup {speedup:g}", flush=True)
        bus.publish("event", lambda h: M.GameEvent(h, "start", {"params": p}))
        (run_dir / "pids.json").write_text(json.dumps(sup.pids()))  # for fault injection
        wall0 = time.monotonic()
        last_t = -1.0
        last_status = 0.0
        while not stop.is_set():
            if sup.poll(False):
                (run_dir / "pids.json").write_text(json.dumps(sup.pids()))
            lt = ref.latest()
            if lt is not None:
                (te, *e), (tp, *y) = lt
                t = min(te, tp)
                if t > last_t:
                    last_t = t
                    min_sep = min(min_sep, math.hypot(e[0] - y[0], e[1] - y[1]))
                    outcome = judge(e, y, p["l"])
                    if outcome is None and t > p["t_max"]:
                        outcome = "timeout"
                    if outcome is not None:
                        t_end_s = t
                        break
                if not headless and time.monotonic() - last_status > 0.5:
                    last_status = time.monotonic()
                    sys.stdout.write(f"\rt={t:6.1f} s  evader=({e[0]:5.2f},{e[1]:5.2f})  "
                                     f"pursuer=({y[0]:5.2f},{y[1]:5.2f})  "
                                     f"min_sep={min_sep:5.2f} m   ")
                    sys.stdout.flush()
            if time.monotonic() - wall0 > p["t_max"] / speedup + 30.0:
                outcome = "timeout"  # the world stopped reporting: bounded anyway
                break
            time.sleep(0.02)
        wall_s = time.monotonic() - wall0
        if outcome is None:
            outcome = "interrupted"  # SIGINT/SIGTERM before the maneuver was decided
        bus.publish("event", lambda h: M.GameEvent(h, "end", {"by": "referee",
                                                              "outcome": str(outcome)}))
        sup.wait_exit(agents)
        if not headless:
            print()
    finally:
        # drivers before their simulators: a driver whose port vanishes reports a lost link
        sup.stop_all(only=agents + drivers)
        sup.stop_all()
        if bus is not None:
            bus.close()
        router.close()
        for s, h in old.items():
            signal.signal(s, h)
    report = build_report(run_dir, ref, p, sup, outcome, t_end_s, min_sep, wall_s)
    (run_dir / "report.json").write_text(json.dumps(report, indent=1, default=float))
    with ref.lock:  # (t, x1, x2, x3) rows, scenario time
        np.savez(run_dir / "trajectories.npz",
                 **{f"{kind}_{r}": np.array(src[r]).reshape(-1, 4)
                    for kind, src in (("true", ref.truth), ("ekf", ref.est)) for r in ROBOTS},
                 faults=np.array([(t, x1, x2) for who, t, x1, x2 in ref.faults
                                  if who == "pursuer"]).reshape(-1, 3))
    try:
        draw(run_dir, ref, p, report)
    except Exception as exc:  # a picture must not lose the report
        print(f"swerve: warning: picture not drawn: {exc}", file=sys.stderr)
    return (EXIT_SERVICE_FAILED if sup.failed else EXIT_OK), run_dir


def _ekf_error(truth: list, est: list) -> dict:
    """|estimate - truth| at each estimate, truth interpolated in scenario time."""
    if len(truth) < 2 or not est:
        return summary([])
    tr, es = np.array(truth), np.array(est)
    x1 = np.interp(es[:, 0], tr[:, 0], tr[:, 1])
    x2 = np.interp(es[:, 0], tr[:, 0], tr[:, 2])
    return summary(list(np.hypot(es[:, 1] - x1, es[:, 2] - x2)))


def build_report(run_dir: Path, ref: Referee, p: dict, sup: Supervisor, outcome: str | None,
                 t_end: float | None, min_sep: float, wall_s: float) -> dict:
    ev, pu = read_stats(run_dir, "lt-evader"), read_stats(run_dir, "lt-pursuer")
    drivers = {}
    for r in ROBOTS:
        st = read_stats(run_dir, f"irobot-{r}")
        stream = st.get("stream") or {}
        # the driver's counts are its last incarnation's (see restarts); the simulator's count
        # is every frame the robot sent
        drivers[r] = {"frames": stream.get("frames"), "bytes_dropped": stream.get("bytes_dropped"),
                      "sim_frames_sent": read_stats(run_dir, f"world-{r}").get("sim", {}).get(
                          "frames"),
                      "bad_checksum": stream.get("bad_checksum"),
                      "reconnects": st.get("reconnects"), "watchdog_stops": st.get("watchdog_stops"),
                      "faults": st.get("faults"), "rejected": st.get("rejected")}
    with ref.lock:
        faults = list(ref.faults)
        err = {r: _ekf_error(ref.truth[r], ref.est[r]) for r in ROBOTS}
    first_fault = next((t for who, t, *_ in faults if who == "pursuer"), None)
    return {
        "outcome": outcome,  # success | collision | left_road | timeout | interrupted
        "min_separation_m": None if not math.isfinite(min_sep) else min_sep,
        "maneuver_time_s": t_end if outcome == "success" else None,
        "plan_ms": ev.get("plan_ms", summary([])),
        "drivers": drivers,
        "t_fault_s": first_fault,
        "t_star_s": ev.get("t_star"),
        "plans_against_pursuer": ev.get("plans_against_pursuer"),
        "ekf_error_m": err,
        "tick_misses": {"lt-evader": ev.get("tick_misses"), "lt-pursuer": pu.get("tick_misses"),
                        **{f"world-{r}": read_stats(run_dir, f"world-{r}").get("tick_misses")
                           for r in ROBOTS}},
        "stale_ranges": {"lt-evader": ev.get("stale_ranges"), "lt-pursuer": pu.get("stale_ranges")},
        "wall_s": wall_s,
        "restarts": {pr.name: pr.restarts for pr in sup.procs},
        "failed": sup.failed,
        "params": {k: v for k, v in p.items() if k != "cricket_map"},
    }


def draw(run_dir: Path, ref: Referee, p: dict, report: dict) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with ref.lock:
        truth = {r: np.array(v) for r, v in ref.truth.items() if v}
        est = {r: np.array(v) for r, v in ref.est.items() if v}
    fig, ax = plt.subplots(figsize=(9, 4.6), dpi=110)
    ax.axhspan(ROAD_X2[0], ROAD_X2[1], color="0.93")
    ax.axhline(EVADER_LANE[1], color="0.5", ls="--", lw=0.8)
    for r, c in (("evader", "tab:red"), ("pursuer", "tab:blue")):
        if r in truth:
            tr = truth[r]
            ax.plot(tr[:, 1], tr[:, 2], "-", color=c, lw=1.6, label=f"{r} (true)")
            ax.plot(tr[0, 1], tr[0, 2], "o", color=c)
        if r in est:
            ax.plot(est[r][:, 1], est[r][:, 2], ":", color=c, lw=1, label=f"{r} (EKF)")
    if "evader" in truth and "pursuer" in truth:  # the closest approach
        e, y = truth["evader"], truth["pursuer"]
        yi = np.column_stack([np.interp(e[:, 0], y[:, 0], y[:, k]) for k in (1, 2)])
        k = int(np.argmin(np.hypot(*(e[:, 1:3] - yi).T)))
        for c in (e[k, 1:3], yi[k]):
            ax.add_patch(plt.Circle(c, p["l"] / 2, fill=False, color="k", lw=0.7))
    ax.axvline(p["turn_x1"], color="tab:blue", ls=":", lw=0.7)
    ax.set_aspect("equal")
    ax.set_xlim(-0.3, 6.0)
    ax.set_ylim(-1.5, 2.6)
    ax.set_xlabel("x1 (m)")
    ax.set_ylabel("x2 (m)")
    sep = report["min_separation_m"]
    ax.set_title(f"Fig. 7.10-like: {report['outcome']}, min separation "
                 f"{sep if sep is None else round(sep, 2)} m (l = {p['l']} m), "
                 f"turn at {p['turn_x1']:.2f} m")
    ax.legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    fig.savefig(run_dir / "trajectory.png")
    plt.close(fig)
