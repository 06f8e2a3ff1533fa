"""The time-to-capture Monte Carlo of Sec. 6.5.2 (Fig. 6.5): the Sec. 6.4 game played in
lockstep, no wall clock, on the code the services run -- common/pursuit/estimator.SpeedEstimator
(Kalman filter Eq. 6.11-6.19, Eq. 6.21, SpeedAverage), feedback.switched_u (Eq. 5.12 / 6.4),
partition.update_partition (criterion 3, Prop. 4), feedback.evader_heading (Eq. 6.20) and
feedback.pursuer_optimal_u (Eq. 5.3, case i), the plant's rk4_hold of Eq. 6.1.

One tick k (t = k dT) is what the services do on one plant period: the plant publishes the truth
x_k and the measurement z_k = x_k + N(0, zeta I) (zeta is the variance, Sec. 6.4), stops on
|x_k| <= l; the evader answers d_k from x_k; the pursuer steps its estimator on z_k with the u it
held, computes u_k from the partition it holds; both are held over dT.

The control update (services/pursuit/control_update, update_pause = 0) is one worker: it starts
on the newest estimate whenever it is idle, and its partition reaches the pursuer `latency` s
after the estimate it was computed from -- at the first later tick with t >= t_est + latency (a
millisecond update is used on the next tick; an update of L s takes ceil(L / dT) ticks), and the
worker then starts on that tick's estimate. Latency is a function of v_hat (a table, `model`),
a constant, or the live compute time (`measured`, not reproducible).

Information cases (Sec. 6.5.2): i = both minimax on V*; ip = switched law on the partition of
the true ve, true state; ii = true state, partition from v_hat; iii = estimated state and v_hat.
All cases of one game start from the same x0 and see the same noise draws (common random
numbers), so their differences are the information's, not the draws'.

Two paths play the same games: `Player.play`, one game on the services' functions tick by tick
(the reference), and `Batch.play`, many games in lockstep as arrays (numba kernels repeating
those functions' arithmetic, the services' filterpy estimator), bit for bit the same capture
times (tests/test_ttc.py) and what `run_games` uses.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import asdict, dataclass, field
from functools import lru_cache

import numpy as np

from ..common.errors import InvalidParameter
from ..common.graph import PURSUIT
from ..common.grid import Controls, Grid
from ..common.hj.nested import NestedValue
from ..common.hj.solvers import ValueFunction
from ..common.integrate import rk4_hold
from ..common.pursuit.estimator import SpeedEstimator
from ..common.pursuit.feedback import evader_heading, pursuer_optimal_u, switched_u
from ..common.pursuit.game import Game
from ..common.pursuit.partition import (VE_HAT_QUANTUM, Partition, PartitionUpdater,
                                        initial_partition, update_partition, ve_hat_for_update)

CASES = ("i", "ip", "ii", "iii")
VHAT_QUANTUM = VE_HAT_QUANTUM  # the declared quantum of the memo, the services' (0: exact v_hat)


_DEFAULT = PURSUIT.default  # the live run's parameter table (common/graph)


@dataclass(frozen=True)
class TTCParams:
    """Sec. 6.4's game and the batch's own settings (every one stored with the results)."""

    vp: float = _DEFAULT("vp")
    ve: float = _DEFAULT("ve")
    r: float = _DEFAULT("r")
    l: float = _DEFAULT("l")
    bound: float = _DEFAULT("bound")
    dT: float = _DEFAULT("dT")
    zeta: float = _DEFAULT("zeta")
    kf_gamma: float = _DEFAULT("kf_gamma")
    kf_lambda: float = _DEFAULT("kf_lambda")
    ve_tau_s: float = _DEFAULT("ve_tau_s")
    substeps: int = _DEFAULT("substeps")
    grid: int = _DEFAULT("grid")
    evader_grid: int = _DEFAULT("evader_grid")
    t_max: float = _DEFAULT("time_limit")
    seed: int = _DEFAULT("seed")
    vhat_quantum: float = VHAT_QUANTUM
    latency: str = "model"  # "model", "measured" or a number of seconds as text
    latency_table: tuple = field(default=())  # ((v_hat, seconds), ...) for "model"

    def game(self) -> Game:
        return Game(self.vp, self.ve, self.r, self.l)

    def as_dict(self) -> dict:
        d = asdict(self)
        d["latency_table"] = [list(p) for p in self.latency_table]
        return d


def draw_x0(p: TTCParams, k: int) -> np.ndarray:
    """x0 of game k: uniform over the box outside the capture disc (rejection), from its own
    stream (seed, k) -- the same whatever the worker count or the order games are run in."""
    rng = np.random.default_rng([p.seed, k, 0])
    while True:
        x = rng.uniform(-p.bound, p.bound, 2)
        if math.hypot(x[0], x[1]) > p.l:
            return x


_MEMOS: dict[tuple, dict[int, Partition]] = {}


class PartitionSource:
    """The control update's partitions for the estimates of a game. v_hat is mapped to the
    speed the update assumes as the control-update service maps it (`key`:
    partition.ve_hat_for_update, clamped into [0, 0.99 vp] and rounded to the quantum), then
    - memo (the batch's default, quantum > 0): the partition of each rounded value computed once
      per process by update_partition (cold: the same answer whichever game asked first, so the
      worker count cannot matter);
    - memo=False: the service's own path -- a PartitionUpdater per game (`new_game`; warm-started
      from the game's earlier estimates) on the rounded value of every update;
    - quantum = 0: a PartitionUpdater per game on the exact v_hat (no rounding at all)."""

    def __init__(self, game: Game, grid: Grid, controls: Controls, quantum: float,
                 memo: bool = True) -> None:
        self.game, self.grid, self.controls, self.quantum = game, grid, controls, quantum
        self.memoised = memo and quantum > 0
        # one memo per process and (game, grid, controls, quantum): the latency sweep's runs share it
        self.memo: dict[int, Partition] = \
            _MEMOS.setdefault((game, grid, controls, float(quantum)), {}) if self.memoised else {}
        self.computed = 0
        self.updater: PartitionUpdater | None = None

    def new_game(self) -> None:
        if not self.memoised:
            self.updater = PartitionUpdater(self.game, self.grid, self.controls)

    def key(self, ve_hat: float) -> float:
        """The speed the update assumes (partition.ve_hat_for_update, the service's one place)."""
        return ve_hat_for_update(ve_hat, self.game, quantum=self.quantum)[0]

    def get(self, ve_hat: float) -> tuple[Partition, float]:
        """The partition and the seconds its computation took (0 from the memo)."""
        v = self.key(ve_hat)
        if self.memoised:
            hit = self.memo.get(int(round(v / self.quantum)))
            if hit is not None:
                return hit, 0.0
        t0 = time.perf_counter()
        if not self.memoised and self.updater is not None:
            part = self.updater.update(v).partition
        else:
            part = update_partition(self.game, v, self.grid, self.controls).partition
        secs = time.perf_counter() - t0
        self.computed += 1
        if self.memoised:
            self.memo[int(round(v / self.quantum))] = part
        return part, secs


def replace_latency(p: TTCParams, latency: str, table: tuple) -> TTCParams:
    return dataclasses.replace(p, latency=latency, latency_table=tuple(table))


@lru_cache(maxsize=8)
def _table_arrays(table: tuple) -> tuple[np.ndarray, np.ndarray]:
    vs, ts = zip(*table)
    return np.array(vs, dtype=float), np.array(ts, dtype=float)


def latency_of(p: TTCParams, ve_hat: float, measured_s: float) -> float:
    """Seconds of game time from an estimate to its partition at the pursuer."""
    if p.latency == "measured":
        return measured_s
    if p.latency == "model":
        if not p.latency_table:
            return 0.0
        vs, ts = _table_arrays(p.latency_table)
        return float(np.interp(ve_hat, vs, ts))
    return float(p.latency)


class Player:
    """Plays games of every case in one process; holds V*, P0, the true-ve partition and the
    partition memo (built once per worker)."""

    def __init__(self, p: TTCParams, vf: ValueFunction | NestedValue) -> None:
        self.p, self.vf = p, vf
        self.game = p.game()
        self.grid = Grid(p.grid, p.bound)
        self.controls = Controls()
        self.dyn = self.game.dynamics()
        self.p0 = initial_partition(self.game, self.grid)
        self.source = PartitionSource(self.game, self.grid, self.controls, p.vhat_quantum)
        self.p_true = update_partition(self.game, self.source.key(self.game.ve), self.grid,
                                       self.controls).partition
        self.steps = int(round(p.t_max / p.dT))
        self.timing = {"estimator": 0.0, "law": 0.0, "update": 0.0, "evader": 0.0, "plant": 0.0}
        self.ticks = 0

    def play(self, k: int, case: str, x0: np.ndarray | None = None,
             timed: bool = False, trace: list | None = None) -> float:
        """Time to capture of game k in `case` (inf if not captured by t_max); `trace` gets
        (x1, x2, u, d) of every tick played."""
        if case not in CASES:
            raise InvalidParameter(f"unknown case {case!r}; cases are {', '.join(CASES)}")
        p, game, controls = self.p, self.game, self.controls
        x = draw_x0(p, k) if x0 is None else np.asarray(x0, dtype=float)
        noise = np.random.default_rng([p.seed, k, 1])
        std = math.sqrt(p.zeta)
        est = SpeedEstimator(game, p.dT, p.kf_gamma, p.kf_lambda, p.ve_tau_s) \
            if case in ("ii", "iii") else None
        part = self.p_true if case == "ip" else self.p0
        if est is not None:
            self.source.new_game()
        pending: tuple[int, Partition] | None = None  # (tick it arrives, partition)
        u = 0.0
        clock = time.perf_counter if timed else None
        tm = self.timing
        for n in range(self.steps + 1):
            z = x + noise.normal(0.0, std, 2)  # drawn every tick in every case (same stream)
            if math.hypot(x[0], x[1]) <= game.l:
                return n * p.dT
            if n == self.steps:
                break
            t0 = clock() if clock else 0.0
            d = evader_heading(x, self.vf, game, controls)
            t1 = clock() if clock else 0.0
            if est is not None:
                if pending is not None and pending[0] <= n:
                    part, pending = pending[1], None
                e = est.step(float(z[0]), float(z[1]), u)
                t2 = clock() if clock else 0.0
                if pending is None:  # the update worker is idle: it takes this estimate
                    new, secs = self.source.get(e.ve_hat)
                    lat = latency_of(p, e.ve_hat, secs)
                    pending = (n + max(1, math.ceil(lat / p.dT - 1e-9)), new)
                t3 = clock() if clock else 0.0
                u = switched_u(x if case == "ii" else e.x_hat, part, game, controls)
            else:
                t2 = t3 = t1
                if case == "i":
                    u = pursuer_optimal_u(x, self.vf, game, controls)
                else:
                    u = switched_u(x, part, game, controls)
            t4 = clock() if clock else 0.0
            if trace is not None:
                trace.append((float(x[0]), float(x[1]), float(u), float(d)))
            x = rk4_hold(self.dyn, x, u, d, p.dT, p.substeps)
            if clock:
                t5 = clock()
                tm["evader"] += t1 - t0
                tm["estimator"] += t2 - t1
                tm["update"] += t3 - t2
                tm["law"] += t4 - t3
                tm["plant"] += t5 - t4
                self.ticks += 1
        return math.inf


# ------------------------------------------------------------------ games in lockstep as arrays

class Batch:
    """Many games of every case in lockstep as arrays (issue 11's fast path): one tick of all
    lanes (game, case) is four numba calls (sim/pursuit_ttc_kernels: the capture check, the
    evader's Eq. 6.20 and case i's Eq. 5.3 from one candidate table, the switched law, the
    plant's RK4) plus, for the
    lanes of cases ii/iii, the services' own SpeedEstimator (filterpy) and the partition memo in
    Python. The kernels repeat the services' arithmetic operation for operation, so each lane is
    the game Player.play computes (bit for bit; tests/test_ttc.py checks it on a sample).
    Needs the partition memo (PartitionSource.memoised); without it (a PartitionUpdater per
    game) `play` falls back to Player.play game by game."""

    def __init__(self, player: "Player") -> None:
        from . import pursuit_ttc_kernels as KB
        from ..common.hj import kernels as K
        from ..common.hj.settings import Kind
        from ..common.hj.solvers import disc_table

        self.KB = KB
        self.player = pl = player
        p, game = pl.p, pl.game
        vs = pl.vf if isinstance(pl.vf, NestedValue) else NestedValue((pl.vf,), 0.0, 0, 0.0)
        levels = vs.levels
        if any(v.lam != levels[0].lam for v in levels):
            raise InvalidParameter("the levels of V* differ in their Kruzkov scale")
        dyn = game.dynamics(pl.controls)
        ev, scale = dyn.d_part(None, None)
        far = 1.0 / (game.vp - game.ve) if game.vp > game.ve else 0.0
        # feedback._foot_z's arguments, once: every level's z end to end, its grid, where it
        # answers (NestedValue.pick_halves)
        offs = np.cumsum([0] + [v.z.size for v in levels]).astype(np.int64)
        self.foot = (np.ascontiguousarray(np.concatenate([v.z for v in levels])), offs,
                     np.array([v.grid.n1 for v in levels], dtype=np.int64),
                     np.array([v.grid.n2 for v in levels], dtype=np.int64),
                     np.array([v.grid.lo1 for v in levels], dtype=np.float64),
                     np.array([v.grid.lo2 for v in levels], dtype=np.float64),
                     np.array([v.grid.dx for v in levels], dtype=np.float64),
                     np.array(vs.pick_halves, dtype=np.float64), float(levels[0].grid.bound),
                     dyn.u_set, float(game.vp), float(game.r),
                     np.ascontiguousarray(ev[0], dtype=np.float64), float(scale),
                     disc_table(((0.0, 0.0, game.l, Kind.TARGET),)), float(levels[0].lam),
                     K.EDGE_FARFIELD, far)
        # Chauffeur.held's f_E for the headings of D, computed as it computes them (numpy's sin)
        self.d_vals = [float(d) for d in pl.controls.d]
        self.e_tab = np.array([[game.ve * np.sin(d), game.ve * np.cos(d)] for d in self.d_vals])
        self.u_vals = np.ascontiguousarray(pl.controls.u, dtype=np.float64)
        self.labels = np.zeros((16, pl.grid.n, pl.grid.n), dtype=np.int8)
        self.codes = np.zeros((16, 1 + len(pl.p0.laws)), dtype=np.int64)
        self.slot_of: dict[int, int] = {}
        self.parts: list[Partition] = []  # keeps the slotted partitions alive (ids stay unique)
        self.p0_slot, self.true_slot = self.slot(pl.p0), self.slot(pl.p_true)

    def warm(self) -> None:
        """Load (or compile) the kernels once: a run does it before forking its workers, which
        then share the loaded code, P0 and the true-ve partition."""
        self.play([0], ("i", "ii"), t_max_ticks=1)

    def slot(self, part: Partition) -> int:
        """The index of a partition in the label stack (added on first sight)."""
        s = self.slot_of.get(id(part))
        if s is not None:
            return s
        s = len(self.parts)
        if s == self.labels.shape[0]:
            self.labels = np.concatenate([self.labels, np.zeros_like(self.labels)])
            self.codes = np.concatenate([self.codes, np.zeros_like(self.codes)])
        self.labels[s] = part.labels
        codes = part.law_codes()
        if codes.shape[0] > self.codes.shape[1]:
            raise InvalidParameter("a partition with more laws than P0")
        self.codes[s, :codes.shape[0]] = codes
        self.parts.append(part)
        self.slot_of[id(part)] = s
        return s

    def play(self, ks, cases: tuple[str, ...], timed: bool = False,
             x0s: np.ndarray | None = None,
             t_max_ticks: int | None = None,
             traces: dict | None = None) -> dict[int, dict[str, float]]:
        """{k: {case: time to capture}} of games ks, all lanes in lockstep (x0s: the starts of
        the games instead of their drawn x0, as Player.play's x0; the noise stays game k's).
        traces: {(k, case): list} gets Player.play's trace of those lanes."""
        pl = self.player
        p, game = pl.p, pl.game
        for c in cases:
            if c not in CASES:
                raise InvalidParameter(f"unknown case {c!r}; cases are {', '.join(CASES)}")
        ks = [int(k) for k in ks]
        starts = {k: (draw_x0(p, k) if x0s is None else np.asarray(x0s[i], dtype=float))
                  for i, k in enumerate(ks)}
        if len(starts) != len(ks):
            raise InvalidParameter("a game twice in one batch")
        if not pl.source.memoised:  # a PartitionUpdater per game: game by game
            return {k: {c: pl.play(k, c, x0=starts[k], timed=timed) for c in cases} for k in ks}
        KB = self.KB
        lanes = [(k, c) for k in ks for c in cases]
        L = len(lanes)
        x = np.array([starts[k] for k, _ in lanes]).reshape(L, 2)
        code = np.array([CASES.index(c) for _, c in lanes], dtype=np.int64)
        slot = np.array([self.true_slot if c == "ip" else self.p0_slot for _, c in lanes],
                        dtype=np.int64)
        alive = np.ones(L, dtype=np.bool_)
        ttc = np.full(L, math.inf)
        u = np.zeros(L)
        d_idx = np.zeros(L, dtype=np.int64)
        d_flee = np.zeros(L)
        xs = x.copy()  # the state the switched law sees (x, or x_hat in case iii)
        std = math.sqrt(p.zeta)
        noise = {}
        est_lanes = []  # [lane, estimator, pending tick, pending slot]
        for lane, (k, c) in enumerate(lanes):
            if c in ("ii", "iii"):
                if k not in noise:  # the Python path's per-tick draws, in one call (same stream)
                    noise[k] = np.random.default_rng([p.seed, k, 1]).normal(
                        0.0, std, (pl.steps + 1, 2))
                est_lanes.append([lane, SpeedEstimator(game, p.dT, p.kf_gamma, p.kf_lambda,
                                                       p.ve_tau_s), -1, -1, noise[k],
                                  c == "iii"])
        grid = pl.grid
        gsw = (grid.n, float(grid.bound), float(grid.dx), self.u_vals, float(game.vp),
               float(game.r), float(pl.p0.lookahead))
        clock = time.perf_counter if timed else None
        tm = pl.timing
        source = pl.source
        steps = pl.steps if t_max_ticks is None else min(pl.steps, t_max_ticks)
        for n in range(steps + 1):
            t0 = clock() if clock else 0.0
            left = KB.captured(x, alive, ttc, n, n * p.dT, float(game.l))
            if left == 0 or n == steps:
                break
            if est_lanes:
                est_lanes = [e for e in est_lanes if alive[e[0]]]
            t1 = clock() if clock else 0.0
            KB.heads(x, alive, code, d_idx, d_flee, u, *self.foot)
            t2 = clock() if clock else 0.0
            t_est = 0.0
            for e in est_lanes:
                lane = e[0]
                if e[2] >= 0 and e[2] <= n:
                    slot[lane], e[2] = e[3], -1
                nz = e[4][n]
                ta = clock() if clock else 0.0
                est = e[1].step(float(x[lane, 0] + nz[0]), float(x[lane, 1] + nz[1]),
                                float(u[lane]))
                if clock:
                    t_est += clock() - ta
                if e[2] < 0:  # the update worker is idle: it takes this estimate
                    new, secs = source.get(est.ve_hat)
                    lat = latency_of(p, est.ve_hat, secs)
                    e[2] = n + max(1, math.ceil(lat / p.dT - 1e-9))
                    e[3] = self.slot(new)
                if e[5]:
                    xs[lane] = est.x_hat
            t3 = clock() if clock else 0.0
            np.copyto(xs, x, where=(code != 3)[:, None])
            KB.switched(xs, alive, code, slot, self.labels, self.codes, u, *gsw)
            t4 = clock() if clock else 0.0
            flee = alive & (d_idx < 0)
            e12 = self.e_tab[np.maximum(d_idx, 0)]
            for lane in np.flatnonzero(flee):  # V* infinite around x: Chauffeur.held's sin/cos
                d = float(d_flee[lane])
                e12[lane] = (game.ve * np.sin(d), game.ve * np.cos(d))
            if traces:
                for lane, (k, c) in enumerate(lanes):
                    if alive[lane] and (k, c) in traces:
                        d = d_flee[lane] if d_idx[lane] < 0 else self.d_vals[d_idx[lane]]
                        traces[(k, c)].append((float(x[lane, 0]), float(x[lane, 1]),
                                               float(u[lane]), float(d)))
            KB.rk4_lanes(x, alive, u, np.ascontiguousarray(e12[:, 0]),
                         np.ascontiguousarray(e12[:, 1]), float(game.vp), float(game.r),
                         float(p.dT), int(p.substeps))
            if clock:
                t5 = clock()
                tm["evader"] += t2 - t1
                tm["estimator"] += t_est
                tm["update"] += t3 - t2 - t_est
                tm["law"] += t4 - t3
                tm["plant"] += (t5 - t4) + (t1 - t0)
                pl.ticks += int(alive.sum())
        out: dict[int, dict[str, float]] = {k: {} for k in ks}
        for lane, (k, c) in enumerate(lanes):
            out[k][c] = float(ttc[lane])
        return out


# ------------------------------------------------------------------ worker-count independence

_PLAYER: Player | None = None
_BATCH: Batch | None = None


def _init_worker(p: TTCParams, vf: ValueFunction | NestedValue, on_start=None) -> None:
    """Each worker's Player and Batch: built in the parent before the fork (shared), or here."""
    global _PLAYER, _BATCH
    if on_start is not None:
        on_start()
    if _BATCH is None or _BATCH.player.p != p or _BATCH.player.vf is not vf:
        _PLAYER = Player(p, vf)
        _BATCH = Batch(_PLAYER)


def _play_chunk(job: tuple[tuple[int, ...], tuple[str, ...]]) -> list[tuple[int, dict]]:
    ks, cases = job
    assert _BATCH is not None
    res = _BATCH.play(ks, cases)
    return [(k, res[k]) for k in ks]


def _single_threaded() -> bool:
    """Only this thread in the process (native threads too: /proc/self/task on Linux)."""
    import os
    import threading

    try:
        return len(os.listdir("/proc/self/task")) == 1
    except OSError:
        return threading.active_count() == 1


def chunk_size(games: int, workers: int) -> int:
    """Games per lockstep batch: large enough that a tick's kernel calls serve many lanes, small
    enough for progress, Ctrl-C and an even load over the workers (<= 50; about 4 per worker)."""
    return max(1, min(50, math.ceil(games / (4 * max(1, workers)))))


def run_games(p: TTCParams, vf: ValueFunction | NestedValue, games: int, cases: tuple[str, ...],
              workers: int = 1, on_start=None, chunk: int | None = None,
              context: str | None = None):
    """Play games 0..games-1 in every case; yields (k, {case: ttc}) as they finish (any order;
    each game's result depends only on (seed, k), not on the worker, the chunk or the order). A
    generator: the caller may stop early (Ctrl-C) and keep what it has. Games run in lockstep
    chunks (Batch). `on_start` runs first in each worker process (the CLI makes workers ignore
    SIGINT: the parent handles Ctrl-C). context: the multiprocessing start method (default:
    fork from a single-threaded process, else spawn)."""
    size = chunk_size(games, workers) if chunk is None else max(1, int(chunk))
    jobs = [(tuple(range(a, min(games, a + size))), cases) for a in range(0, games, size)]
    if workers <= 1:
        _init_worker(p, vf)
        for job in jobs:
            yield from _play_chunk(job)
        return
    import multiprocessing as mp

    # a fork copies the locks other threads hold (a library's native threads, tqdm's monitor):
    # fork only from a single-threaded process, else spawn
    method = context or ("fork" if _single_threaded() else "spawn")
    if method == "fork":
        _init_worker(p, vf)  # in the parent: the workers fork with P0, p_true and the kernels
        assert _BATCH is not None
        _BATCH.warm()
    ctx = mp.get_context(method)
    pool = ctx.Pool(workers, initializer=_init_worker, initargs=(p, vf, on_start))
    try:
        for res in pool.imap_unordered(_play_chunk, jobs, chunksize=1):
            yield from res
        pool.close()
    finally:
        pool.terminate()
        pool.join()


def measure_latency_table(p: TTCParams, quanta: int = 10, repeats: int = 3) -> tuple:
    """The `model` latency: median compute time of update_partition at v_hat = 0.1 .. 0.99 vp
    on this machine (a table interpolated in v_hat; measured once, stored with the results)."""
    game, grid, controls = p.game(), Grid(p.grid, p.bound), Controls()
    update_partition(game, 1.0, grid, controls)  # warm-up (JIT load)
    out = []
    for v in np.linspace(0.1, 0.99 * game.vp, quanta):
        ts = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            update_partition(game, float(v), grid, controls)
            ts.append(time.perf_counter() - t0)
        out.append((round(float(v), 4), round(float(np.median(ts)), 6)))
    return tuple(out)


def l1_pct(a: np.ndarray, b: np.ndarray) -> float | None:
    """100 sum |t_a - t_b| / sum t_b over the games captured in both (None if there are none)."""
    both = np.isfinite(a) & np.isfinite(b)
    if not both.any() or float(b[both].sum()) <= 0:
        return None
    return float(100.0 * np.abs(a[both] - b[both]).sum() / b[both].sum())
