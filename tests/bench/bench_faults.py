"""Fault matrix (issue 17 item 9): kill (SIGKILL) and freeze (SIGSTOP 3 s, then SIGCONT) each
service in turn mid-game, for the pursuit game and the left turn, and the launcher itself.

    python tests/bench/bench_faults.py [--scenario pursuit left-turn] [--fault kill stop]
                                       [--only NAME ...] [--at S] [--speedup K]

Each row is one real `swerve run --headless` (a Zenoh router in its launcher, every service
its own process). A monitor session joins the game from its bus.json and records, counted
from the moment of the fault:
  detected   the service's liveliness token vanished (what a watcher of the bus sees)
  restarted  a new process of it is alive on the bus again (pids.json + liveliness)
  stopped    left turn: the robot the service drives or simulates stands still (its true
             pose from the simulator moves < 2 mm in 0.1 s); "no" with the distance it drove
             in the next 5 s if it did not
  outcome    the report's captured/outcome, the exit code, the reason if any
  lost       sequence gaps the monitor saw in the plant's truth (pursuit) or the simulators'
             true poses (left turn); `dropped`: the report's sum of every receiver's gaps
For the launcher's kill row: how long its services outlived it, and whether the run folder still
holds a usable trajectory/report; its stop row (`--freeze S`, default 3): when each node saw its
router gone, what the robots did (the simulators' own records), how soon after the resume the
run ended and how. Rows are appended to tests/bench/out/faults.json as they finish.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parents[1]))
from helpers import wait_until  # noqa: E402  (the tests' bounded poll)

OUT = Path(__file__).parent / "out"
PURSUIT = ("plant", "pursuer", "control-update", "evader")
LEFT_TURN = ("world-evader", "world-pursuer", "irobot-evader", "irobot-pursuer", "lt-evader",
             "lt-pursuer")
FREEZE_S = 3.0


def alive_key(name: str) -> str:
    """The liveliness name a node shows under (drivers live under their robot's scope)."""
    return f"robot/{name[7:]}/irobot" if name.startswith("irobot-") else name


def robot_of(name: str) -> str | None:
    for r in ("evader", "pursuer"):
        if name.endswith("-" + r):
            return r
    return None


class Monitor:
    """A client session on the game's router: liveliness, true states, events."""

    def __init__(self, run_dir: Path) -> None:
        import zenoh

        from swerve.common import messages as M
        from swerve.services.bus import session_config

        self.M = M
        self._PUT = zenoh.SampleKind.PUT
        bus = json.loads((run_dir / "bus.json").read_text())
        self.game = bus["game"]
        self.session = zenoh.open(session_config(**bus["bus"]))
        self.lock = threading.Lock()
        self.alive_log: list = []  # (t_mono, name, alive)
        self.truth: list = []  # pursuit: (t_mono, t_game)
        self.world: dict = {"evader": [], "pursuer": []}  # (t_mono, x1, x2)
        self.started = threading.Event()
        self.ended = threading.Event()
        self.events: list = []
        self.last_seq: dict = {}
        self.lost = 0  # messages of the stream (truth / world) this monitor never got
        prefix = self.prefix = f"swerve/{self.game}/"
        self._subs = [
            self.session.liveliness().declare_subscriber(prefix + "**/alive/*", self._on_alive,
                                                         history=True),
            self.session.declare_subscriber(prefix + "truth", self._on_truth),
            self.session.declare_subscriber(prefix + "world", self._on_world),
            self.session.declare_subscriber(prefix + "event", self._on_event),
        ]

    def _on_alive(self, sample) -> None:
        key = str(sample.key_expr)[len(self.prefix):]
        scope, _, svc = key.rpartition("alive/")
        with self.lock:
            self.alive_log.append((time.monotonic(), scope + svc,
                                   sample.kind == self._PUT))

    def _decode(self, sample, typ):
        try:
            return self.M.decode(sample.payload.to_bytes(), typ)
        except Exception:
            return None

    def _on_truth(self, sample) -> None:
        m = self._decode(sample, self.M.PlantTruth)
        if m is not None:
            self.started.set()
            with self.lock:
                self.truth.append((time.monotonic(), m.t))
                self._seq(m)

    def _on_world(self, sample) -> None:
        m = self._decode(sample, self.M.WorldPose)
        if m is not None and m.robot in self.world:
            with self.lock:
                self.world[m.robot].append((time.monotonic(), m.x1, m.x2))
                self._seq(m)

    def _seq(self, m) -> None:
        """Sequence gaps per publisher; a lower number is a new incarnation (seq from 1)."""
        last = self.last_seq.get(m.hdr.sender)
        if last is not None and m.hdr.seq > last + 1:
            self.lost += m.hdr.seq - last - 1
        self.last_seq[m.hdr.sender] = m.hdr.seq

    def _on_event(self, sample) -> None:
        m = self._decode(sample, self.M.GameEvent)
        if m is None:
            return
        with self.lock:
            self.events.append((time.monotonic(), m.kind, m.detail))
        if m.kind == "start":
            self.started.set()
        elif m.kind == "end":
            self.ended.set()

    def first_alive_change(self, name: str, alive: bool, after: float) -> float | None:
        with self.lock:
            for t, n, a in self.alive_log:
                if n == name and a == alive and t >= after:
                    return t
        return None

    def robot_stop(self, robot: str, after: float, window: float = 5.0) -> tuple:
        """(time the robot first stood still after `after`, metres it drove in `window`)."""
        with self.lock:
            rows = [r for r in self.world[robot] if after <= r[0] <= after + window]
        stopped = None
        for i, a in enumerate(rows):
            k = next((j for j in range(i + 1, len(rows)) if rows[j][0] >= a[0] + 0.1), None)
            if k is None:
                break
            if math.hypot(rows[k][1] - a[1], rows[k][2] - a[2]) < 0.002:
                stopped = a[0]
                break
        dist = sum(math.hypot(b[1] - a[1], b[2] - a[2]) for a, b in zip(rows, rows[1:]))
        return stopped, dist

    def close(self) -> None:
        for s in self._subs:
            try:
                s.undeclare()
            except Exception:
                pass
        self.session.close()


def _pids(run_dir: Path) -> dict:
    try:
        return json.loads((run_dir / "pids.json").read_text())
    except (OSError, ValueError):
        return {}


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _procs_of(run_dir: Path) -> list[int]:
    """Every process whose command line names this run's folder (its services)."""
    needle = str(run_dir).encode()
    found = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/cmdline", "rb") as f:
                    if needle in f.read():
                        found.append(int(entry))
            except OSError:
                pass
    return found


def _frozen_launcher(run_dir: Path, scenario: str, t0_wall: float, freeze_s: float) -> dict:
    """From the run's files after a frozen launcher: `detected_s` the slowest node's router
    loss after the freeze (each node's `router_outages`), `nodes_detected` how many saw it;
    left turn: `robot_stopped_s` the later robot's wheels at 0 after the freeze, `robot_drove_m`
    the wheel travel of both from the freeze to the end of the record (the simulators' own
    records, robot-sim-<r>.csv), `restarted_driving` whether a robot's wheels turned again after
    they had stopped."""
    nodes = [f.stem for f in sorted(run_dir.glob("*.config.json"))]
    nodes = [n.removesuffix(".config") for n in nodes]
    seen = []
    for n in nodes:
        try:
            st = json.loads((run_dir / f"{n}.json").read_text())
        except (OSError, ValueError):
            continue
        lost = [o["lost_wall"] for o in st.get("router_outages") or []
                if o["lost_wall"] >= t0_wall - 0.5]
        if lost:
            seen.append(lost[0] - t0_wall)
    out = {"detected_s": round(max(seen), 2) if seen else None,
           "nodes_detected": f"{len(seen)}/{len(nodes)}", "freeze_s": freeze_s}
    if scenario != "pursuit":
        from swerve.sim.oi.pty import read_record
        stops, dist, again = [], 0.0, False
        for r in ("evader", "pursuer"):
            rows = [x for x in read_record(str(run_dir / f"robot-sim-{r}.csv"))
                    if x[0] >= t0_wall]
            stop = next((x[0] for x in rows if not (x[2] or x[3])), None)
            stops.append(None if stop is None else stop - t0_wall)
            dist += sum(math.hypot(b[4] - a[4], b[5] - a[5]) for a, b in zip(rows, rows[1:]))
            again = again or (stop is not None and any(x[2] or x[3] for x in rows
                                                       if x[0] > stop))
        out["robot_stopped_s"] = (None if None in stops else round(max(stops), 2))
        out["robot_drove_m"] = round(dist / 1000.0, 3)
        out["restarted_driving"] = again
    return out


def one_run(scenario: str, target: str, fault: str, at: float, speedup: float,
            seed: int, freeze_s: float = FREEZE_S) -> dict:
    tmp = Path(tempfile.mkdtemp(prefix=f"faults-{target}-{fault}-"))
    run_dir = tmp / "run"
    cmd = [sys.executable, "-m", "swerve.services.cli", "run", "--headless", "--out",
           str(run_dir), "--seed", str(seed)]
    if scenario == "left-turn":
        cmd += ["--scenario", "left-turn", "--speedup", f"{speedup:g}"]
    else:
        cmd += ["--time-limit", "60", "--x0", "6", "6"]  # a long game: capture after ~10 s
    row = {"scenario": scenario, "target": target, "fault": fault}
    launcher = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                cwd=tmp)
    mon = None
    try:
        if not wait_until(lambda: (run_dir / "bus.json").exists(), 60):
            row["outcome"] = "no bus.json"
            return row
        mon = Monitor(run_dir)
        if not mon.started.wait(300):
            row["outcome"] = "never started"
            return row
        time.sleep(at)
        if mon.ended.is_set():
            row["outcome"] = f"ended before the fault: {mon.events[-1][1:]}"
            return row
        pids = _pids(run_dir)
        if target == "launcher" and fault == "stop":
            # frozen launcher: its router (in-process) stops with it -- when each node saw
            # its router gone (services/failsafe.RouterWatch, in its stats), what the robots
            # did (each simulator's own record), how the game ended after the resume
            t0_wall = time.time()
            launcher.send_signal(signal.SIGSTOP)
            time.sleep(freeze_s)
            launcher.send_signal(signal.SIGCONT)
            t_cont = time.monotonic()
            try:
                launcher.wait(60)
                row["ended_after_resume_s"] = round(time.monotonic() - t_cont, 2)
            except subprocess.TimeoutExpired:
                pass
            row.update(_frozen_launcher(run_dir, scenario, t0_wall, freeze_s))
        elif target == "launcher":
            victims = [pids[n] for n in pids]
            t0 = time.monotonic()
            launcher.send_signal(signal.SIGKILL)
            wait_until(lambda: not any(_alive(p) for p in victims), 10)
            left = [p for p in victims if _alive(p)]
            row["services_outlived_s"] = (None if left else round(time.monotonic() - t0, 2))
            row["orphans_after_10s"] = len(left)
        else:
            pid = pids[target]
            name = alive_key(target)
            t0 = time.monotonic()
            os.kill(pid, signal.SIGKILL if fault == "kill" else signal.SIGSTOP)
            if fault == "stop":
                time.sleep(FREEZE_S)
                try:
                    os.kill(pid, signal.SIGCONT)
                except ProcessLookupError:
                    pass  # the supervisor killed the frozen process
            wait_until(lambda: _pids(run_dir).get(target) not in (None, pid) and
                  mon.first_alive_change(name, True, t0) is not None, 30)
            lost = mon.first_alive_change(name, False, t0)
            back = mon.first_alive_change(name, True, t0)
            row["detected_s"] = None if lost is None else round(lost - t0, 2)
            new_pid = _pids(run_dir).get(target)
            row["restarted_s"] = (round(back - t0, 2) if back is not None and new_pid != pid
                                  else None)
            robot = robot_of(target) if scenario == "left-turn" else None
            if robot is not None:
                time.sleep(max(0.0, t0 + 5.0 - time.monotonic()))
                stopped, dist = mon.robot_stop(robot, t0)
                row["robot_stopped_s"] = None if stopped is None else round(stopped - t0, 2)
                row["robot_drove_m"] = round(dist, 3)
        try:
            _, err = launcher.communicate(timeout=240)
        except subprocess.TimeoutExpired:
            launcher.kill()
            _, err = launcher.communicate()
            err = "timeout\n" + err
        row["exit"] = launcher.returncode
        row["stderr"] = err.strip().splitlines()[-1][:200] if err.strip() else ""
        rep = {}
        try:
            rep = json.loads((run_dir / "report.json").read_text())
        except (OSError, ValueError):
            pass
        row["report"] = bool(rep)
        row["trajectory"] = (run_dir / "trajectories.npz").exists()
        if scenario == "pursuit":
            ct = rep.get("capture_time_s")
            row["outcome"] = (f"captured {ct:.1f} s" if rep.get("captured")
                              else ("not captured" if rep else "no report"))
        else:
            row["outcome"] = rep.get("outcome", "no report")
        row["lost"] = mon.lost
        row["dropped"] = sum(m.get("dropped", 0) for m in rep.get("messages", {}).values())
        row["restarts"] = rep.get("restarts", {}).get(target)
        row["reason"] = rep.get("reason") or rep.get("failed") or None
        row["interrupted"] = rep.get("interrupted")
        return row
    finally:
        if mon is not None:
            mon.close()
        if launcher.poll() is None:
            launcher.send_signal(signal.SIGCONT)
            launcher.kill()
            launcher.wait()
        for pid in _procs_of(run_dir):  # what a broken launcher left behind: ours to end
            try:
                os.kill(pid, signal.SIGCONT)
                os.kill(pid, signal.SIGKILL)
            except OSError:
                pass


