"""MCAP recording, reading back, topics/echo and the offline report's pieces (issue 15),
against a real Zenoh router on loopback and real `swerve` processes."""

import json
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
import zenoh

from swerve.common import messages as M
from swerve.common.msgjson import to_json
from swerve.services.bus import Bus, session_config
from swerve.services.recording import Recorder, RecordingError, read_recording
from swerve.services.recording_report import offline_report, pacer_jitter
from swerve.services.supervisor import free_port

from helpers import wait_until

GAME = f"rec{os.getpid()}"


@pytest.fixture
def router():
    ep = f"tcp/127.0.0.1:{free_port()}"
    r = zenoh.open(session_config(mode="router", listen=[ep]))
    yield ep
    r.close()


def client(ep):
    return {"mode": "client", "connect": [ep]}


def publish_game(bus, n=60, period=0.0):
    """truth at every step, a partition every 10th, start/end events; returns what went out."""
    labels = np.random.default_rng(1).integers(0, 3, (51, 51)).astype(np.int8)
    sent = {"truth": [], "partition": [], "event": []}
    sent["event"].append(bus.publish("event", lambda h: M.GameEvent(
        h, "start", {"params": {"dT": 0.1, "r": 1.0, "l": 0.75}})))
    for k in range(n):
        sent["truth"].append(bus.publish("truth", lambda h: M.PlantTruth(
            h, k * 0.1, 2.0 + 0.01 * k, 1.0 / 3.0, 0.5, 0.1 + 0.2)))
        if k % 10 == 0:
            sent["partition"].append(bus.publish("partition", lambda h: M.PartitionMsg(
                h, k + 1, 51, 10.0, M.pack_labels(labels), ("a", "b"), 0.5, 0.9, 1.25, k,
                h.t_mono - 0.004)))
        if period:
            time.sleep(period)
    sent["event"].append(bus.publish("event", lambda h: M.GameEvent(h, "end", {"t": 6.0})))
    return sent


@pytest.mark.e2e  # Zenoh's runtime threads stay in this process: kept out of the fast tier,
# whose later tests fork (a fork while one of them holds a lock can hang the child)
def test_recording_has_every_message_exactly(router, tmp_path):
    path = tmp_path / "g.mcap"
    rec = Recorder(client(router), GAME, path)
    bus = Bus("plant", GAME, client(router))
    try:
        assert wait_until(lambda: "recorder" in bus.alive(0.3), 5.0)
        sent = publish_game(bus, period=0.002)
        total = sum(len(v) for v in sent.values())
        assert wait_until(lambda: sum(c["received"] for c in rec.stats()["messages"].values())
                          == total, 5.0)
    finally:
        st = rec.close()
        bus.close()
    r = read_recording(path)
    assert r.complete and r.game == GAME
    # nothing lost: per topic, the file's count is the recorder's `received` (and what was sent)
    assert r.counts() == {t: c["received"] for t, c in st["messages"].items()}
    assert r.counts() == {t: len(v) for t, v in sent.items()}
    assert r.stats == st
    for topic, msgs in sent.items():
        got = r.of(topic)
        assert [m.obj for m in got] == [to_json(m) for m in msgs]  # every field, exactly
        for m, orig in zip(got, msgs):
            assert m.publish_ns == round(orig.hdr.t_wall * 1e9)
            # log time = receipt: after the publisher's stamp, within a second of it
            assert 0 <= m.rx_mono(r.shift_ns) - orig.hdr.t_mono < 1.0
    from mcap.reader import make_reader  # the library's own indexed reader agrees
    with open(path, "rb") as fh:
        summ = make_reader(fh).get_summary()
    assert {c.topic: c.message_encoding for c in summ.channels.values()} == \
        {t: "json" for t in sent}
    assert {s.encoding for s in summ.schemas.values()} == {"jsonschema"}


def test_not_a_recording_is_a_clear_error(tmp_path):
    bad = tmp_path / "x.mcap"
    bad.write_bytes(b"not an mcap file at all")
    with pytest.raises(RecordingError):
        read_recording(bad)
    with pytest.raises(RecordingError):
        read_recording(tmp_path / "missing.mcap")


