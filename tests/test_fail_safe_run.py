"""Issue 17 end to end, real processes over real Zenoh on loopback: a killed plant's game goes
on from where it was, a SIGKILLed launcher leaves no service running and leaves its data, the
manual e-stop stops both robots of the left turn and ends the game with a reason."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from helpers import wait_until
from swerve.services.failsafe import LEASE_MS

SW = [sys.executable, "-m", "swerve.services.cli"]


def _state(pid: int) -> str | None:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0]
    except OSError:
        return None


def _rows(path: Path) -> int:
    try:
        return len(path.read_text().splitlines()) - 1
    except OSError:
        return 0


def _kill_all(pids) -> None:
    for pid in pids:
        try:
            os.kill(pid, signal.SIGKILL)
        except OSError:
            pass


@pytest.mark.e2e
def test_a_killed_plant_resumes_the_game_and_counts_add_up(tmp_path):
    run = tmp_path / "run"
    p = subprocess.Popen([*SW, "run", "--headless", "--no-figures", "--out", str(run),
                          "--x0", "6", "6", "--time-limit", "60"], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    pids: dict = {}
    try:
        assert wait_until(lambda: _rows(run / "truth.csv") > 25 and (run / "pids.json").exists(),
                          300, 0.1)
        pids = json.loads((run / "pids.json").read_text())
        os.kill(pids["plant"], signal.SIGKILL)
        out, err = p.communicate(timeout=200)
    finally:
        if p.poll() is None:
            p.kill()
        _kill_all(pids.values())
    assert p.returncode == 0, err[-1500:]
    rep = json.loads((run / "report.json").read_text())
    assert rep["restarts"]["plant"] == 1
    assert rep["captured"] is True, rep  # the game went on from the last state, not silently
    plant = json.loads((run / "plant.json").read_text())
    assert plant["incarnation"] == 2 and plant["resumed_at_s"] > 2.0
    # the restarted plant counts what its predecessor sent: every truth tick of the game
    ticks = round(rep["capture_time_s"] / 0.1) + 1
    assert plant["messages"]["truth"]["sent"] >= ticks - 15, (plant["messages"], ticks)
    rows = [line.split(",") for line in (run / "truth.csv").read_text().splitlines()[1:]]
    ts = sorted({round(float(r[0]), 1) for r in rows})
    assert ts[0] == 0.0 and ts[-1] >= rep["capture_time_s"] - 0.11
    gaps = [b - a for a, b in zip(ts, ts[1:])]
    assert max(gaps) < 0.25, max(gaps)  # no jump in game time: resumed, not restarted at 0


@pytest.mark.e2e
def test_a_sigkilled_launcher_leaves_no_service_and_its_data(tmp_path):
    run = tmp_path / "run"
    p = subprocess.Popen([*SW, "run", "--headless", "--no-figures", "--out", str(run),
                          "--x0", "6", "6"],
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    pids: dict = {}
    try:
        assert wait_until(lambda: _rows(run / "truth.csv") > 20 and (run / "pids.json").exists(),
                          300, 0.1)
        pids = json.loads((run / "pids.json").read_text())
        p.kill()
        p.wait()
        t0 = time.monotonic()
        assert wait_until(lambda: all(_state(q) in (None, "Z") for q in pids.values()), 5, 0.02)
        took = time.monotonic() - t0
    finally:
        if p.poll() is None:
            p.kill()
        _kill_all(pids.values())
    assert took < 2.0, took
    assert _rows(run / "truth.csv") > 20  # the trajectory so far
    # the plant writes its stats every second of game time; the others on their clean stop
    # (SIGTERM from the kernel), which the 1.5 s backstop may cut short on a loaded machine
    plant = json.loads((run / "plant.json").read_text())
    assert plant["messages"]["truth"]["sent"] >= 10


@pytest.mark.e2e
def test_estop_stops_both_robots_within_half_a_second_and_ends_the_game(tmp_path):
    import zenoh

    from swerve.common import messages as M
    from swerve.services.bus import session_config

    run = tmp_path / "run"
    p = subprocess.Popen([*SW, "run", "--headless", "--no-figures", "--scenario", "left-turn",
                          "--speedup", "8", "--seed", "1", "--out", str(run)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    poses: dict = {"evader": [], "pursuer": []}
    seen_estop: list = []
    lock = threading.Lock()
    s = subs = None
    try:
        assert wait_until(lambda: (run / "bus.json").exists(), 120, 0.1)
        bus = json.loads((run / "bus.json").read_text())
        s = zenoh.open(session_config(**bus["bus"]))
        root = f"swerve/{bus['game']}/"

        def on_world(sample) -> None:
            m = M.decode(sample.payload.to_bytes(), M.WorldPose)
            with lock:
                poses[m.robot].append((time.monotonic(), m.x1, m.x2))
        subs = [s.declare_subscriber(root + "world", on_world),
                s.declare_subscriber(root + "**/estop",
                                     lambda _: seen_estop.append((time.monotonic(),
                                                                  time.time())))]
        def moving() -> bool:  # both robots well under way
            with lock:
                return all(len(r) > 2 and math.hypot(r[-1][1] - r[0][1],
                                                     r[-1][2] - r[0][2]) > 0.3
                           for r in poses.values())
        assert wait_until(moving, 200, 0.1)
        q = subprocess.run([*SW, "stop", "--run", str(run), "--reason", "test"],
                           capture_output=True, text=True, timeout=60)
        assert q.returncode == 0, q.stderr
        assert "ended (estop: test)" in q.stdout, q.stdout
        time.sleep(1.0)
        out, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
        if subs:
            for x in subs:
                x.undeclare()
        if s is not None:
            s.close()
    assert seen_estop
    t0, t0_wall = seen_estop[0]
    for robot, rows in poses.items():
        after = [r for r in rows if r[0] >= t0]
        # standing still from the first pose 0.5 s after the e-stop on (< 2 mm in all): the
        # world stops publishing as the run ends ~0.7-1 s after the e-stop, so a few poses
        # (at 8x speed a moving robot covers ~20 mm between two of them)
        still = [r for r in after if r[0] >= t0 + 0.5]
        assert len(still) >= 3, (robot, len(still))
        moved = math.hypot(still[-1][1] - still[0][1], still[-1][2] - still[0][2])
        assert moved < 0.002, (robot, moved)
        before = [r for r in rows if t0 - 1.0 <= r[0] < t0]
        assert math.hypot(before[-1][1] - before[0][1], before[-1][2] - before[0][2]) > 0.05
    # the robots' side (each simulator's own record, every 15 ms): wheels at 0 within 0.1 s
    # of the e-stop and never driven again -- the drivers refuse the agents' drive commands
    from swerve.sim.oi.pty import read_record
    for robot in poses:
        rows = read_record(str(run / f"robot-sim-{robot}.csv"))
        assert any(r[2] or r[3] for r in rows if t0_wall - 0.5 <= r[0] < t0_wall)
        moving = [r for r in rows if r[0] >= t0_wall and (r[2] or r[3])]
        assert not moving or moving[-1][0] - t0_wall < 0.1, (robot, moving[-1][0] - t0_wall)
        drv = json.loads((run / f"irobot-{robot}.json").read_text())
        assert drv["estop"]["reason"] == "test", drv["estop"]
    assert p.returncode == 130, err[-1500:]
    rep = json.loads((run / "report.json").read_text())
    assert rep["outcome"] == "estop" and rep["interrupted"] is True
    assert rep["reason"] == "estop: test"


def _frozen_run(args: list, ready, run: Path, seconds: float = 2.5) -> tuple[int, str, float]:
    """`swerve run --headless --out RUN ARGS`; once ready(), its launcher SIGSTOPped for
    `seconds` (its in-process router with it), then let go on to its end. Returns (exit
    code, stderr, wall time of the freeze); every process of it is gone on the way out."""
    p = subprocess.Popen([*SW, "run", "--headless", "--no-figures", "--out", str(run), *args],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    pids: dict = {}
    try:
        assert wait_until(ready, 300, 0.1)
        pids = json.loads((run / "pids.json").read_text())
        p.send_signal(signal.SIGSTOP)
        t_stop = time.time()
        time.sleep(seconds)
        p.send_signal(signal.SIGCONT)
        _, err = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            p.send_signal(signal.SIGCONT)
            p.kill()
        _kill_all(pids.values())
    return p.returncode, err, t_stop


def _router_losses(run: Path, names, t_stop: float) -> dict:
    """name -> seconds from the freeze to when that node saw its router gone."""
    out = {}
    for n in names:
        st = json.loads((run / f"{n}.json").read_text())
        lost = [o["lost_wall"] for o in st.get("router_outages") or []
                if o["lost_wall"] >= t_stop]
        out[n] = lost[0] - t_stop if lost else None
    return out


@pytest.mark.e2e
def test_a_frozen_launcher_is_seen_by_its_nodes_and_ends_the_game_with_the_reason(tmp_path):
    """SIGSTOP the pursuit launcher 2.5 s: every node sees its router gone within the lease,
    the plant halts the game there, and on the resume the referee ends it (exit 3, the reason
    in report.json) instead of playing on stale state; nothing is restarted."""
    run = tmp_path / "run"
    rc, err, t_stop = _frozen_run(
        ["--x0", "6", "6", "--time-limit", "60"], run=run,
        ready=lambda: _rows(run / "truth.csv") > 20 and (run / "pids.json").exists())
    assert rc == 3, err[-1500:]
    rep = json.loads((run / "report.json").read_text())
    assert "the launcher stood still for" in rep["reason"], rep["reason"]
    assert rep["captured"] is False and rep["exit_code"] == 3
    assert not any(rep["restarts"].values()), rep["restarts"]
    seen = _router_losses(run, ("plant", "pursuer", "control-update", "evader"), t_stop)
    assert all(s is not None and s < 2.0 for s in seen.values()), seen
    plant = json.loads((run / "plant.json").read_text())
    ts = [float(r.split(",")[0]) for r in (run / "truth.csv").read_text().splitlines()[1:]]
    # halted within the lease (+ its poll) of the freeze: a short open-loop stretch (truth the
    # frozen launcher did not take in), then no game time after it -- the game was not resumed
    assert plant["halted_at_s"] is not None, plant
    assert max(ts) <= plant["halted_at_s"], (max(ts), plant["halted_at_s"])
    assert plant["halted_at_s"] - max(ts) < (LEASE_MS / 1000 + 0.5) * 1.5, (max(ts), plant)


@pytest.mark.e2e
def test_a_frozen_launchers_robots_stop_and_do_not_start_again(tmp_path):
    """The left turn at speedup 8, its launcher SIGSTOPped 2.5 s: in each simulator's own
    record the wheels are at 0 within a second of the freeze (the drivers' watchdogs, then
    the router loss) and never turn again -- the drivers refuse the drive commands of the
    game that would go on after the resume; the game ends with the reason, exit 3."""
    from swerve.sim.oi.pty import read_record
    run = tmp_path / "run"

    def moving() -> bool:  # both robots under way for a while
        try:
            rows = [read_record(str(run / f"robot-sim-{r}.csv")) for r in ("evader", "pursuer")]
        except OSError:
            return False
        return (run / "pids.json").exists() and all(
            sum(1 for x in rs if x[2] or x[3]) > 60 for rs in rows)
    rc, err, t_stop = _frozen_run(["--scenario", "left-turn", "--speedup", "8", "--seed", "1"],
                                  run=run, ready=moving)
    assert rc == 3, err[-1500:]
    rep = json.loads((run / "report.json").read_text())
    assert rep["outcome"] == "failed" and "the launcher stood still for" in rep["reason"], rep
    for robot in ("evader", "pursuer"):
        rows = [x for x in read_record(str(run / f"robot-sim-{robot}.csv")) if x[0] >= t_stop]
        stop = next(x[0] for x in rows if not (x[2] or x[3]))
        assert stop - t_stop < 1.0, (robot, stop - t_stop)
        again = [x[0] - t_stop for x in rows if x[0] > stop and (x[2] or x[3])]
        assert not again, (robot, again[:3])  # stopped for good, also after the resume
        drv = json.loads((run / f"irobot-{robot}.json").read_text())
        assert drv["router_halt"]["at_wall"] is not None, drv
        assert 0 < drv["router_halt"]["at_wall"] - t_stop < 2.0
