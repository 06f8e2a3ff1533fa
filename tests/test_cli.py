import json
import subprocess
import sys

import numpy as np
import pytest

from helpers import run_cli  # in-process main(): parsing and one-process work


def run(*args):
    return run_cli([*args])


@pytest.mark.parametrize("args", [
    ["solve", "hji", "--grid", "zero", "--out", "x.npz"],
    ["solve", "hji", "--vp", "-2", "--out", "x.npz"],
    ["solve", "partition", "--ve-hat", "nan", "--out", "x.npz"],
    ["solve", "hji", "--grid", "3", "--out", "x.npz"],
    ["solve", "hji", "--grid", "21", "--out", "/no/such/dir/x.npz"],
    ["plot", "/no/such.npz", "--out", "x.png"],
    ["frobnicate"],
    [],
])
def test_bad_input_is_one_line_exit_2(args, tmp_path):
    p = run_cli([*args], cwd=tmp_path)
    assert p.returncode == 2
    assert "Traceback" not in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1


def test_solve_plot_and_repeat(tmp_path):
    v = tmp_path / "V.npz"
    p = run("solve", "hji", "--grid", "31", "--bound", "6", "--out", str(v), "--repeat", "3")
    assert p.returncode == 0, p.stderr
    summary = json.loads(p.stdout.strip().splitlines()[-1])
    assert set(summary) >= {"compile_s", "median_s", "min_s", "nodes_touched", "grid"}
    data = np.load(v)
    assert data["V"].shape == (31, 31) and json.loads(str(data["params"]))["vp"] == 2.0
    part = tmp_path / "P.npz"
    assert run("solve", "partition", "--grid", "31", "--ve-hat", "1", "--out", str(part)).returncode == 0
    assert set(np.unique(np.load(part)["labels"])) <= {0, 1, 2}
    for f in (v, part):
        png = tmp_path / (f.stem + ".png")
        q = run("plot", str(f), "--out", str(png))
        assert q.returncode == 0, q.stderr
        assert png.stat().st_size > 10_000
    bad = tmp_path / "bad.npz"
    np.savez(bad, a=np.zeros(2))
    q = run("plot", str(bad), "--out", str(tmp_path / "b.png"))
    assert q.returncode == 2 and "Traceback" not in q.stderr


def test_a_service_without_its_router_is_one_line_exit_2(tmp_path):
    """Issue 15 item 6: `swerve service plant` whose router is gone -- one line naming the
    endpoint, exit 2; not Zenoh's traceback and exit 1."""
    from swerve.common.graph import PURSUIT
    from swerve.services.supervisor import free_port

    params = {s.name: s.default for s in PURSUIT.params}
    params.update(substeps=4)
    port = free_port()  # nobody listens there
    cfg = tmp_path / "plant.json"
    cfg.write_text(json.dumps({"game": "g", "out": str(tmp_path), "params": params,
                               "bus": {"mode": "client",
                                       "connect": [f"tcp/127.0.0.1:{port}"]}}))
    # a process of its own: a Zenoh runtime started in the pytest process would stay there
    # and a later fork of it (the ttc workers) can deadlock on its locks
    p = subprocess.run([sys.executable, "-m", "swerve", "service", "plant", "--config",
                        str(cfg)], capture_output=True, text=True, timeout=60)
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and f"tcp/127.0.0.1:{port}" in lines[0], p.stderr
    assert "Traceback" not in p.stderr and "orchestrator.rs" not in p.stderr
