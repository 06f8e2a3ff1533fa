"""services/failsafe and common/versions (issue 17 items 2-4): real processes, no mocks."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from helpers import wait_until
from swerve.common.versions import ACCEPT, JUMP, OLD, VersionGate
from swerve.services import failsafe as F

# ----------------------------------------------------------------------- the version gate


def test_versions_in_an_epoch_may_skip_but_not_jump():
    g = VersionGate(max_jump=100)
    assert g.offer("cu", 1, 5) == ACCEPT  # first seen: taken as it comes
    assert g.offer("cu", 1, 6) == ACCEPT
    assert g.offer("cu", 1, 50) == ACCEPT  # 43 lost: fine
    assert g.offer("cu", 1, 50) == OLD  # duplicate
    assert g.offer("cu", 1, 49) == OLD
    assert g.offer("cu", 1, 50 + 101) == JUMP  # beyond the bound: rejected ...
    assert g.offer("cu", 1, 51) == ACCEPT  # ... and does not poison the gate
    assert g.counts == {ACCEPT: 4, OLD: 2, JUMP: 1}


def test_a_restart_announces_a_new_epoch_and_counts_from_one():
    g = VersionGate(max_jump=100, max_epoch_jump=3)
    g.offer("cu", 1, 500)
    assert g.offer("cu", 2, 1) == ACCEPT  # restarted publisher
    assert g.offer("cu", 1, 501) == OLD  # its dead predecessor's late message
    assert g.offer("cu", 3, 101) == JUMP  # a new epoch must start low
    assert g.offer("cu", 9, 1) == JUMP  # too many epochs at once
    assert g.offer("cu", 5, 2) == ACCEPT
    assert g.offer("other", 1, 10**5) == ACCEPT  # per publisher
    assert g.offer("cu", -1, 3) == JUMP


def test_a_first_message_with_a_huge_version_is_a_jump():
    """Issue 14: one forged partition of version 2**53 - 1 froze the pursuer on it."""
    from swerve.common.versions import unpack
    g = VersionGate()
    assert g.offer("cu", *unpack(2**53 - 1)) == JUMP  # epoch 2**21 - 1: no such incarnation
    assert g.offer("cu", 1, 10**9) == JUMP  # a count no game reaches
    assert g.offer("cu", 1, 1) == ACCEPT  # the real first one is then taken
    assert g.offer("late", 3, 40_000) == ACCEPT  # a receiver that restarted an hour in


# ----------------------------------------------------------------------- stats over restarts


def test_counts_accumulate_over_incarnations():
    prior = {"messages": {"u": {"sent": 10, "received": 3, "dropped": 0, "rejected": 1},
                          "old": {"sent": 2}},
             "deadline_misses": 2, "captured": False, "capture_time_s": None,
             "tick_jitter_ms": {"p50": 0.1, "p99": 0.5, "max": 3.0, "n": 100},
             "final_mode": 1, "incarnation": 1, "faults": ["a"]}
    now = {"messages": {"u": {"sent": 5, "received": 7, "dropped": 1, "rejected": 0}},
           "deadline_misses": 1, "captured": True, "capture_time_s": 8.5,
           "tick_jitter_ms": {"p50": 0.2, "p99": 0.4, "max": 1.0, "n": 50},
           "final_mode": 2, "incarnation": 2, "faults": ["b"]}
    got = F.accumulate(prior, now)
    assert got["messages"]["u"] == {"sent": 15, "received": 10, "dropped": 1, "rejected": 1}
    assert got["messages"]["old"] == {"sent": 2}
    assert got["deadline_misses"] == 3
    assert got["captured"] is True and got["capture_time_s"] == 8.5
    assert got["tick_jitter_ms"] == {"p50": 0.2, "p99": 0.4, "max": 3.0, "n": 150}
    assert got["final_mode"] == 2 and got["incarnation"] == 2
    assert got["faults"] == ["b"]
    empty = {"p50": None, "p99": None, "max": None, "n": 0}
    assert F.accumulate({"s": prior["tick_jitter_ms"]}, {"s": empty})["s"]["n"] == 100


# ----------------------------------------------------------------------- fresh output folders


def test_fresh_out(tmp_path):
    assert F.fresh_out(tmp_path / "new" / "deeper") == tmp_path / "new" / "deeper"
    assert not (tmp_path / "new").exists()  # checks only
    (tmp_path / "empty").mkdir()
    F.fresh_out(tmp_path / "empty")
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "report.json").write_text("{}")
    (tmp_path / "file").write_text("x")
    for bad, why in [(tmp_path / "full", "not empty"), (tmp_path / "file", "not a folder"),
                     (tmp_path / "file" / "sub", "not a folder"),
                     (Path("/proc/swerve-out"), "not writable")]:
        with pytest.raises(F.OutDirError, match=why):
            F.fresh_out(bad)


def test_new_run_dir_never_reuses(tmp_path):
    a = F.new_run_dir(tmp_path / "runs", "20260101-000000")
    b = F.new_run_dir(tmp_path / "runs", "20260101-000000")
    assert a != b and a.is_dir() and b.is_dir() and b.name == "20260101-000000-2"


# ----------------------------------------------------------------------- orphans

CHILD = textwrap.dedent("""
    import signal, sys, threading, time
    from swerve.services.failsafe import die_with_parent
    stop = threading.Event()
    stubborn = sys.argv[1] == "stubborn"
    signal.signal(signal.SIGTERM, (lambda *_: None) if stubborn else (lambda *_: stop.set()))
    assert die_with_parent(stop, grace_s=1.0)
    print("up", flush=True)
    end = time.monotonic() + 60
    while time.monotonic() < end and (stubborn or not stop.is_set()):
        time.sleep(0.05)
    print("clean exit", flush=True)
