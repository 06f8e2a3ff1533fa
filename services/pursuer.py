"""The pursuer (Sec. 6.3.2, 6.3.4): Kalman filter on the evader measurements (filterpy,
Eq. 6.11-6.19, gamma = 10, lambda = 40), the speed estimate of Eq. 6.21, and the switched law on
the latest partition. Information cases of Sec. 6.5.2: (i) perfect, u from V*; (ii) true position
in the law, estimated speed; (iii) estimated position and speed (default)."""

from __future__ import annotations

import threading

import numpy as np
from filterpy.kalman import KalmanFilter

from ..common import messages as M
from ..common.feedback import pursuer_optimal_u, switched_u
from ..common.game import Game
from ..common.grid import Controls, Grid
from ..common.partition import Partition, initial_partition
from .bus import Bus
from .runtime import summary, write_stats


def make_filter(dT: float, q_gamma: float = 10.0, r_lambda: float = 40.0) -> KalmanFilter:
    kf = KalmanFilter(dim_x=4, dim_z=2)
    kf.F = np.array([[1, 0, dT, 0], [0, 1, 0, dT], [0, 0, 1, 0], [0, 0, 0, 1]], dtype=float)  # 6.12
    kf.H = np.array([[1, 0, 0, 0], [0, 1, 0, 0]], dtype=float)  # 6.16
    kf.Q = q_gamma * np.diag([0.0, 0.0, 1.0, 1.0])  # 6.14
    kf.R = r_lambda * np.eye(2)  # 6.17
    kf.P *= 10.0
    return kf


def speed_estimate(kf: KalmanFilter, game: Game, u: float) -> tuple[float, float]:
    """Eq. 6.21: |x_hat_dot - f_P(x_hat, u)|, and its variance to first order."""
    x1, x2, v1, v2 = kf.x.reshape(-1)
    w = game.vp * u / game.r
    e = np.array([v1 - (-w * x2), v2 - (w * x1 - game.vp)])
    s = float(np.hypot(*e))
    n = e / s if s > 1e-9 else np.array([1.0, 0.0])
    var = float(n @ kf.P[2:, 2:] @ n)
    return s, var


def run(cfg: dict, stop: threading.Event) -> int:
    p = cfg["params"]
    game = Game(p["vp"], p["ve"], p["r"], p["l"])
    grid = Grid(int(p.get("grid", 51)), float(p.get("bound", 10.0)))
    controls = Controls()
    case = str(p.get("case", "iii"))
    dT = float(p.get("dT", 0.1))
    kf = make_filter(dT, p.get("kf_gamma", 10.0), p.get("kf_lambda", 40.0))
    state = {"partition": initial_partition(game, grid), "version": 0, "u": 0.0, "truth": None,
             "started": False}
    vf = None
    if case == "i":
        from .evader import cached_value
        from pathlib import Path
        vf = cached_value(game, Grid(int(p.get("evader_grid", 101)), grid.bound), controls,
                          Path(p.get("cache", "~/.cache/swerve")).expanduser())
    switched_u(np.array([2.0, 0.0]), state["partition"], game, controls)  # warm-up
    lock = threading.Lock()
    e2e_ms: list[float] = []
    bus = Bus("pursuer", cfg["game"], cfg["bus"])

    def on_partition(m: M.PartitionMsg) -> None:
        if m.n != grid.n:
            return
        part = Partition(grid, M.unpack_labels(m.labels, m.n), tuple(m.laws), m.lookahead)
        with lock:
            if m.version > state["version"] or m.hdr.sender != state.get("from"):
                state.update(partition=part, version=m.version, **{"from": m.hdr.sender})
                import time as _t
                e2e_ms.append((_t.monotonic() - m.est_meas_t_mono) * 1e3)

    def on_truth(m: M.PlantTruth) -> None:
        with lock:
            state["truth"] = np.array([m.x1, m.x2])

    def on_meas(m: M.EvaderMeasurement) -> None:
        with lock:
            if not state["started"]:
                kf.x = np.array([[m.z1], [m.z2], [0.0], [-game.vp]])
                state["started"] = True
            else:
                kf.predict()
                kf.update(np.array([m.z1, m.z2]))
            ve_hat, var = speed_estimate(kf, game, state["u"])
            xh = kf.x.reshape(-1)[:2].copy()
            truth = state["truth"]
            part = state["partition"]
        bus.publish("estimate", lambda h: M.SpeedEstimate(h, m.t, ve_hat, var, float(xh[0]),
                                                          float(xh[1]), m.hdr.seq, m.hdr.t_mono))
        if case == "i" and truth is not None:
            u = pursuer_optimal_u(truth, vf, game, controls)
        elif case == "ii" and truth is not None:
            u = switched_u(truth, part, game, controls)
        else:
            u = switched_u(xh, part, game, controls)
        with lock:
            state["u"] = u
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
            "messages": bus.stats_dict(), "partitions_used": state["version"],
            "e2e_estimate_to_partition_ms": summary(e2e_ms),
            "latency_ms": {k: summary(v.latency_ms) for k, v in bus.stats.items() if v.latency_ms},
        })
        return 0
    finally:
        bus.close()
