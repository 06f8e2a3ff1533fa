"""The two-computer game with each machine in its own network namespace (sim/netns), shared
by tests/test_netns.py and tests/bench/bench_netns.py."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEPLOY = ROOT / "deploy"


def write_graph(path: Path, addr_sim: str, addr_upd: str, x0=(-5.0, 5.0),
                time_limit: float = 60.0, evader_on: str = "sim-host") -> Path:
    """deploy/two-computer.toml with sim-host at addr_sim and update-host at addr_upd (and
    the evader on `evader_on`)."""
    text = (DEPLOY / "two-computer.toml").read_text()
    evader = 'name = "evader"\nmachine = "sim-host"'
    assert evader in text
    text = text.replace(evader, f'name = "evader"\nmachine = "{evader_on}"')
    text = (text.replace("tcp/127.0.0.1:7447", f"tcp/{addr_sim}:7447")
                .replace("tcp/127.0.0.1:7448", f"tcp/{addr_upd}:7448")
                .replace("x0 = [2.0, 0.0]", f"x0 = [{x0[0]}, {x0[1]}]")
                .replace("time_limit = 60.0", f"time_limit = {time_limit}"))
    assert f"tcp/{addr_sim}:7447" in text and f"x0 = [{x0[0]}, {x0[1]}]" in text
    path.write_text(text)
    return path


@dataclass
class Result:
    rc: dict  # machine -> exit code
    out: dict  # machine -> stdout
    err: dict  # machine -> stderr
    report: dict | None  # sim-host's report.json
    cut_at: float | None = None  # game time (s) when the link was cut
    wall_s: float = 0.0


def truth_t(path: Path) -> float:
    """The last game time in a truth.csv being written (-1 before any row)."""
    try:
        lines = path.read_text().strip().splitlines()
    except OSError:
        return -1.0
    try:
        return float(lines[-1].split(",")[0]) if len(lines) > 1 else -1.0
    except ValueError:
        return -1.0


def play(pair, graph: Path, out: Path, clock_offset_s: int = 0, cut_at: float | None = None,
         cut_s: float = 3.0, ready_timeout: float = 60.0, timeout: float = 150.0) -> Result:
    """sim-host's `swerve launch` in namespace a, update-host's in b (with its monotonic clock
    `clock_offset_s` ahead, in a time namespace of its own); the link cut for `cut_s` once
    the game time passes `cut_at`. Every process is killed on the way out."""
    swerve = [sys.executable, "-m", "swerve.services.cli", "launch", str(graph)]
    extra = ["--ready-timeout", str(ready_timeout)]
    upd = pair.exec(pair.b, [*swerve, "--machine", "update-host", "--out",
                             str(out / "update-host"), *extra])
    if clock_offset_s:
        upd = ["unshare", "--time", "--fork", "--kill-child",
               "--monotonic", str(int(clock_offset_s)), *upd]
    procs = {
        "sim-host": subprocess.Popen(pair.exec(pair.a, [*swerve, "--machine", "sim-host",
                                                        "--out", str(out / "sim-host"), *extra]),
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True),
        "update-host": subprocess.Popen(upd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                        text=True),
    }
    t0 = time.monotonic()
    cut_game_t = None
    try:
        if cut_at is not None:
            truth = out / "sim-host" / "truth.csv"
            while time.monotonic() - t0 < timeout and procs["sim-host"].poll() is None:
                t = truth_t(truth)
                if t >= cut_at:
                    cut_game_t = t
                    pair.set_link(False)
                    time.sleep(cut_s)
                    pair.set_link(True)
                    break
                time.sleep(0.05)
        res = {}
        for m, p in procs.items():
            left = max(1.0, timeout - (time.monotonic() - t0))
            res[m] = p.communicate(timeout=left)
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
                p.communicate()
    rep_path = out / "sim-host" / "report.json"
    report = json.loads(rep_path.read_text()) if rep_path.exists() else None
    return Result({m: procs[m].returncode for m in procs}, {m: r[0] for m, r in res.items()},
                  {m: r[1] for m, r in res.items()}, report, cut_game_t,
                  time.monotonic() - t0)
