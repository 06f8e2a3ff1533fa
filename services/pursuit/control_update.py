"""The control update (Sec. 6.3.4, 6.4): recomputes the partition for the newest speed estimate
(criterion 3) and publishes it. Runs on every new estimate (update_pause = 0, the default) or
with a pause between updates (the dissertation: 0.1 s); the updates are warm-started from the
previous ones (partition.PartitionUpdater); on a failed computation it keeps serving the last
good partition.

The estimate is mapped to the speed the update assumes by partition.ve_hat_for_update: clamped
into the declared range [0, ve_hat_max] (default 0.99 vp; the update needs ve_hat < vp) and
rounded to the quantum the batch experiment uses. Clamps are counted and reported
(`ve_hat_clamped`), a non-finite estimate is rejected and counted; the partition message carries
the speed it was computed for. `updates` in the stats logs every update (game time, estimate,
speed used, ms, how it started, check ms) for the report's diagnosis.
"""

from __future__ import annotations

import logging
import threading
import time

from ...common import messages as M
from ...common.errors import SwerveError
from ...common.pursuit.game import Game
from ...common.grid import Controls, Grid
from ...common.pursuit.fig59 import checked_update
from ...common.pursuit.partition import (ABOVE, BELOW, PartitionUpdater, update_partition,
                                         ve_hat_for_update, ve_hat_top)
from ..bus import Bus
from ...common.versions import pack
from ..failsafe import incarnation
from ..runtime import summary, write_stats

log = logging.getLogger("swerve.control_update")
# Fig. 5.9's alternatives are tried only within this much of an update's time: each costs the
# on-line invariance test (0.1-1 s at grid 51), so after the first one has been measured the
# service reports a failing verdict without trying more (the estimates move on meanwhile)
CHECK_BUDGET_S = 0.05
UPDATE_LOG = 5000  # updates logged per run in the stats (a 60 s game at 10 Hz has 600)


def run(cfg: dict, stop: threading.Event) -> int:
    p = cfg["params"]
    game = Game(p["vp"], p["ve"], p["r"], p["l"])
    grid = Grid(int(p["grid"]), float(p["bound"]))
    controls = Controls()
    pause = float(p["update_pause"])
    ve_max = p.get("ve_hat_max")
    top = ve_hat_top(game, ve_max)
    update_partition(game, 1.0, grid, controls)  # warm-up (JIT compile or cache load)
    updater = PartitionUpdater(game, grid, controls)
    # the ladder's floor, and a warm start from it: loads the warm kernel (kernels.fmsl_from)
    # now -- left to the first warm update of the game it took 16-93 ms there (measured)
    # and Theorem 10's check (fig59: its jitted border pass is loaded here, not on the game's
    # first update)
    checked_update(updater, 0.5)
    checked_update(updater, 0.6)
    latest: dict = {"est": None}
    fresh = threading.Event()
    bus = Bus("control-update", cfg["game"], cfg["bus"], announce=False)
    # (epoch, count): the epoch is this node's incarnation, a restart counts from 1 again and
    # announces itself by the higher epoch (common/versions: the pursuer's bounded-step gate)
    epoch, version = incarnation(), 0

    def on_est(m: M.SpeedEstimate) -> None:
        latest["est"] = (m, time.monotonic())  # one store: the loop reads both as one
        fresh.set()

    def on_event(m: M.GameEvent) -> None:
        if m.kind == "end":
            stop.set()
            fresh.set()
    bus.subscribe("estimate", on_est)
    bus.subscribe("event", on_event)
    times_ms: list[float] = []
    check_ms: list[float] = []  # Fig. 5.9's check (and loop), part of times_ms
    # from the estimate's arrival (the bus callback) to the update's start: this loop's wake-up
    wake_ms: list[float] = []
    verdicts: dict = {"ok": 0, "failed": 0, "last_reason": ""}
    alt_cost = [0.0]  # measured cost of one Fig. 5.9 alternative: tried while it fits the budget
    failures = 0
    clamped = {"above": 0, "below": 0, "rejected": 0, "max_estimate": None}
    log_rows: list[list] = []
    try:
        # alive once it hears what it reads (the launcher then starts); inside the try: a
        # failed announce still closes the bus (its callback threads would keep the process)
        bus.announce()
        while not stop.is_set():
            if not fresh.wait(0.5):
                continue
            fresh.clear()
            if latest["est"] is None or stop.is_set():
                continue
            est, arrived = latest["est"]
            t0 = time.perf_counter()
            wake_ms.append((time.monotonic() - arrived) * 1e3)
            try:
                ve_used, where = ve_hat_for_update(est.ve_hat, game, top)
            except SwerveError as exc:
                clamped["rejected"] += 1
                log.warning("estimate rejected (%s)", exc)
                continue
            if where == ABOVE:
                clamped["above"] += 1
            elif where == BELOW:
                clamped["below"] += 1
            if clamped["max_estimate"] is None or est.ve_hat > clamped["max_estimate"]:
                clamped["max_estimate"] = float(est.ve_hat)
            try:
                up, verdict = checked_update(updater, ve_used, budget_s=CHECK_BUDGET_S,
                                             alt_cost_s=alt_cost[0])
                alt_cost[0] = max(alt_cost[0], verdict.alt_seconds)
            except SwerveError as exc:
                failures += 1
                log.error("update for ve_hat=%.3f failed (%s); serving the last partition",
                          est.ve_hat, exc)
                continue
            ms = (time.perf_counter() - t0) * 1e3
            times_ms.append(ms)
            check_ms.append(verdict.seconds * 1e3)
            if len(log_rows) < UPDATE_LOG:
                log_rows.append([round(float(est.t), 3), round(float(est.ve_hat), 4), ve_used,
                                 round(ms, 3), updater.last_start,
                                 round(verdict.seconds * 1e3, 3)])
            if verdict.ok:
                verdicts["ok"] += 1
            else:
                verdicts["failed"] += 1
                verdicts["last_reason"] = verdict.reason
                log.warning("Theorem 10 fails at ve_hat=%.3f: %s", est.ve_hat, verdict.reason)
            version += 1
            part = up.partition
            bus.publish("partition", lambda h: M.PartitionMsg(
                h, pack(epoch, version), grid.n, grid.bound, M.pack_labels(part.labels), part.laws,
                part.lookahead, ve_used, ms, est.hdr.seq, est.meas_t_mono, int(verdict.ok),
                verdict.reason[:512], verdict.seconds * 1e3))
            if pause > 0 and stop.wait(pause):
                break
        write_stats(cfg["out"], "control-update", {
            "update_ms": summary(times_ms), "failures": failures, "messages": bus.stats_dict(),
            "update_starts": dict(updater.counts),
            "thm10": dict(verdicts), "check_ms": summary(check_ms),
            "wake_ms": summary(wake_ms),
            "latency_ms": bus.latency_summary(),
            "ve_hat_clamped": {**clamped, "range": [0.0, top]},
            "updates": log_rows,
        })
        return 0
    finally:
        bus.close()
