"""The pursuer (Sec. 6.3.2, 6.3.4) as a service: wires the measurements to the estimator of
common/pursuit/estimator (Kalman filter, Eq. 6.21 averaged over about 1 s) and the switched law
on the latest partition to `u`. Information cases of Sec. 6.5.2: (i) perfect, u from V*;
(ii) true position in the law, estimated speed; (iii) estimated position and speed (default)."""

from __future__ import annotations

import logging
import threading
import time
from pathlib import Path

import numpy as np

from ...common import messages as M
from ...common.pursuit.feedback import pursuer_optimal_u, switched_u
from ...common.pursuit.game import Game
from ...common.grid import Controls, Grid
from ...common.pursuit.partition import Partition, initial_partition
from ...common.pursuit.estimator import ControlHold, SpeedEstimator
from ...common.versions import ACCEPT, JUMP, OLD, VersionGate, unpack
from ..bus import Bus
from ..runtime import summary, write_stats
from .plant import CONTROL_DELAY_TICKS
from .value_cache import cached_value

log = logging.getLogger("swerve.pursuer")


def run(cfg: dict, stop: threading.Event) -> int:
    p = cfg["params"]
    game = Game(p["vp"], p["ve"], p["r"], p["l"])
    grid = Grid(int(p["grid"]), float(p["bound"]))
    controls = Controls()
    case = str(p["case"])
    dT = float(p["dT"])
    estimator = SpeedEstimator(game, dT, float(p["kf_gamma"]),
                               float(p["kf_lambda"]), float(p["ve_tau_s"]))
    # the plant acts on a u one tick after it was decided: the filter predicts with the u held,
    # the switched law is evaluated where its u will act (ControlHold)
    hold = ControlHold(CONTROL_DELAY_TICKS)
    state = {"partition": initial_partition(game, grid), "version": 0, "truth": None,
             "used": 0, "part_t": None}
    # the law keeps its last partition when no new one comes (a cut link, a dead update);
    # measurement ticks played on one older than stale_after are counted (issue 14 item 1)
    stale_after = float(p["partition_stale_s"])
    stale = {"ticks": 0, "max_age_s": 0.0}
    vf = None
    if case == "i":
        vf = cached_value(game, Grid(int(p["evader_grid"]), grid.bound), controls,
                          Path(p["cache"]).expanduser())
    switched_u(np.array([2.0, 0.0]), state["partition"], game, controls)  # warm-up
    lock = threading.Lock()
    e2e_ms: list[float] = []
    bus = Bus("pursuer", cfg["game"], cfg["bus"])
    gate = VersionGate()

    def on_partition(m: M.PartitionMsg) -> None:
        if m.n != grid.n:
            return
        part = Partition(grid, M.unpack_labels(m.labels, m.n), tuple(m.laws), m.lookahead)
        with lock:
            # latest wins, by a bounded step per publisher and epoch (a restarted
            # control-update announces a new epoch); a huge jump is rejected and counted
            verdict = gate.offer(m.hdr.sender, *unpack(m.version))
            if verdict == JUMP:
                log.warning("partition version %d from %s: a jump beyond the bound, rejected",
                            m.version, m.hdr.sender)
            if verdict == ACCEPT:
                state.update(partition=part, version=m.version, used=state["used"] + 1,
                             part_t=time.monotonic())
                e2e_ms.append((time.monotonic() - m.est_meas_t_mono) * 1e3)

    def on_truth(m: M.PlantTruth) -> None:
        with lock:
            state["truth"] = np.array([m.x1, m.x2])

    def on_meas(m: M.EvaderMeasurement) -> None:
        with lock:
            est = estimator.step(m.z1, m.z2, hold.held)
            ve_hat, var, xh = est.ve_hat, est.ve_var, est.x_hat
            truth = state["truth"]
            part = state["partition"]
            now = time.monotonic()
            if state["part_t"] is None:
                state["part_t"] = now  # the game's first tick: P0 is fresh
            age = now - state["part_t"]
            stale["max_age_s"] = max(stale["max_age_s"], age)
            if age > stale_after:
                stale["ticks"] += 1
        bus.publish("estimate", lambda h: M.SpeedEstimate(h, m.t, ve_hat, var, float(xh[0]),
                                                          float(xh[1]), m.hdr.seq, m.hdr.t_mono))
        if case == "i" and truth is not None:
            # at the lead like cases ii, iii: on the refined V* (value_cache) at the truth itself
            # the minimax law lost 10 of 44 games of the live loop's replica (one-tick hold),
            # every one from (2, 0); with the lead 44/44 (on grid 101 alone it was the reverse)
            u = pursuer_optimal_u(hold.lead(truth, game, dT), vf, game, controls)
        elif case == "ii" and truth is not None:
            u = switched_u(hold.lead(truth, game, dT), part, game, controls)
        else:
            u = switched_u(hold.lead(xh, game, dT), part, game, controls)
        with lock:
            hold.decide(u)
        bus.publish("u", lambda h: M.PursuerControl(h, m.t, float(u)))

    def on_event(m: M.GameEvent) -> None:
        if m.kind == "end":
            stop.set()
    bus.subscribe("partition", on_partition)
    if case in ("i", "ii"):
        bus.subscribe("truth", on_truth)
    bus.subscribe("measurement", on_meas)
    bus.subscribe("event", on_event)
    try:
        while not stop.wait(0.1):
            pass
        write_stats(cfg["out"], "pursuer", {
            "messages": bus.stats_dict(), "partitions_used": state["used"],
            "partition_versions": {"old": gate.counts[OLD], "rejected_jumps": gate.counts[JUMP]},
            "e2e_estimate_to_partition_ms": summary(e2e_ms),
            "partition_stale": {"ticks": stale["ticks"], "seconds": stale["ticks"] * dT,
                                "max_age_s": stale["max_age_s"], "after_s": stale_after},
            "latency_ms": bus.latency_summary(),
        })
        return 0
    finally:
        bus.close()
