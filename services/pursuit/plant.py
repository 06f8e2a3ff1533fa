"""The plant (Sec. 6.3.1, 6.4 "Set Pace"): integrates the reduced game at dT paced to wall-clock
deadlines, holds the latest u and d (zero-order hold), publishes the truth and noisy evader
measurements, detects capture and ends the game. Counts stale inputs, misses and jitter.

A plant restarted mid-game resumes it: the referee repeats `start` every second with the
last truth it saw (`resume`: t, x), and a plant that joins late starts from there instead of
x0 at t = 0 (issue 17 item 2). Its stats are written every second of game time, so a killed
plant's successor adds to them (services/runtime.write_stats). A plant that loses its router
(the launcher froze: services/failsafe.RouterWatch) halts the game where it is (`halted_at_s`)
and waits for the end."""

from __future__ import annotations

import threading
import time

import numpy as np

from ...common import messages as M
from ...common.pursuit.game import Game
from ...common.integrate import rk4_hold
from ..bus import Bus
from ..runtime import Pacer, summary, write_stats

# Ticks from a control's decision to its action: the loop below reads the latest u and d, then
# publishes z_k and integrates to t_{k+1} with them, so a u decided on z_k acts over
# [t_{k+1}, t_{k+2}] (when it arrives within the period). The pursuer's estimator and law need
# it (common/pursuit/estimator.ControlHold); the batch of Fig. 6.5 plays with 0.
CONTROL_DELAY_TICKS = 1
# the fraction of the period from which the plant does its own work between ticks (below)
MID_PERIOD = 0.5


def run(cfg: dict, stop: threading.Event) -> int:
    p = cfg["params"]
    game = Game(p["vp"], p["ve"], p["r"], p["l"])
    dyn = game.dynamics()
    dT = float(p["dT"])
    zeta_std = float(np.sqrt(p["zeta"]))  # zeta is the variance (Sec. 6.4)
    rng = np.random.default_rng(p["seed"])
    x = np.array(p["x0"], dtype=float)
    time_limit = float(p["time_limit"])
    latest = {"u": None, "d": None}
    started = threading.Event()
    resume: dict = {}
    lock = threading.Lock()
    bus = Bus("plant", cfg["game"], cfg["bus"], announce=False)
    bus.subscribe("u", lambda m: _store(lock, latest, "u", m))
    bus.subscribe("d", lambda m: _store(lock, latest, "d", m))

    def on_event(m: M.GameEvent) -> None:
        if m.kind == "start" and not started.is_set():
            r = m.detail.get("resume")
            if isinstance(r, dict):
                resume.update(r)
            started.set()
        elif m.kind == "end" and m.hdr.sender != "plant":
            stop.set()
    bus.subscribe("event", on_event)
    stale = {"u": 0, "d": 0}
    captured, t, halted = False, 0.0, None
    pacer = Pacer(dT)

    def stats() -> dict:
        return {"captured": captured, "capture_time_s": t if captured else None,
                "tick_jitter_ms": summary(pacer.jitter_ms), "deadline_misses": pacer.misses,
                "stale_inputs": dict(stale), "messages": bus.stats_dict(),
                "latency_ms": bus.latency_summary(), "resumed_at_s": resume.get("t"),
                "halted_at_s": halted}
    try:
        # alive once it hears what it reads (the launcher then starts); inside the try: a
        # failed announce still closes the bus (its callback threads would keep the process)
        bus.announce()
        while not started.wait(0.05):
            if stop.is_set():
                return 0
        k0 = 0
        if resume:  # the game went on without us: continue from the referee's last truth
            k0 = int(round(float(resume["t"]) / dT))
            t = k0 * dT
            x = np.array(resume["x"], dtype=float)
        pacer = Pacer(dT)
        steps = int(round(time_limit / dT))
        for k in range(k0, steps):
            if bus.router is not None and bus.router.lost:
                # the launcher froze (its router, every node's bus, is gone): the vehicles
                # stop here -- the game is not played on open loop, nor resumed on stale state
                halted = t
                break
            with lock:
                um, dm = latest["u"], latest["d"]
                arrived = {"u": latest.get("u_at"), "d": latest.get("d_at")}
            now = time.monotonic()
            u = um.u if um else 0.0
            d = dm.d if dm else 0.0
            # by this machine's clock (the arrival): a sender on another machine stamps with
            # its own monotonic clock, which is not ours (issue 14 item 5)
            for name in ("u", "d"):
                if arrived[name] is None or now - arrived[name] > 2 * dT:
                    stale[name] += 1
            bus.publish("truth", lambda h: M.PlantTruth(h, t, float(x[0]), float(x[1]), u, d))
            z = x + rng.normal(0.0, zeta_std, 2)
            bus.publish("measurement", lambda h: M.EvaderMeasurement(h, t, float(z[0]), float(z[1])))
            if float(np.hypot(*x)) <= game.l:
                captured = True
                break
            # the next state and the periodic stats before the wait, so the truth goes out
            # right at its deadline (its stamp is the tick: an offline report recovers the
            # tick jitter from the recorded stamps, services/recording_report), but not
            # before the middle of the period: right after the tick the pursuer's estimate,
            # the update and the partition (e2e_estimate_to_partition_ms, ~6 ms) want the
            # cores. Measured with the work at the tick (default runs, seeds 0-4, load 1.3-16):
            # the e2e samples of the stats file's ticks (every 10th) had medians 1.4-3.6 ms
            # above the other ticks' -- the samples a p99 of 90-190 is made of.
            if stop.wait(max(0.0, pacer.at(MID_PERIOD) - time.monotonic())):
                break
            x_next = rk4_hold(dyn, x, u, d, dT, int(p["substeps"]))
            if (k + 1) % max(1, int(round(1.0 / dT))) == 0:
                write_stats(cfg["out"], "plant", stats())
            if not pacer.wait(stop):
                break
            x, t = x_next, (k + 1) * dT
        if halted is not None:  # the referee ends the game when its launcher runs again
            while not stop.wait(0.1):
                pass
            write_stats(cfg["out"], "plant", stats())
            return 0
        detail = {"captured": captured, "t": t, "x": [float(x[0]), float(x[1])]}
        if captured:
            bus.publish("event", lambda h: M.GameEvent(h, "capture", detail))
        bus.publish("event", lambda h: M.GameEvent(h, "end", detail))
        write_stats(cfg["out"], "plant", stats())
        time.sleep(0.2)  # let the end event leave before the session closes
        return 0
    finally:
        bus.close()


def _store(lock, latest, key, msg) -> None:
    with lock:
        latest[key] = msg
        latest[f"{key}_at"] = time.monotonic()
