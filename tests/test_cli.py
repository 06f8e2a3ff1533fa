import json
import subprocess
import sys

import numpy as np
import pytest

SW = [sys.executable, "-m", "swerve.services.cli"]


def run(*args):
    return subprocess.run([*SW, *args], capture_output=True, text=True, timeout=300)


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
    p = subprocess.run([*SW, *args], capture_output=True, text=True, cwd=tmp_path, timeout=120)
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
