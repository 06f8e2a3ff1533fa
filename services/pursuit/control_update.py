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

Between estimates the service computes ahead: the updates for the speeds within `ahead_window`
of the last one (partition.ahead_window), each warm-started from the one below it, while the
next estimate is not due (the estimates come once per plant period dT; with a pause, within
the pause until an estimate arrives). An estimate that lands on one of them is answered by it
(`reused`): the update's cost is paid in the idle time. The default run's estimate crosses
v_hat 1.26, where a warm update jumps from 0.5 to 4-8 ms (the HJB's band beyond the horizon,
README), and it moves by up to 0.07 per estimate (measured): both were the default run's
update p99.
"""

from __future__ import annotations

import collections
import logging
import threading
import time

from ...common import messages as M
from ...common.errors import SwerveError
from ...common.pursuit.game import Game
from ...common.grid import Controls, Grid
from ...common.pursuit.fig59 import checked_update
from ...common.pursuit.partition import (ABOVE, BELOW, VE_HAT_QUANTUM, PartitionUpdater,
                                         ahead_window, update_partition, ve_hat_for_update,
                                         ve_hat_top)
from ..bus import Bus
from ...common.versions import pack
from ..failsafe import incarnation
from ..realtime import background, policy
from ..runtime import summary, write_stats

log = logging.getLogger("swerve.control_update")
# Fig. 5.9's alternatives are tried only within this much of an update's time: each costs the
# on-line invariance test (0.1-1 s at grid 51), so after the first one has been measured the
# service reports a failing verdict without trying more (the estimates move on meanwhile)
CHECK_BUDGET_S = 0.05
UPDATE_LOG = 5000  # updates logged per run in the stats (a 60 s game at 10 Hz has 600)
# the work ahead starts this long after the estimate's arrival: until then the tick's messages
# (the partition to the pursuer, its u and the evader's d to the plant) pass, on both cores --
# started at once it took one of them and the bus round trip's p99 rose from 3.9-5.0 to
# 6.4-10.9 ms in the default runs (seeds 0-4, measured)
AHEAD_AFTER_S = 0.015
# and stops this long before the next estimate is due: a jitted update holds the GIL (the
# kernels are not nogil), so one still running then would hold up the estimate's own -- even
# its arrival, the bus callback; the forecast is the largest of the last 8 (a far warm start,
# the lower group's first, can cost more: the margin)
AHEAD_MARGIN_S = 0.01
# kept updates (PartitionUpdater.keep): the whole ladder of quanta where it fits this memory
# (18 n^2 bytes each: all 199 quanta of vp = 2 at grid 51 in 9 MB; 92 at grid 201), at least 32
KEEP_BYTES = 64 * 2**20


def run(cfg: dict, stop: threading.Event) -> int:
    p = cfg["params"]
    game = Game(p["vp"], p["ve"], p["r"], p["l"])
    grid = Grid(int(p["grid"]), float(p["bound"]))
    controls = Controls()
    pause = float(p["update_pause"])
    ve_max = p.get("ve_hat_max")
    top = ve_hat_top(game, ve_max)
    window = float(p["ahead_window"])
    period = float(p["dT"])
    update_partition(game, 1.0, grid, controls)  # warm-up (JIT compile or cache load)
    quanta = int(top / VE_HAT_QUANTUM) + 1
    updater = PartitionUpdater(game, grid, controls,
                               keep=max(32, min(quanta + 2, KEEP_BYTES // (18 * grid.n ** 2))))
    # the ladder's floor, and a warm start from it: loads the warm kernel (kernels.fmsl_from)
    # now -- left to the first warm update of the game it took 16-93 ms there (measured)
    # and Theorem 10's check (fig59: its jitted border pass is loaded here, not on the game's
    # first update)
    checked_update(updater, 0.5)
    t = time.perf_counter()
    checked_update(updater, 0.6)
    warm_s = time.perf_counter() - t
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
    ahead_ms: list[float] = []
    # the last ahead updates' seconds, the next one's forecast: at first the warm-up's step
    recent = collections.deque([warm_s], maxlen=8)
    ahead = {"deferred": 0, "failures": 0, "sched": None}  # sched: the work's policy

    def work_ahead(ve: float, begin: float, due: float) -> None:
        """The updates of ahead_window(ve) not kept yet, from `begin` while the next fits
        before `due` (time.monotonic)."""
        todo = [v for v in ahead_window(ve, window, top) if not updater.kept(v)]
        if not todo or fresh.wait(max(0.0, begin - time.monotonic())):
            return
        with background():  # off the tick's chain: not at its real-time priority
            ahead["sched"] = policy()
            for v in todo:
                if stop.is_set() or fresh.is_set():
                    return
                if time.monotonic() + max(recent, default=0.0) + AHEAD_MARGIN_S > due:
                    ahead["deferred"] += 1
                    return
                t = time.perf_counter()
                try:
                    updater.update(v, ahead=True)
                except SwerveError as exc:
                    ahead["failures"] += 1
                    log.error("update ahead for ve_hat=%.3f failed (%s)", v, exc)
                    return
                recent.append(time.perf_counter() - t)
                ahead_ms.append(recent[-1] * 1e3)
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
            published = time.monotonic()
            if window > 0:
                work_ahead(ve_used, arrived + AHEAD_AFTER_S,
                           published + pause if pause > 0 else arrived + period)
            if pause > 0 and stop.wait(max(0.0, published + pause - time.monotonic())):
                break
        write_stats(cfg["out"], "control-update", {
            "update_ms": summary(times_ms), "failures": failures, "messages": bus.stats_dict(),
            "update_starts": dict(updater.counts),
            "ahead": {"window": window, "ms": summary(ahead_ms), **ahead},
            "thm10": dict(verdicts), "check_ms": summary(check_ms),
            "wake_ms": summary(wake_ms),
            "latency_ms": bus.latency_summary(),
            "ve_hat_clamped": {**clamped, "range": [0.0, top]},
            "updates": log_rows,
        })
        return 0
    finally:
        bus.close()
