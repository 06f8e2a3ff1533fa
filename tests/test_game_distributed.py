"""The game as real processes over real Zenoh sessions on loopback (timing-latency tests).

Bounds are of the right order of magnitude for a noisy 2-core CI machine; exact figures belong
to tests/bench."""

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from helpers import rt_allowed, wait_until


REQUIRED = {"captured", "capture_time_s", "update_ms", "latency_ms",
            "e2e_estimate_to_partition_ms", "e2e_parts_ms", "update_wake_ms", "tick_jitter_ms",
            "deadline_misses", "messages", "params"}


def swerve_run(out: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "swerve.services.cli", "run", "--headless",
                             "--out", str(out), "--time-limit", "90", *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def wait_for(path: Path, timeout: float) -> bool:
    return wait_until(path.exists, timeout, 0.1)


@pytest.mark.e2e
def test_game_keeps_pace_and_ends_in_capture(tmp_path):
    p = swerve_run(tmp_path / "run")
    out, err = p.communicate(timeout=400)
    assert p.returncode == 0, err[-2000:]
    rep = json.loads((tmp_path / "run" / "report.json").read_text())
    assert REQUIRED <= set(rep)
    assert rep["captured"] is True and 0 < rep["capture_time_s"] < 90
    # the plant kept wall-clock pace: a 10 Hz tick lands within a few ms of its deadline
    assert rep["tick_jitter_ms"]["p99"] < 20.0
    assert rep["deadline_misses"] <= 3
    # every control message was stamped and arrived in well under one control period
    for topic in ("u@plant", "d@plant", "measurement@pursuer", "truth@evader"):
        lat = rep["latency_ms"][topic]
        assert lat["n"] > 10 and lat["p50"] < 20.0, (topic, lat)
    assert rep["update_ms"]["n"] > 5
    assert rep["e2e_estimate_to_partition_ms"]["n"] > 5
    # the pursuer predicts with the u the plant held (estimator.ControlHold): once the average
    # has settled v_hat stays near ve = 1 (this seed reached 2.4 when it used the u just decided)
    est = np.load(tmp_path / "run" / "trajectories.npz")["estimates"]
    assert est[est[:, 0] >= 3.0, 1].max() < 1.5, est[:, 1].max()
    # Fig. 5.9 at run time: every update's partition was checked against Theorem 10
    th = rep["thm10"]
    assert th["ok"] + th["failed"] == rep["update_ms"]["n"] and th["ok"] > 0, th
    assert rep["check_ms"]["n"] == rep["update_ms"]["n"]
    # issue 10 item 7: between estimates the service computed updates ahead, and estimates
    # landed on them (control_update.work_ahead)
    ahead, starts = rep["ahead"], rep["update_starts"]
    assert ahead["ms"]["n"] == starts["ahead"] > 0 and ahead["failures"] == 0, ahead
    assert 0 < starts["ahead_hits"] <= starts["reused"], starts
    # real time (services/realtime): the launcher, its router and the services on SCHED_RR,
    # the work ahead off it (where it may: CI runs as root; elsewhere every node says "other")
    want = "rr 10" if rt_allowed() else "other"
    assert set(rep["sched"].values()) == {want}, rep["sched"]
    assert ahead["sched"] == "other", ahead
    for topic in ("truth", "measurement", "u", "d", "estimate", "partition"):
        assert rep["messages"][topic]["rejected"] == 0
    assert (tmp_path / "run" / "trajectory.png").stat().st_size > 10_000
    assert (tmp_path / "run" / "partitions.png").stat().st_size > 10_000
    # issue 15 item 6: a clean run leaves no empty file, no traceback in any log (the
    # pursuer's `session closed` at shutdown), nothing on the console, a rounded report
    run = tmp_path / "run"
    assert [f.name for f in run.iterdir() if f.stat().st_size == 0] == []
    for log in [*run.glob("*.log"), *run.glob("*.out")]:
        text = log.read_text()
        assert "Traceback" not in text and " ERROR " not in text, (log.name, text[-1000:])
    assert err.strip() == "", err[-2000:]
    text = (run / "report.json").read_text()
    assert rep["capture_time_s"] == round(rep["capture_time_s"], 3)
    assert all(v is None or v == round(v, 3) for v in rep["update_ms"].values())
    assert "00000000" not in text and "99999999" not in text


@pytest.mark.e2e
def test_case_i_captures_in_the_time_of_the_converged_v_star(tmp_path):
    """Information case (i) live (issue 10 item 6): the pursuer's minimax law on the refined V*
    (services/pursuit/value_cache) at the lead state against the evader's Eq. 6.20 captures from
    the default x0 = (2, 0) within 1 s of the converged V*(x0) (grid 801's, 6.32 s; measured 6.5 s
    in 3 seeds). At the truth itself -- the wiring before -- the one-tick hold made it lose loops
    from that start (live 21.9 s and 8.7 s; not captured in 60 s in the replica: fails)."""
    p = swerve_run(tmp_path / "run", "--case", "i")
    out, err = p.communicate(timeout=400)
    assert p.returncode == 0, err[-2000:]
    rep = json.loads((tmp_path / "run" / "report.json").read_text())
    data = np.load(Path(__file__).parent / "data" / "hji_reference.npz")
    v = float(data["V101"][60, 50])  # the grid-101 node (2, 0)
    assert rep["params"]["x0"] == [2.0, 0.0] and v == pytest.approx(6.32, abs=0.01)
    assert rep["captured"] is True and abs(rep["capture_time_s"] - v) <= 1.0, rep["capture_time_s"]


@pytest.mark.e2e
def test_the_evader_of_v_star_is_not_caught_before_v_star(tmp_path):
    """The evader's Eq. 6.20 heading is chosen where it will act, one tick after the truth it
    reads (services/pursuit/evader.py): then no pursuer catches it before V*(x0) (grid 101's
    6.32 s at (2, 0); seed 1 measured 10.0 s). Chosen at the truth itself -- the wiring before
    -- seed 1's evader turned one tick late near the disc and was caught at 1.0 s (fails)."""
    p = swerve_run(tmp_path / "run", "--seed", "1")
    out, err = p.communicate(timeout=400)
    assert p.returncode == 0, err[-2000:]
    rep = json.loads((tmp_path / "run" / "report.json").read_text())
    v = float(np.load(Path(__file__).parent / "data" / "hji_reference.npz")["V101"][60, 50])
    assert rep["params"]["x0"] == [2.0, 0.0] and rep["captured"] is True
    assert rep["capture_time_s"] >= v - 0.5, (rep["capture_time_s"], v)


@pytest.mark.e2e
def test_killed_update_and_foreign_messages_do_not_stop_the_game(tmp_path):
    import zenoh

    from swerve.services.bus import session_config

    run = tmp_path / "run"
    p = swerve_run(run)
    try:
        assert wait_for(run / "pids.json", 120) and wait_for(run / "bus.json", 5)
        # wait until the game is running (the plant has published truth)
        bus = json.loads((run / "bus.json").read_text())
        s = zenoh.open(session_config(**bus["bus"]))
        seen = threading.Event()
        sub = s.declare_subscriber(f"swerve/{bus['game']}/truth", lambda _: seen.set())
        assert seen.wait(300), "the game did not start"
        time.sleep(3.0)
        pid = json.loads((run / "pids.json").read_text())["control-update"]
        os.kill(pid, signal.SIGKILL)
        for topic in ("truth", "measurement", "estimate", "u", "d", "partition", "event"):
            s.put(f"swerve/{bus['game']}/{topic}", b"\x93not a swerve message")
        s.put(f"swerve/{bus['game']}/u", b"\x97\x01\xa4Nope\xa1x\x01\xcb" + b"\x00" * 8)
        sub.undeclare()
        s.close()
        out, err = p.communicate(timeout=400)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 0, err[-2000:]
    # the restart on the console with its cause (issue 15 item 6)
    assert "swerve: warning: control-update killed by SIGKILL; restart 1 of 5" in err, err
    rep = json.loads((run / "report.json").read_text())
    assert rep["restarts"]["control-update"] >= 1
    assert rep["captured"] is True
    rejected = {t: m["rejected"] for t, m in rep["messages"].items()}
    for topic in ("truth", "measurement", "estimate", "u", "d", "partition", "event"):
        assert rejected.get(topic, 0) >= 1, rejected
    # the restarted control-update published again
    cu = json.loads((run / "control-update.json").read_text())
    assert cu["update_ms"]["n"] > 0


@pytest.mark.e2e
def test_ctrl_c_is_exit_130_and_the_report_says_interrupted(tmp_path):
    """SIGINT (Ctrl-C) mid-game: the launcher stops its services cleanly, exit 130, the
    report says `interrupted: true`; no traceback anywhere."""
    run = tmp_path / "run"
    p = swerve_run(run)
    try:
        assert wait_until(lambda: (run / "truth.csv").exists() and
                          (run / "truth.csv").stat().st_size > 200, 300, 0.2)
        p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 130, err[-2000:]
    rep = json.loads((run / "report.json").read_text())
    assert rep["interrupted"] is True and rep["exit_code"] == 130
    assert "Traceback" not in err
    for log in run.glob("*.log"):
        assert "Traceback" not in log.read_text(), log.name
