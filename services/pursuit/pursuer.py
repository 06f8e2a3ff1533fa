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

# e2e_estimate_to_partition_ms in its parts (report.json `e2e_parts_ms`): the measurement's
# way to the pursuer (plant's send stamp -> receipt), the estimator step and the estimate's
# stamp, the round trip estimate -> partition less the update's own compute_ms (two bus hops,
# the control update's wake-up, encoding and decoding: on the pursuer's clock alone, so it
# holds across machines), and the update (compute_ms); they add up to the e2e time
E2E_PARTS = ("measurement_hop", "estimator", "bus_round_trip", "update")
E2E_KEEP = 64  # estimates remembered for the split (a partition answers one of the newest)


def e2e_parts(split: tuple[float, float, float], now: float,
              compute_ms: float) -> tuple[float, ...]:
    """The parts of E2E_PARTS in ms for a partition received at `now` (monotonic s) that
    answers the estimate of split = (its measurement's send stamp, the measurement's receipt,
    the estimate's send stamp), computed in compute_ms."""
    meas_t, t_in, est_t = split
    return ((t_in - meas_t) * 1e3, (est_t - t_in) * 1e3,
            (now - est_t) * 1e3 - compute_ms, compute_ms)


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
    # the e2e time in its parts, per partition (e2e_parts below): the stamps of the estimate
    # it answers, by the estimate's seq (the newest E2E_KEEP estimates)
    sent: dict[int, tuple[float, float, float]] = {}
    parts: dict[str, list[float]] = {k: [] for k in E2E_PARTS}
    bus = Bus("pursuer", cfg["game"], cfg["bus"], announce=False)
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
                now = time.monotonic()
                e2e_ms.append((now - m.est_meas_t_mono) * 1e3)
                split = sent.get(m.est_seq)
                if split is not None:
                    for key, ms in zip(E2E_PARTS, e2e_parts(split, now, m.compute_ms)):
                        parts[key].append(ms)

    def on_truth(m: M.PlantTruth) -> None:
        with lock:
            state["truth"] = np.array([m.x1, m.x2])

    def on_meas(m: M.EvaderMeasurement) -> None:
        t_in = time.monotonic()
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
        est_msg = bus.publish("estimate", lambda h: M.SpeedEstimate(
            h, m.t, ve_hat, var, float(xh[0]), float(xh[1]), m.hdr.seq, m.hdr.t_mono))
        if est_msg is not None:
            with lock:
                sent[est_msg.hdr.seq] = (m.hdr.t_mono, t_in, est_msg.hdr.t_mono)
                sent.pop(est_msg.hdr.seq - E2E_KEEP, None)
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
        # alive once it hears what it reads (the launcher then starts); inside the try: a
        # failed announce still closes the bus (its callback threads would keep the process)
        bus.announce()
        while not stop.wait(0.1):
            pass
        write_stats(cfg["out"], "pursuer", {
            "messages": bus.stats_dict(), "partitions_used": state["used"],
            "partition_versions": {"old": gate.counts[OLD], "rejected_jumps": gate.counts[JUMP]},
            "e2e_estimate_to_partition_ms": summary(e2e_ms),
            "e2e_parts_ms": {k: summary(v) for k, v in parts.items()},
            "partition_stale": {"ticks": stale["ticks"], "seconds": stale["ticks"] * dT,
                                "max_age_s": stale["max_age_s"], "after_s": stale_after},
            "latency_ms": bus.latency_summary(),
        })
        return 0
    finally:
        bus.close()
