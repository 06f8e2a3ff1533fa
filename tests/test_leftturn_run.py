"""`swerve run --scenario left-turn` end to end: two OI simulators and two Cricket listener
simulators on their own ptys, the real OI driver and listener driver services on each, the
evader's and the pursuer's agents, all separate processes on a loopback Zenoh router."""

import json
import subprocess
import sys

import numpy as np
import pytest

from helpers import run_cli, wait_until
from swerve.common.leftturn.road import judge_t_a, success_definition
from swerve.hw.oi_packets import PROFILES, Model


def _swerve(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "swerve.services.cli", *args],
                          capture_output=True, text=True, timeout=timeout)


@pytest.mark.e2e
def test_left_turn_on_two_simulated_robots(tmp_path):
    out = tmp_path / "run"
    p = _swerve("run", "--scenario", "left-turn", "--speedup", "8", "--turn-x1", "4.8",
                "--seed", "3", "--headless", "--out", str(out))
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]
    rep = json.loads((out / "report.json").read_text())
    assert rep["outcome"] == "success", rep
    assert rep["min_separation_m"] > 0.4  # l = 0.33; the batch run of this case passes at 0.48
    # judged as the batch is (road.judge_t_a, Sec. 7.2.2's T_a; the end-time check below):
    # the batch run of this case reaches T_a at 71.5 s, a live one at 104.8 s (its tracker
    # swings +-0.4 rad about the lane before it settles within 0.15 rad)
    assert rep["success_definition"] == success_definition(0.33, 400.0)
    assert 60 < rep["maneuver_time_s"] < 135
    # the pursuer broadcast its fault once it began to turn, (5.35 - 4.8) / 0.038 = 14.5 s
    assert rep["t_fault_s"] == pytest.approx(14.5, abs=3.0)
    assert rep["t_star_s"] > rep["t_fault_s"] and rep["plans_against_pursuer"] > 0
    assert rep["plan_ms"]["n"] > 10 and rep["plan_ms"]["p50"] < 50
    assert rep["truth_source"] == {"evader": "sim", "pursuer": "sim"}
    for r in ("evader", "pursuer"):
        drv = rep["drivers"][r]
        assert drv["frames"] > 500 and drv["bytes_dropped"] == 0 and drv["bad_checksum"] == 0
        assert drv["faults"] == [] and drv["reconnects"] == 0
        assert rep["ekf_error_m"][r]["p50"] < 0.05
        # the EKF's ranges came through the listener driver from the simulated listener's
        # bytes: every reception once, none lost to bad lines
        li = rep["listeners"][r]
        assert li["lines"] > 500 and li["bad_lines"] == 0 and li["faults"] == [], li
        world = json.loads((out / f"world-{r}.json").read_text())
        assert world["listener"]["lines"] >= li["lines"]  # it printed them
        agent = json.loads((out / f"lt-{r}.json").read_text())
        # the EKF uses a reception when the map covers that beacon at the estimate (~80 %)
        sent = li["receptions_sent"]
        assert sent <= li["lines"] and 0.6 * sent < agent["ranges_used"] + agent["ekf_rejected"] <= sent
        # ranges keep coming: a tick without one for 2.5 measurement periods is rare -- 0 on a
        # quiet machine; the full suite under nice 15 at load 15-20 saw 3 of ~200 ticks
        assert agent["stale_ranges"] <= 0.02 * agent["tick_jitter_ms"]["n"], agent
    assert rep["failed"] == [] and not any(rep["restarts"].values())
    # the seed's pair (deploy/left-turn.toml: a Roomba 560 evader, a Create pursuer), each
    # driven through its own profile -- as the simulated robot saw the driver's bytes
    for r, model, odometry in (("evader", "roomba500", {43, 44}), ("pursuer", "create", {19, 20})):
        drv, line = rep["drivers"][r], rep["drivers"][r]["sim_line"]
        assert drv["model"] == model == line["model"]
        assert drv["baud"] == line["line_baud"] == line["baud"] == PROFILES[Model(model)].baud
        assert line["bytes_wrong_baud"] == 0 and odometry <= set(line["stream_ids"])
        assert line["opcodes"]["145"] > 100  # Drive Direct, every command period
    assert (out / "trajectory.png").stat().st_size > 20_000
    tr = np.load(out / "trajectories.npz")
    e, y = tr["true_evader"], tr["true_pursuer"]
    # the true poses at the end are in T_a (the referee stopped there), 2 s before they were not
    def judged(t):
        i, j = np.abs(e[:, 0] - t).argmin(), np.abs(y[:, 0] - t).argmin()
        return judge_t_a(e[i, 1:], y[j, 1:3], 0.33, rep["params"]["ve"], rep["params"]["vp"])
    t_end = rep["maneuver_time_s"]
    assert judged(t_end + 0.5) == "success" and judged(t_end - 2.0) is None
    # the evader really drove through its driver: from its start along its lane
    assert e[0, 1] == pytest.approx(0.46, abs=0.02) and e[-1, 1] > 2.8  # batch: 3.14 at T_a
    assert (e[:, 2] > 0.0).all() and (e[:, 2] < 1.07).all()
    # the robots were left stopped in Passive by their drivers
    for r in ("evader", "pursuer"):
        world = json.loads((out / f"world-{r}.json").read_text())
        assert world["final_mode"] == 1 and world["final_wheels_mm_s"] == [0, 0]
        log = out / f"irobot-{r}.log"  # written only when there is something to log
        assert not log.exists() or "Traceback" not in log.read_text()


