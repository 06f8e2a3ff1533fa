import json
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from swerve.services.launcher import LaunchError, load_graph

DEPLOY = Path(__file__).resolve().parents[1] / "deploy"


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("name", ["two-computer.toml", "one-machine.toml"])
def test_shipped_graphs_load(name):
    g = load_graph(DEPLOY / name)
    assert sorted(n["name"] for n in g.nodes) == ["control-update", "evader", "plant", "pursuer"]


def test_left_turn_graph_loads_and_is_checked(tmp_path):
    g = load_graph(DEPLOY / "left-turn-two-robots.toml")
    assert g.scenario == "left-turn" and len(g.nodes_on("evader-pc")) == 3
    bad = tmp_path / "g.toml"
    text = (DEPLOY / "left-turn-two-robots.toml").read_text()
    # the driver must sit beside the simulator whose pty it opens
    bad.write_text(text.replace('name = "irobot-evader"\nmachine = "evader-pc"',
                                'name = "irobot-evader"\nmachine = "pursuer-pc"'))
    with pytest.raises(LaunchError, match="irobot-evader must run on world-evader"):
        load_graph(bad)
    bad.write_text(text.replace("speedup = 1.0", "speedup = 40.0"))
    with pytest.raises(LaunchError, match="speedup"):
        load_graph(bad)


def test_two_robots_on_two_machines_play_the_left_turn(tmp_path):
    """Fig. 7.3's layout: each robot's simulator, driver and agent behind its own launcher;
    the referee on evader-pc reports the pursuer's driver counts it got by event."""
    a, b = free_port(), free_port()
    text = (DEPLOY / "left-turn-two-robots.toml").read_text()
    text = text.replace("tcp/127.0.0.1:7451", f"tcp/127.0.0.1:{a}")
    text = text.replace("tcp/127.0.0.1:7452", f"tcp/127.0.0.1:{b}")
    text = text.replace("speedup = 1.0", "speedup = 8.0").replace("# turn_x1 = 4.8", "turn_x1 = 4.8")
    graph = tmp_path / "graph.toml"
    graph.write_text(text)
    cmd = [sys.executable, "-m", "swerve.services.cli", "launch", str(graph), "--machine"]
    ev = subprocess.Popen(cmd + ["evader-pc", "--out", str(tmp_path / "ev")],
                          stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    pu = subprocess.Popen(cmd + ["pursuer-pc", "--out", str(tmp_path / "pu")],
                          stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        out_ev, err_ev = ev.communicate(timeout=300)
        out_pu, err_pu = pu.communicate(timeout=60)
    finally:
        for p in (ev, pu):
            if p.poll() is None:
                p.kill()
    assert ev.returncode == 0, err_ev[-2000:]
    assert pu.returncode == 0, err_pu[-2000:]
    assert "evader-pc: sees lt-pursuer" in out_ev and "pursuer-pc: sees lt-evader" in out_pu
    rep = json.loads((tmp_path / "ev" / "report.json").read_text())
    assert rep["outcome"] == "success" and rep["min_separation_m"] > 0.4
    assert rep["drivers"]["pursuer"]["frames"] > 500  # from pursuer-pc, by stats event
    assert rep["plan_ms"]["n"] > 10 and rep["t_fault_s"] is not None
    assert not (tmp_path / "ev" / "lt-pursuer.json").exists()  # it really ran elsewhere
    assert (tmp_path / "pu" / "lt-pursuer.json").exists()


def test_bad_graph_is_a_clear_error(tmp_path):
    bad = tmp_path / "g.toml"
    bad.write_text((DEPLOY / "two-computer.toml").read_text().replace('machine = "update-host"',
                                                                      'machine = "nowhere"'))
    with pytest.raises(LaunchError, match="unknown machine"):
        load_graph(bad)
    p = subprocess.run([sys.executable, "-m", "swerve.services.cli", "launch", str(bad),
                        "--machine", "sim-host"], capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1


def test_two_machines_play_the_game(tmp_path):
    """Sec. 6.4's layout as two launchers (two 'computers' on loopback, free ports)."""
    a, b = free_port(), free_port()
    text = (DEPLOY / "two-computer.toml").read_text()
    text = text.replace("tcp/127.0.0.1:7447", f"tcp/127.0.0.1:{a}")
    text = text.replace("tcp/127.0.0.1:7448", f"tcp/127.0.0.1:{b}")
    text = text.replace('time_limit = 60.0', 'time_limit = 90.0')
    graph = tmp_path / "graph.toml"
    graph.write_text(text)
    cmd = [sys.executable, "-m", "swerve.services.cli", "launch", str(graph), "--machine"]
    sim = subprocess.Popen(cmd + ["sim-host", "--out", str(tmp_path / "sim")],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    upd = subprocess.Popen(cmd + ["update-host", "--out", str(tmp_path / "upd")],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        out_sim, err_sim = sim.communicate(timeout=400)
        out_upd, err_upd = upd.communicate(timeout=60)
    finally:
        for p in (sim, upd):
            if p.poll() is None:
                p.kill()
    assert sim.returncode == 0, err_sim[-2000:]
    assert upd.returncode == 0, err_upd[-2000:]
    assert "sees control-update" in out_sim and "sees plant" in out_upd
    plant = json.loads((tmp_path / "sim" / "plant.json").read_text())
    assert plant["captured"] is True
    cu = json.loads((tmp_path / "upd" / "control-update.json").read_text())
    assert cu["update_ms"]["n"] > 5