""")

LAUNCHER = textwrap.dedent("""
    import os, subprocess, sys, time
    from swerve.services.failsafe import child_env
    c = subprocess.Popen([sys.executable, "-c", sys.argv[1], sys.argv[2]],
                         env=child_env(os.getpid(), 1), stdout=open(sys.argv[3], "w"),
                         start_new_session=True)
    print(c.pid, flush=True)
    time.sleep(120)
""")


@pytest.mark.e2e
@pytest.mark.parametrize("kind", ["polite", "stubborn"])
def test_a_service_dies_within_2s_of_its_launcher(kind, tmp_path):
    """SIGKILL the launcher: a child that stops on SIGTERM exits cleanly at once, one that
    ignores it is killed by its parent watcher after the grace -- both within 2 s."""
    log = tmp_path / "child.out"
    la = subprocess.Popen([sys.executable, "-c", LAUNCHER, CHILD, kind, str(log)],
                          stdout=subprocess.PIPE, text=True)
    try:
        pid = int(la.stdout.readline())
        assert wait_until(lambda: "up" in log.read_text(), 20, 0.05)
        la.kill()
        la.wait()
        t0 = time.monotonic()
        assert wait_until(lambda: F.proc_state(pid) in (None, "Z"), 5.0, 0.02)
        took = time.monotonic() - t0
        assert took < 2.0, took
        assert ("clean exit" in log.read_text()) == (kind == "polite")
    finally:
        la.kill()
        la.wait()
        try:
            os.kill(pid, signal.SIGKILL)
        except (OSError, UnboundLocalError):
            pass


def test_without_a_supervisor_nothing_is_watched(monkeypatch):
    import threading
    monkeypatch.delenv(F.ENV_PARENT, raising=False)
    assert F.die_with_parent(threading.Event()) is False


def test_proc_state_sees_a_frozen_child():
    p = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        assert wait_until(lambda: F.proc_state(p.pid) == "S", 5)
        p.send_signal(signal.SIGSTOP)
        assert wait_until(lambda: F.proc_state(p.pid) == "T", 2)
        p.send_signal(signal.SIGCONT)
        assert wait_until(lambda: F.proc_state(p.pid) in ("S", "R"), 2)
    finally:
        p.kill()
        p.wait()
    assert F.proc_state(p.pid) is None


def test_packed_versions_round_trip_under_the_schema_limit():
    from swerve.common.versions import pack, unpack
    assert unpack(pack(7, 12345)) == (7, 12345)
    assert pack(2**20, 2**32 - 1) < 2**53  # the schema's bound on PartitionMsg.version


# ----------------------------------------------------------------------- the supervisor


def test_the_supervisor_kills_a_frozen_child_and_stops_its_robot_first(tmp_path):
    """SIGSTOP a supervised child: on_loss (the robot stop) at once, the kill after frozen_s,
    then the normal restart; a SIGKILLed one: on_loss once, then the restart."""
    from swerve.services.supervisor import Proc, Supervisor

    losses: list = []
    p = Proc("node", [sys.executable, "-c", "import time; time.sleep(60)"], tmp_path / "n.out",
             on_loss=lambda proc: losses.append((time.monotonic(), proc.popen.pid)))
    sup = Supervisor([], frozen_s=0.5)
    sup.add(p)
    try:
        first = p.popen.pid
        assert wait_until(lambda: F.proc_state(first) == "S", 5)
        p.popen.send_signal(signal.SIGSTOP)
        t0 = time.monotonic()
        assert wait_until(lambda: (sup.poll(False), p.frozen_kills == 1)[1], 3, 0.05)
        assert 0.4 < time.monotonic() - t0 < 1.5
        assert len(losses) == 1 and losses[0][0] - t0 < 0.3  # the stop came before the kill
        assert wait_until(lambda: (sup.poll(False), p.popen is not None and
                                   p.popen.pid != first)[1], 5, 0.05)
        assert p.restarts == 1
        second = p.popen.pid
        assert wait_until(lambda: F.proc_state(second) == "S", 5)
        os.kill(second, signal.SIGKILL)
        assert wait_until(lambda: (sup.poll(False), len(losses) == 2)[1], 3, 0.05)
        for _ in range(5):
            sup.poll(False)
        assert len(losses) == 2  # once per death
    finally:
        sup.stop_all(grace=2.0)


# ----------------------------------------------------------------------- a frozen launcher


def _launch(tmp_path):
    from swerve.services.graph_loader import load_graph
    from swerve.services.hooks import Launch
    g = load_graph(Path(__file__).resolve().parents[1] / "deploy" / "one-machine.toml")
    return Launch(g, g.start_on, tmp_path, {}, True)


def test_a_launcher_that_stood_still_past_the_lease_mid_game_ends_it(tmp_path):
    """Launch.poll measures its own gap: longer than the bus lease while the game is on ->
    `stall` and `reason` (the referees end the game on it), and nothing is restarted."""
    L = _launch(tmp_path)
    L.poll()
    L.last_poll -= 2 * F.LEASE_MS / 1000  # before the game: waiting is no stall
    L.poll()
    assert L.stall is None and L.reason is None
    L.t_start = time.monotonic() - 5.0  # the game is on
    L.poll()
    L.last_poll -= 0.9 * F.LEASE_MS / 1000  # a slow tick, within the lease
    L.poll()
    assert L.stall is None
    L.last_poll -= 3.0  # SIGSTOP / Ctrl-Z for 3 s
    L.poll()
    assert L.stall is not None and abs(L.stall["duration_s"] - 3.0) < 0.1, L.stall
    assert "stood still for 3.0 s" in L.reason


def test_a_game_that_started_during_the_gap_is_no_stall(tmp_path):
    """(A launch that is not the referee learns of the start from an event, between polls.)"""
    L = _launch(tmp_path)
    L.poll()
    L.last_poll -= 2.0
    L.t_start = time.monotonic() - 0.5
    L.poll()
    assert L.stall is None


ROUTER = textwrap.dedent("""
    import sys, time, zenoh
    from swerve.services.bus import session_config
    r = zenoh.open(session_config(mode="router", listen=[sys.argv[1]]))
    print("up", flush=True)
    time.sleep(120)
