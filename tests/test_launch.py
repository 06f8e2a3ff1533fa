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