def fmt(v) -> str:
    return "-" if v is None else str(v)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenario", nargs="+", default=["pursuit", "left-turn"],
                    choices=("pursuit", "left-turn"))
    ap.add_argument("--fault", nargs="+", default=["kill", "stop"], choices=("kill", "stop"))
    ap.add_argument("--only", nargs="+", help="these targets only")
    ap.add_argument("--at", type=float, default=3.0, help="seconds after the start")
    ap.add_argument("--speedup", type=float, default=8.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--freeze", type=float, default=FREEZE_S,
                    help="seconds the launcher is stopped (SIGSTOP) in its stop row")
    ap.add_argument("--out", type=Path, default=OUT / "faults.json")
    a = ap.parse_args()
    rows = []
    a.out.parent.mkdir(parents=True, exist_ok=True)
    for scenario in a.scenario:
        targets = (*(PURSUIT if scenario == "pursuit" else LEFT_TURN), "launcher")
        for target in targets:
            if a.only and target not in a.only:
                continue
            for fault in a.fault:
                row = one_run(scenario, target, fault, a.at, a.speedup, a.seed,
                              a.freeze if target == "launcher" else FREEZE_S)
                row["load"] = open("/proc/loadavg").read().split()[0]
                rows.append(row)
                a.out.write_text(json.dumps(rows, indent=1))  # as we go
                print(json.dumps(row), flush=True)
    cols = ("scenario", "target", "fault", "detected_s", "restarted_s", "robot_stopped_s",
            "robot_drove_m", "restarted_driving", "services_outlived_s", "ended_after_resume_s",
            "outcome", "exit", "lost", "dropped", "load")
    print("| " + " | ".join(cols) + " |")
    print("|" + "---|" * len(cols))
    for r in rows:
        print("| " + " | ".join(fmt(r.get(c)) for c in cols) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
