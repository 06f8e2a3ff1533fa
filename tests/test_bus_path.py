"""The estimate -> partition path (issue 10 item 7): the plant keeps its own work between ticks
out of the first half of the period (services/pursuit/plant.MID_PERIOD), where the pursuer's
estimate, the control update and the partition run."""

import json
import threading
import time

import pytest

from swerve.common import messages as M
from swerve.services.bus import Bus
from swerve.services.supervisor import free_port

from helpers import wait_until

PARAMS = {"vp": 2.0, "ve": 1.0, "r": 1.0, "l": 0.75, "x0": [2.0, 0.0], "dT": 0.1,
          "zeta": 0.3, "seed": 0, "time_limit": 2.5, "substeps": 4}


@pytest.mark.e2e
def test_the_plant_writes_its_stats_in_the_second_half_of_the_period(tmp_path):
    """Right after a tick the pursuer's estimate, the update and the partition want the
    cores: the plant's own work (the next state, the stats file once a second) waits for the
    middle of the period. The plant's run() on a real session; each rewrite of plant.json is
    timed against the truth of its tick (both wall clock)."""
    from swerve.services.pursuit import plant

    port = free_port()
    router = Bus("launcher", "t", {"mode": "router", "listen": [f"tcp/127.0.0.1:{port}"]})
    truths: list[float] = []
    router.subscribe("truth", lambda m: truths.append(m.hdr.t_wall))
    stop = threading.Event()
    cfg = {"game": "t", "out": str(tmp_path), "params": PARAMS,
           "bus": {"mode": "client", "connect": [f"tcp/127.0.0.1:{port}"]}}
    th = threading.Thread(target=plant.run, args=(cfg, stop), daemon=True)
    th.start()
    stats = tmp_path / "plant.json"
    writes: list[float] = []  # the file's mtimes
    try:
        assert wait_until(lambda: "plant" in router.alive(0.3), 10.0)
        for _ in range(50):  # the start, until the plant plays
            router.publish("event", lambda h: M.GameEvent(h, "start", {}))
            if wait_until(lambda: truths, 0.2):
                break
        last = None
        end = time.monotonic() + 6.0
        while th.is_alive() and time.monotonic() < end:
            try:
                mt = stats.stat().st_mtime
            except FileNotFoundError:
                mt = None
            if mt is not None and mt != last:
                last = mt
                writes.append(mt)
            time.sleep(0.0005)
    finally:
        stop.set()
        th.join(5.0)
        router.close()
    assert json.loads(stats.read_text())["captured"] is False
    dT = PARAMS["dT"]
    # the two periodic writes (game time 1 s and 2 s) and the final one; each at least 0.4 dT
    # after its tick's truth (at the tick itself it was 0.3-3 ms)
    assert len(writes) >= 2, writes
    lags = [mt - max(tw for tw in truths if tw <= mt) for mt in writes]
    assert all(0.4 * dT <= lag < 1.5 * dT for lag in lags), lags