def _run_and_kill(tmp_path, victim, after_s=4.0, speedup=8):
    """Start the scenario, SIGKILL one node `after_s` into the game, let it finish. The
    restarted process must import, warm up and rejoin while the maneuver is still under way
    (about 115 s of scenario time / speedup): on a loaded 2-core machine that takes 5-10 s."""
    import os
    import signal
    import time
    out = tmp_path / "run"
    p = subprocess.Popen([sys.executable, "-m", "swerve.services.cli", "run", "--scenario",
                          "left-turn", "--speedup", str(speedup), "--turn-x1", "4.8", "--seed", "4",
                          "--headless", "--no-figures", "--out", str(out)], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    try:
        assert wait_until((out / "pids.json").exists, 120, 0.1), "the run never started"
        time.sleep(after_s)
        os.kill(json.loads((out / "pids.json").read_text())[victim], signal.SIGKILL)
        stdout, stderr = p.communicate(timeout=240)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 0, stdout[-2000:] + stderr[-2000:]
    rep = json.loads((out / "report.json").read_text())
    assert rep["restarts"][victim] == 1 and rep["failed"] == []
    assert rep["outcome"] in ("success", "collision", "left_omega")
    return out, rep


@pytest.mark.e2e
def test_left_turn_survives_a_killed_driver(tmp_path):
    """SIGKILL the evader's OI driver mid-maneuver: the robot keeps its last wheel speeds (as a
    real one would), the supervisor restarts the driver, which must take over the robot it finds
    in Safe mode and streaming at the first attempt; the maneuver is still decided."""
    out, rep = _run_and_kill(tmp_path, "irobot-evader")
    assert rep["drivers"]["evader"]["frames"] > 100  # the restarted driver streamed


@pytest.mark.e2e
def test_left_turn_survives_a_killed_agent(tmp_path):
    """SIGKILL the evader's agent mid-maneuver: its restart picks up the game clock from the
    referee's repeated start, its EKF from the driver's odometry, and it drives again."""
    out, rep = _run_and_kill(tmp_path, "lt-evader", after_s=2.0, speedup=4)
    st = json.loads((out / "lt-evader.json").read_text())
    assert st["joined_late"] is True and st["ranges_used"] > 50 and st["plan_ms"]["n"] > 0
    assert rep["ekf_error_m"]["evader"]["p99"] < 0.1


@pytest.mark.parametrize("args,msg", [(["--speedup", "50"], "--speedup"),
                                      (["--turn-x1", "9"], "--turn-x1"),
                                      (["--case", "i"], "--case only for --scenario pursuit")])
def test_left_turn_bad_input(tmp_path, args, msg):
    p = run_cli(["run", "--scenario", "left-turn", "--out", str(tmp_path), *args])
    assert p.returncode == 2 and msg in p.stderr and "Traceback" not in p.stderr


def test_pursuit_rejects_left_turn_options(tmp_path):
    p = run_cli(["run", "--speedup", "4", "--out", str(tmp_path)])
    assert p.returncode == 2 and "--speedup only for --scenario left-turn" in p.stderr
