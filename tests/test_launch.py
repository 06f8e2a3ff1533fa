import json
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

from helpers import wait_until

from swerve.common.graph import GraphError
from swerve.services.graph_loader import load_graph
from swerve.services.report_json import tidy
from swerve.services.supervisor import free_port

DEPLOY = Path(__file__).resolve().parents[1] / "deploy"


@pytest.mark.parametrize("name", ["two-computer.toml", "one-machine.toml"])
def test_shipped_graphs_load(name):
    g = load_graph(DEPLOY / name)
    assert sorted(n.name for n in g.nodes) == ["control-update", "evader", "plant", "pursuer"]


def test_left_turn_graph_loads_and_is_checked(tmp_path):
    g = load_graph(DEPLOY / "left-turn-two-robots.toml")
    assert g.scenario == "left-turn" and len(g.nodes_on("evader-pc")) == 4
    assert load_graph(DEPLOY / "left-turn.toml").scenario == "left-turn"
    bad = tmp_path / "g.toml"
    text = (DEPLOY / "left-turn-two-robots.toml").read_text()
    # the driver must sit beside the simulator whose pty it opens
    bad.write_text(text.replace('name = "irobot-evader"\nmachine = "evader-pc"',
                                'name = "irobot-evader"\nmachine = "pursuer-pc"'))
    with pytest.raises(GraphError, match="irobot-evader must run on world-evader"):
        load_graph(bad)
    bad.write_text(text.replace("speedup = 1.0", "speedup = 40.0"))
    with pytest.raises(GraphError, match="speedup"):
        load_graph(bad)


# A start captured in ~3.3 s (straight pursuit: (4 - l) / (vp - ve)) with ~30 updates instead of
# the graph's (2, 0) (18 s): for the tests of the launch layout, not of the game's course.
SHORT_GAME = ("x0 = [2.0, 0.0]", "x0 = [0.0, 4.0]")


def write_graph(tmp_path, graph_name, ports, edits=(), name="graph.toml"):
    """The shipped graph on free loopback ports (and with `edits`), written to tmp_path."""
    text = (DEPLOY / graph_name).read_text()
    for port in ports:
        text = text.replace(f"tcp/127.0.0.1:{port}", f"tcp/127.0.0.1:{free_port()}")
    for old, new in edits:
        text = text.replace(old, new)
    graph = tmp_path / name
    graph.write_text(text)
    return graph