""")

CLIENT = textwrap.dedent("""
    import json, sys, time
    from swerve.services.bus import Bus
    b = Bus("node", "g", {"mode": "client", "connect": [sys.argv[1]]})
    changes = []
    b.router.on_change(lambda lost: changes.append([lost, time.time()]))
    print("up", flush=True)
    sys.stdin.readline()
    print(json.dumps({"changes": changes, "outages": b.router.outages}), flush=True)
    b.close()
""")


@pytest.mark.e2e
def test_a_node_sees_its_router_frozen_within_the_lease_and_back(tmp_path):
    """A real router process SIGSTOPped for 2.5 s: the client's watch reports it gone within
    the lease (+ its poll) and back once it runs again (Zenoh reconnects)."""
    from swerve.services.supervisor import free_port
    ep = f"tcp/127.0.0.1:{free_port()}"
    r = subprocess.Popen([sys.executable, "-c", ROUTER, ep], stdout=subprocess.PIPE, text=True)
    c = None
    try:
        assert r.stdout.readline().strip() == "up"
        c = subprocess.Popen([sys.executable, "-c", CLIENT, ep], stdout=subprocess.PIPE,
                             stdin=subprocess.PIPE, text=True)
        assert c.stdout.readline().strip() == "up"
        time.sleep(0.3)
        r.send_signal(signal.SIGSTOP)
        t_stop = time.time()
        time.sleep(2.5)
        r.send_signal(signal.SIGCONT)
        t_cont = time.time()
        time.sleep(2.0)  # Zenoh's reconnect
        out, _ = c.communicate("\n", timeout=20)
    finally:
        for p in (r, c):
            if p is not None and p.poll() is None:
                p.send_signal(signal.SIGCONT)
                p.kill()
                p.wait()
    seen = json.loads(out.strip().splitlines()[-1])
    assert [lost for lost, _ in seen["changes"]] == [True, False], seen
    lost_at, back_at = seen["changes"][0][1], seen["changes"][1][1]
    assert 0.0 < lost_at - t_stop < F.LEASE_MS / 1000 + 0.5, lost_at - t_stop
    assert t_cont <= back_at < t_cont + 2.0, back_at - t_cont
    assert seen["outages"] == [[lost_at, back_at]] or \
        abs(seen["outages"][0][0] - lost_at) < 0.05
