"""Recording a real `swerve run` (issue 15 items 1, 3, 4): nothing lost, the offline report
agrees with the live one, a replay into a fresh control-update computes the same partitions,
and a killed run leaves its recording readable."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from swerve.services.recording import Recorder, read_recording
from swerve.services.recording_report import offline_report
from swerve.services.report_json import tidy
from swerve.services.supervisor import free_port
from swerve.services.topics import NoLiveGame

from helpers import wait_until

pytestmark = pytest.mark.e2e


def swerve(*args, **kw):
    return subprocess.Popen([sys.executable, "-m", "swerve.services.cli", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    d = tmp_path_factory.mktemp("recorded")
    p = swerve("run", "--headless", "--no-figures", "--out", str(d / "run"), "--time-limit", "8",
               "--x0", "6", "6", "--record", str(d / "game.mcap"))
    out, err = p.communicate(timeout=400)
    assert p.returncode == 0, err[-2000:]
    # --no-figures: the report and the trajectories, no picture (test_game_distributed: a
    # run without it draws them)
    assert (d / "run" / "report.json").exists() and not list((d / "run").glob("*.png"))
    return d


def nothing_lost(rec, live: dict) -> dict:
    """The recording holds every message: per topic the file's count is the recorder's
    `received` and what the publishers sent (live report.json), but for what the transport
    dropped on the way (DROP topics under load; the sequence gaps say how many): the live
    `sent` comes from stats files written while a last callback may still publish, so it can
    be one short. Returns the offline report."""
    assert rec.complete and rec.stats is not None
    assert rec.counts() == {t: c["received"] for t, c in rec.stats["messages"].items()}
    off = offline_report(rec)
    for topic in ("truth", "measurement", "estimate", "u", "d", "partition"):
        n, sent = rec.counts()[topic], live["messages"][topic]["sent"]
        assert n + off["messages"][topic]["dropped"] >= sent and n <= sent + 1, topic
        assert n >= 0.97 * sent, topic
    return off


def test_recording_has_every_message_and_the_offline_report_agrees(recorded):
    live = json.loads((recorded / "run" / "report.json").read_text())
    rec = read_recording(recorded / "game.mcap")
    off = nothing_lost(rec, live)
    assert set(live) >= set(off) - {"source"}  # the live report's keys
    # the control update's own times travel in the partitions: identical
    assert tidy(off)["update_ms"] == live["update_ms"]  # (report.json is rounded)
    e2e_l, e2e_o = live["e2e_estimate_to_partition_ms"], off["e2e_estimate_to_partition_ms"]
    assert e2e_o["n"] == e2e_l["n"] > 3
    assert abs(e2e_o["p50"] - e2e_l["p50"]) < max(2.0, 0.25 * e2e_l["p50"]), (e2e_l, e2e_o)
    j_l, j_o = live["tick_jitter_ms"], off["tick_jitter_ms"]
    assert abs(j_o["n"] - j_l["n"]) <= 1
    assert abs(j_o["p50"] - j_l["p50"]) < 0.5 and abs(j_o["p99"] - j_l["p99"]) < 3.0, (j_l, j_o)
    assert off["deadline_misses"] == live["deadline_misses"]
    assert off["captured"] == live["captured"]
    # latency: the recorder is one more subscriber of the same router as the evader
    lat_l, lat_o = live["latency_ms"]["truth@evader"], off["latency_ms"]["truth@recorder"]
    assert lat_o["n"] == lat_l["n"] and abs(lat_o["p50"] - lat_l["p50"]) < 3.0


def test_report_command_writes_the_report_and_the_picture(recorded):
    out = recorded / "offline"
    p = swerve("report", str(recorded / "game.mcap"), "--out", str(out))
    _, err = p.communicate(timeout=120)
    assert p.returncode == 0, err
    rep = json.loads((out / "report.json").read_text())
    assert rep["update_ms"]["n"] > 3 and (out / "timing.png").stat().st_size > 20_000
    p = swerve("report", str(recorded / "game.mcap"), "--out", str(out))  # not empty: exit 2
    _, err = p.communicate(timeout=60)
    assert p.returncode == 2 and len(err.strip().splitlines()) == 1


def test_replay_into_a_fresh_control_update_gives_the_same_partitions(recorded, tmp_path):
    rec = read_recording(recorded / "game.mcap")
    ep = f"tcp/127.0.0.1:{free_port()}"
    cfg = json.loads((recorded / "run" / "control-update.config.json").read_text())
    cfg["bus"]["connect"] = [ep]
    cfg["out"] = str(tmp_path)
    (tmp_path / "cu.json").write_text(json.dumps(cfg))
    rp = swerve("replay", str(recorded / "game.mcap"), "--listen", ep, "--topics", "estimate",
                "event", "--wait-for", "control-update", "recorder")
    cu = rec2 = None
    try:
        cu = swerve("service", "control-update", "--config", str(tmp_path / "cu.json"))
        for k in range(100):  # once the replay's router is up
            try:
                rec2 = Recorder({"mode": "client", "connect": [ep]}, rec.game,
                                tmp_path / f"again{k}.mcap")
                break
            except NoLiveGame:
                time.sleep(0.2)
        assert rec2 is not None, "the replay's router never came up"
        out, err = rp.communicate(timeout=300)
        assert rp.returncode == 0, err
        assert cu.wait(30) == 0  # the replayed end event ended it
    finally:
        for p in (rp, cu):
            if p is not None and p.poll() is None:
                p.kill()
        if rec2 is not None:
            rec2.close()
    again = read_recording(next(tmp_path.glob("again*.mcap")))
    old = {m.obj["est_seq"]: m.obj for m in rec.of("partition")}
    new = {m.obj["est_seq"]: m.obj for m in again.of("partition")}
    # all of them computed anew (none of the recorded partitions was replayed: --topics)
    assert not {o["compute_ms"] for o in old.values()} & {n["compute_ms"] for n in new.values()}
    same = set(old) & set(new)
    assert len(same) >= 0.8 * len(old) and len(old) > 3, (len(old), len(new), len(same))
    for s in same:
        for k in ("version", "labels", "laws", "lookahead", "ve_hat", "n", "bound"):
            assert new[s][k] == old[s][k], (s, k)


def test_a_killed_run_leaves_its_recording(tmp_path):
    path = tmp_path / "k.mcap"
    p = swerve("run", "--headless", "--no-figures", "--out", str(tmp_path / "run"),
               "--time-limit", "60", "--record", str(path))
    try:
        # the game runs: truth is in the recording (on disk every 0.2 s)
        assert wait_until(lambda: path.exists() and path.stat().st_size > 20_000, 300, 0.2)
        time.sleep(1.0)
        p.send_signal(signal.SIGKILL)  # the launcher: its recorder dies with it
        p.wait(10)
        alive = lambda: any(  # noqa: E731
            str(path) in open(f"/proc/{pid}/cmdline").read().replace("\0", " ")
            for pid in os.listdir("/proc") if pid.isdigit() and _readable(pid))
        assert wait_until(lambda: not alive(), 10, 0.2)
    finally:
        if p.poll() is None:
            p.kill()
    rec = read_recording(path)
    assert rec.counts().get("truth", 0) > 5
    # the kernel's SIGTERM let the recorder close the file properly
    assert rec.complete and rec.stats is not None
    assert rec.counts() == {t: c["received"] for t, c in rec.stats["messages"].items()}
    assert {m.type_name for m in rec.of("truth")} == {"PlantTruth"}


def _readable(pid: str) -> bool:
    try:
        open(f"/proc/{pid}/cmdline").close()
        return True
    except OSError:
        return False


def test_a_secure_run_is_recorded_viewed_and_echoed_as_the_monitor(tmp_path):
    """`swerve run --secure DIR --record F --foxglove`: the recorder and the viewer join the
    TLS router as the monitor (their liveliness tokens are what the launch waits for), the
    file holds every message; `swerve topics --run` and `swerve echo --connect tls/...
    --secure DIR --game G` read the live game."""
    from swerve.services.certs import make_certs
    from swerve.services.graph_loader import SHIPPED, load_graph
    d, run, path = tmp_path / "certs", tmp_path / "run", tmp_path / "s.mcap"
    make_certs(d, load_graph(SHIPPED["pursuit"]))
    p = swerve("run", "--headless", "--no-figures", "--secure", str(d), "--out", str(run),
               "--time-limit", "60", "--x0", "9", "9", "--record", str(path), "--foxglove", "0")
    echo = top = None
    try:
        assert wait_until(lambda: path.exists() and (run / "bus.json").exists(), 300, 0.2), \
            p.stderr.read() if p.poll() is not None else "no recorder"
        bus = json.loads((run / "bus.json").read_text())
        echo = swerve("echo", "estimate", "--connect", bus["bus"]["connect"][0], "--secure",
                      str(d), "--game", bus["game"], "--count", "2", "--duration", "120")
        # the game runs (truth on disk every 0.2 s): its topics, as the monitor
        assert wait_until(lambda: path.stat().st_size > 20_000, 300, 0.2)
        top = swerve("topics", "--run", str(run), "--duration", "1", "--json")
        t_out, t_err = top.communicate(timeout=120)
        e_out, e_err = echo.communicate(timeout=120)
        out, err = p.communicate(timeout=300)
    finally:
        for q in (p, echo, top):
            if q is not None and q.poll() is None:
                q.kill()
    assert p.returncode == 0, err[-2000:]
    assert top.returncode == 0, t_err
    seen = json.loads(t_out)
    assert {"recorder", "foxglove", "plant", "pursuer"} <= set(seen["alive"])
    assert seen["topics"]["truth"]["n"] > 0 and seen["topics"]["truth"]["publishers"] == [
        {"name": "plant", "alive": True}]
    assert echo.returncode == 0, e_err
    lines = [json.loads(x) for x in e_out.splitlines()]
    assert [x["type"] for x in lines] == ["SpeedEstimate"] * 2
    live = json.loads((run / "report.json").read_text())
    assert live["captured"] is True
    nothing_lost(read_recording(path), live)
    served = json.loads((run / "foxglove.out").read_text().split("served ", 1)[1])
    assert all(served.get(c, 0) > 0 for c in ("/scene", "/partition", "/v_hat", "/update")), \
        served