def two_launchers(tmp_path, graph_name, ports, machines, edits=(), extra=(), graphs=None,
                  per_machine=None):
    """Run one graph as two launchers ("computers" on loopback, free ports); the first machine
    is the one that starts the game. `graphs` gives each machine its own file instead,
    `per_machine` {machine: args} its own options. Returns [(returncode, stdout, stderr)] per
    machine."""
    graph = write_graph(tmp_path, graph_name, ports, edits)
    cmd = [sys.executable, "-m", "swerve.services.cli", "launch"]
    procs = [subprocess.Popen(cmd + [str(graphs[k] if graphs else graph), "--machine", m,
                                     "--out", str(tmp_path / m), "--no-figures", *extra,
                                     *(per_machine or {}).get(m, ())],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for k, m in enumerate(machines)]
    try:
        results = [(p, *p.communicate(timeout=400 if k == 0 else 60))
                   for k, p in enumerate(procs)]
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
    return [(p.returncode, out, err) for p, out, err in results]


@pytest.mark.e2e
def test_two_robots_on_two_machines_play_the_left_turn(tmp_path):
    """Fig. 7.3's layout: each robot's simulator, driver and agent behind its own launcher;
    the referee on evader-pc reports the pursuer's driver counts it got by event."""
    (rc_ev, out_ev, err_ev), (rc_pu, out_pu, err_pu) = two_launchers(
        tmp_path, "left-turn-two-robots.toml", (7451, 7452), ("evader-pc", "pursuer-pc"),
        [("speedup = 1.0", "speedup = 8.0"), ("# turn_x1 = 4.8", "turn_x1 = 4.8")])
    assert rc_ev == 0, err_ev[-2000:]
    assert rc_pu == 0, err_pu[-2000:]
    assert "evader-pc: sees lt-pursuer" in out_ev and "pursuer-pc: sees lt-evader" in out_pu
    rep = json.loads((tmp_path / "evader-pc" / "report.json").read_text())
    assert rep["outcome"] == "success" and rep["min_separation_m"] > 0.4
    assert rep["drivers"]["pursuer"]["frames"] > 500  # from pursuer-pc, by stats event
    assert rep["plan_ms"]["n"] > 10 and rep["t_fault_s"] is not None
    assert not (tmp_path / "evader-pc" / "lt-pursuer.json").exists()  # it ran elsewhere
    assert (tmp_path / "pursuer-pc" / "lt-pursuer.json").exists()


def test_bad_graph_is_a_clear_error(tmp_path):
    bad = tmp_path / "g.toml"
    bad.write_text((DEPLOY / "two-computer.toml").read_text().replace('machine = "update-host"',
                                                                      'machine = "nowhere"'))
    with pytest.raises(GraphError, match="unknown machine"):
        load_graph(bad)
    p = subprocess.run([sys.executable, "-m", "swerve.services.cli", "launch", str(bad),
                        "--machine", "sim-host"], capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1


# the keys of `swerve run`'s pursuit report (tests/test_game_distributed.py checks them too)
RUN_KEYS = {"captured", "capture_time_s", "update_ms", "thm10", "check_ms", "update_starts",
            "latency_ms", "e2e_estimate_to_partition_ms", "tick_jitter_ms", "deadline_misses",
            "stale_inputs", "messages", "restarts", "failed", "params", "exit_code",
            "interrupted", "reason", "partition_stale"}


@pytest.mark.e2e
def test_two_machines_play_the_game_and_the_starting_one_reports(tmp_path):
    """Sec. 6.4's layout as two launchers (two 'computers' on loopback, free ports): sim-host
    prints the outcome line and writes report.json with control-update's counts, which
    update-host sent over the bus; each prints its share."""
    (rc_sim, out_sim, err_sim), (rc_upd, out_upd, err_upd) = two_launchers(
        tmp_path, "two-computer.toml", (7447, 7448), ("sim-host", "update-host"),
        [("time_limit = 60.0", "time_limit = 90.0"), SHORT_GAME])
    assert SHORT_GAME[1] in (tmp_path / "graph.toml").read_text()
    assert rc_sim == 0, err_sim[-2000:]
    assert rc_upd == 0, err_upd[-2000:]
    assert "sees control-update" in out_sim and "sees plant" in out_upd
    plant = json.loads((tmp_path / "sim-host" / "plant.json").read_text())
    assert plant["captured"] is True
    cu = json.loads((tmp_path / "update-host" / "control-update.json").read_text())
    assert cu["update_ms"]["n"] > 5
    rep = json.loads((tmp_path / "sim-host" / "report.json").read_text())
    assert RUN_KEYS <= set(rep), RUN_KEYS - set(rep)
    assert rep["captured"] is True and rep["exit_code"] == 0
    # from update-host, by stats event (report.json is rounded, the node's own file is not)
    assert rep["update_ms"] == tidy(cu)["update_ms"]
    assert rep["restarts"]["control-update"] == 0 and rep["missing_stats"] == []
    assert rep["machines"]["update-host"]["graph_hash"] == rep["machines"]["sim-host"][
        "graph_hash"]
    assert abs(rep["clock_offset_ms"]["update-host"]["offset_ms"]) < 50  # one clock here
    assert rep["outages"] == []
    assert "partition@pursuer" in rep["latency_corrected_ms"]
    assert "u@plant" not in rep["latency_corrected_ms"]  # one machine: nothing to correct
    assert not (tmp_path / "update-host" / "report.json").exists()
    last = out_sim.strip().splitlines()[-1]
    assert last.startswith("captured=True capture_time_s=") and "report=" in last
    assert "sim-host: plant: sent " in out_sim
    assert "update-host: control-update: sent " in out_upd


@pytest.mark.e2e
@pytest.mark.batch  # no game: launchers that refuse and exit (make test's first phase)
def test_a_lone_machine_says_whom_it_waits_for_and_gives_up(tmp_path):
    """update-host without sim-host: a line every few seconds naming what it waits for,
    then exit 4 after --ready-timeout (before: it waited silently for ever)."""
    graph = write_graph(tmp_path, "two-computer.toml", (7447, 7448))
    t0 = time.monotonic()
    p = subprocess.run([sys.executable, "-m", "swerve.services.cli", "launch", str(graph),
                        "--machine", "update-host", "--out", str(tmp_path / "u"),
                        "--ready-timeout", "7"], capture_output=True, text=True, timeout=60)
    took = time.monotonic() - t0
    assert p.returncode == 4, p.stderr[-2000:]
    waits = [ln for ln in p.stdout.splitlines() if ln.startswith("update-host: waiting for ")]
    assert waits and "sim-host (launcher, evader, plant, pursuer)" in waits[0]
    err = p.stderr.strip().splitlines()
    assert len(err) == 1 and "gave up after 7 s (--ready-timeout 7)" in err[0] \
        and "sim-host (launcher" in err[0]
    assert took < 30
    assert not (tmp_path / "u" / "report.json").exists()


@pytest.mark.e2e
@pytest.mark.batch  # no game: launchers that refuse and exit (make test's first phase)
def test_machines_refuse_a_peer_with_another_graph(tmp_path):
    """The same machines and ports, but update-host's file differs in one parameter: each
    side names both graph hashes in one line and exits 5 before the game starts."""
    sim = write_graph(tmp_path, "two-computer.toml", (7447, 7448), name="sim.toml")
    upd = tmp_path / "upd.toml"
    upd.write_text(sim.read_text().replace("update_pause = 0.0", "update_pause = 0.1"))
    results = two_launchers(tmp_path, "two-computer.toml", (), ("sim-host", "update-host"),
                            extra=("--ready-timeout", "60"), graphs=[sim, upd])
    for (rc, out, err), me, peer in zip(results, ("sim-host", "update-host"),
                                        ("update-host", "sim-host")):
        assert rc == 5, (me, rc, err[-2000:])
        lines = [ln for ln in err.splitlines() if ln.startswith("swerve: error:")]
        assert len(lines) == 1 and f"{peer} runs game 'hc' graph " in lines[0] \
            and f"but {me} runs game 'hc' graph " in lines[0] and "refusing to play" in lines[0]
        hashes = re.findall(r"graph ([0-9a-f]{12})", lines[0])
        assert len(set(hashes)) == 2, lines[0]
    assert not (tmp_path / "sim-host" / "report.json").exists()


@pytest.mark.e2e
def test_a_machine_run_as_one_launch_per_node(tmp_path):
    """update-host runs control-update and the evader, each by its own `--node` launch (one
    systemd unit per node): the first opens the machine's router, the second joins it; the
    game captures and sim-host's report has both nodes' counts."""
    graph = write_graph(tmp_path, "two-computer.toml", (7447, 7448), edits=[
        ('name = "evader"\nmachine = "sim-host"', 'name = "evader"\nmachine = "update-host"'),
        ("time_limit = 60.0", "time_limit = 90.0"), SHORT_GAME])
    assert 'name = "evader"\nmachine = "update-host"' in graph.read_text()
    assert SHORT_GAME[1] in graph.read_text()
    port = re.search(r'update-host\]\nlisten = \["tcp/127.0.0.1:(\d+)"', graph.read_text())[1]
    cmd = [sys.executable, "-m", "swerve.services.cli", "launch", str(graph), "--no-figures",
           "--machine"]
    procs = {}
    try:
        procs["cu"] = subprocess.Popen(cmd + ["update-host", "--node", "control-update", "--out",
                                              str(tmp_path / "cu")], stdout=subprocess.PIPE,
                                       stderr=subprocess.PIPE, text=True)
        assert wait_until(lambda: _listening(int(port)), 30, 0.2), "no router on update-host"
        procs["ev"] = subprocess.Popen(cmd + ["update-host", "--node", "evader", "--out",
                                              str(tmp_path / "ev")], stdout=subprocess.PIPE,
                                       stderr=subprocess.PIPE, text=True)
        procs["sim"] = subprocess.Popen(cmd + ["sim-host", "--out", str(tmp_path / "sim")],
                                        stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                        text=True)
        res = {k: p.communicate(timeout=300) for k, p in procs.items()}
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
                p.communicate()
    for k, p in procs.items():
        assert p.returncode == 0, (k, res[k][1][-2000:])
    rep = json.loads((tmp_path / "sim" / "report.json").read_text())
    assert rep["captured"] is True and rep["missing_stats"] == []
    assert rep["update_ms"]["n"] > 5 and "truth@evader" in rep["latency_ms"]
    assert set(rep["restarts"]) == {"plant", "pursuer", "evader", "control-update"}
    assert (tmp_path / "ev" / "evader.json").exists() and not (tmp_path / "ev" /
                                                                "control-update.json").exists()
    assert "update-host: evader: sent " in res["ev"][0]
    assert "update-host: control-update: sent " in res["cu"][0]


def _listening(port: int) -> bool:
    import socket
    try:
        with socket.create_connection(("127.0.0.1", port), timeout=0.5):
            return True
    except OSError:
        return False