def swerve(*args, **kw):
    return subprocess.Popen([sys.executable, "-m", "swerve.services.cli", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


@pytest.mark.e2e
def test_killed_recorder_leaves_what_it_flushed(router, tmp_path):
    path = tmp_path / "k.mcap"
    p = swerve("record", str(path), "--connect", router, "--game", GAME, "--until", "signal")
    bus = Bus("plant", GAME, client(router))
    try:
        assert wait_until(lambda: "recorder" in bus.alive(0.3), 20.0), p.stderr.read()
        sent = publish_game(bus, n=40, period=0.002)
        time.sleep(0.6)  # > FLUSH_S: on disk
        p.send_signal(signal.SIGKILL)
        p.wait(5)
    finally:
        bus.close()
        if p.poll() is None:
            p.kill()
    r = read_recording(path)
    assert not r.complete and r.stats is None
    assert r.counts() == {t: len(v) for t, v in sent.items()}


@pytest.mark.e2e
def test_topics_and_echo_see_a_live_game(router, tmp_path):
    bus = Bus("plant", GAME, client(router))
    stop = threading.Event()

    def pump():
        k = 0
        while not stop.wait(0.05):
            k += 1
            bus.publish("truth", lambda h: M.PlantTruth(h, k * 0.1, 1.0, 2.0, 0.0, 0.0))
    th = threading.Thread(target=pump, daemon=True)
    th.start()
    try:
        e = swerve("echo", "truth", "--connect", router, "--count", "3")
        t = swerve("topics", "--connect", router, "--duration", "1.5", "--json")
        out, err = e.communicate(timeout=30)
        assert e.returncode == 0, err
        lines = [json.loads(x) for x in out.splitlines()]
        assert len(lines) == 3 and all(x["type"] == "PlantTruth" and x["x2"] == 2.0
                                       for x in lines)
        out, err = t.communicate(timeout=30)
        assert t.returncode == 0, err
        res = json.loads(out)
        assert res["game"] == GAME and "plant" in res["alive"]
        tr = res["topics"]["truth"]
        assert tr["type"] == "PlantTruth" and 10 <= tr["rate_hz"] <= 25
        assert tr["publishers"] == [{"name": "plant", "alive": True}]
    finally:
        stop.set()
        th.join(2)
        bus.close()
    # nothing there: exit 4 with one line; a bad endpoint: exit 2
    e = swerve("echo", "truth", "--connect", router, "--count", "1")
    out, err = e.communicate(timeout=30)
    assert e.returncode == 4 and len(err.strip().splitlines()) == 1, err


def test_pacer_jitter_recovers_the_ticks():
    rng = np.random.default_rng(0)
    t0, dT = 1000.0, 0.1
    jit = np.abs(rng.normal(0, 2e-4, 50))
    jit[0] = 3e-4  # the first stamp late (the first publish declares the publisher)
    jit[7] = 0.0
    stamps = list(t0 + np.arange(50) * dT + jit)
    j, misses = pacer_jitter(stamps, dT)
    assert misses == 0 and np.allclose(j, jit[1:] * 1e3, atol=1e-6)
    # a stall of 3 periods: the pacer skips the missed deadlines, as runtime.Pacer does
    s2 = [t0, t0 + 0.1, t0 + 0.2 + 0.35, t0 + 0.6, t0 + 0.7]
    j, misses = pacer_jitter(s2, dT)
    assert misses == 3 and len(j) == 4 and abs(j[1] - 50.0) < 1e-6 and abs(j[2]) < 1e-6


@pytest.mark.parametrize("argv", [
    ["record", "x.txt", "--connect", "tcp/127.0.0.1:7447"],
    ["record", "EXISTS", "--connect", "tcp/127.0.0.1:7447"],
    ["record", "y.mcap"],
    ["record", "y.mcap", "--run", "NOWHERE"],
    ["record", "y.mcap", "--connect", "nonsense"],
    ["record", "y.mcap", "--connect", "tcp/127.0.0.1:7447", "--duration", "-1"],
    ["topics", "--connect", "tcp/127.0.0.1:7447", "--duration", "0"],
    ["echo", "truth"],
    ["echo", "truth", "--connect", "tcp/127.0.0.1:7447", "--count", "0"],
    ["replay", "EXISTS"],
    ["replay", "EXISTS", "--connect", "tcp/127.0.0.1:7447", "--listen", "tcp/127.0.0.1:1"],
    ["replay", "NOWHERE.mcap", "--connect", "tcp/127.0.0.1:7447"],
    ["replay", "EXISTS", "--connect", "tcp/127.0.0.1:7447", "--speed", "0"],
    ["report", "NOWHERE.mcap", "--out", "OUT"],
    ["report", "EXISTS", "--out", "EXISTS"],
    ["report", "EXISTS"],
    ["foxglove", "--connect", "tcp/127.0.0.1:7447", "--port", "70000"],
    ["run", "--record", "EXISTS"],
    ["run", "--record", "z.txt"],
    ["run", "--foxglove", "-5"],
    ["launch", "deploy/one-machine.toml", "--machine", "sim-host", "--record", "EXISTS"],
])
def test_bad_input_is_one_line_and_exit_2(argv, tmp_path, capsys):
    from swerve.services.cli import main

    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"junk")  # exists, and is no recording
    from swerve.services.graph_loader import SHIPPED

    sub = {"EXISTS": str(bad), "deploy/one-machine.toml": str(SHIPPED["pursuit"]), "NOWHERE": str(tmp_path / "nowhere"),
           "NOWHERE.mcap": str(tmp_path / "nowhere.mcap"), "OUT": str(tmp_path / "out")}
    argv = [sub.get(a, a.replace("y.mcap", str(tmp_path / "y.mcap"))) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and err.startswith("swerve: error:"), err
