"""Partitions of the state space and their update (Ch. 5.4, Sec. 6.3.4).

A partition is an int8 label array over the grid (0 = sigma_0 = the target, 1..q) plus one library
law per label (Eq. 5.12-5.14 / 6.4-6.6).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..errors import InvalidParameter
from ..grid import Controls, Grid
from ..hj.solvers import ValueFunction, hjb_horizon, law_tables, solve_hjb, target_mask
from .game import Game, in_turn_discs
from .laws import LIBRARY, LOOKAHEAD_S, law_grid, law_index, reaches_under_law

SIGMA0, SIGMA1, SIGMA2 = 0, 1, 2


@dataclass(frozen=True)
class Partition:
    grid: Grid
    labels: np.ndarray  # (n, n) int8
    laws: tuple[str, ...]  # laws[k - 1] is the law of sigma_k
    lookahead: float = LOOKAHEAD_S

    def __post_init__(self) -> None:
        if self.labels.shape != (self.grid.n, self.grid.n):
            raise InvalidParameter(f"labels must have shape {(self.grid.n, self.grid.n)}")
        for name in self.laws:
            if name not in LIBRARY:
                raise InvalidParameter(f"unknown law {name!r}; the library has {LIBRARY}")
        if int(self.labels.max()) > len(self.laws) or int(self.labels.min()) < 0:
            raise InvalidParameter("labels must lie in 0..q with q the number of laws")

    @property
    def q(self) -> int:
        return len(self.laws)

    def label_at(self, x: np.ndarray) -> int:
        """The partition of a continuous state: that of its nearest node (outside the box the
        nearest edge node)."""
        i, j = self.grid.node_of(x)
        return int(self.labels[i, j])

    def law_codes(self) -> np.ndarray:
        return np.array([-1] + [law_index(n) for n in self.laws], dtype=np.int64)

    def u_grid(self, game: Game, controls: Controls) -> np.ndarray:
        """The switched law M(x) = m^T I (Eq. 5.12) at every node."""
        return law_grid(self.labels, self.law_codes(), self.grid.axis, controls.u, game.vp,
                        game.r, self.lookahead)


def initial_partition(game: Game, grid: Grid, lookahead: float = LOOKAHEAD_S) -> Partition:
    """P0 of the runtime and of the update: Alg. 4 on the library (construct_partition, f_E = 0),
    computed once per (vp, r, l, grid, lookahead) -- the evader's speed does not enter it; its
    labels are read-only. For the Homicidal Chauffeur it is Eq. 5.20 (eq520_partition, tested)."""
    return _alg4_cached(float(game.vp), float(game.r), float(game.l), grid, float(lookahead))


@lru_cache(maxsize=32)
def _alg4_cached(vp: float, r: float, l: float, grid: Grid, lookahead: float) -> Partition:
    p = construct_partition(Game(vp, 0.0, r, l), grid, lookahead=lookahead)
    p.labels.flags.writeable = False
    return p


def eq520_partition(game: Game, grid: Grid, lookahead: float = LOOKAHEAD_S) -> Partition:
    """P0 of Eq. 5.20: sigma_0 = T, sigma_2 = the two discs |x -+ (r, 0)| < r - l, sigma_1 the rest.

    With f_E = 0 the sigma_1 law circles a state inside the turn circle about the turn centre; it
    comes within |r - rho| of the pursuer, rho its distance to the centre, so it is captured
    exactly when rho >= r - l: the discs are what the min-distance law cannot capture.
    """
    labels = np.full((grid.n, grid.n), SIGMA1, dtype=np.int8)
    rad = game.r - game.l
    if rad > 0:
        labels[in_turn_discs(*grid.mesh(), game.r, rad)] = SIGMA2
    labels[target_mask(game, grid)] = SIGMA0
    return Partition(grid, labels, ("min_distance", "max_distance"), lookahead)


@dataclass(frozen=True)
class Update:
    """The result of one control update: the new partition and what computing it cost."""

    partition: Partition
    ve_hat: float
    value: ValueFunction | None
    nodes_touched: int
    seconds: float


def update_partition(game: Game, ve_hat: float, grid: Grid, controls: Controls = Controls(),
                     p0: Partition | None = None, method: str = "fmsl",
                     start: ValueFunction | None = None) -> Update:
    """Criterion 3 of Sec. 6.3.4 via Prop. 4.

    With D = sigma_2 of P0, sigma_0 absorbing and the sigma_1 law played everywhere else, solve
    Eq. 5.32 for the evader of speed ve_hat; every sigma_1 node with V < inf -- from where the
    evader can force entry into sigma_2 before capture -- joins sigma_2. The reach set of D is
    closed under reaching it, so the update is computed from P0 each time (monotone in ve_hat).
    Criteria 1 and 2 hold when vp > ve_hat (Dulac, Example 4; `sigma2_exits_by_dulac`).

    start: the value of an update for a smaller ve_hat (same game, grid, P0) -- a lower bound of
    this one's z -- to start the FMSL from (PartitionUpdater); the result is the cold one's
    within the solver tolerance.
    """
    _check_ve_hat(game, ve_hat)
    p0 = initial_partition(game, grid) if p0 is None else p0
    return _update(game, ve_hat, grid, controls, p0, _sigma1_u(game, grid, controls, p0), method,
                   start)


def _check_ve_hat(game: Game, ve_hat: float) -> None:
    if not (math.isfinite(ve_hat) and ve_hat >= 0):
        raise InvalidParameter(f"ve_hat must be a finite speed >= 0, got {ve_hat!r}")
    if not ve_hat < game.vp:
        raise InvalidParameter(
            f"the update needs ve_hat < vp (Dulac, Example 4); got ve_hat={ve_hat}, vp={game.vp}")


def _sigma1_u(game: Game, grid: Grid, controls: Controls, p0: Partition) -> np.ndarray:
    """u of the sigma_1 law at every node (the pursuer's half of Eq. 5.32; ve_hat-free)."""
    sigma1_law = Partition(grid, np.where(p0.labels == SIGMA0, SIGMA0, SIGMA1).astype(np.int8),
                           p0.laws[:1], p0.lookahead)
    return sigma1_law.u_grid(game, controls)


def _update(game: Game, ve_hat: float, grid: Grid, controls: Controls, p0: Partition,
            u_node: np.ndarray, method: str, start: ValueFunction | None,
            u_tables: tuple[np.ndarray, np.ndarray] | None = None) -> Update:
    d_set = p0.labels == SIGMA2
    if not d_set.any() or ve_hat == 0.0:
        # Nothing to update: no sigma_2 node to reach, or an evader without speed -- P0 is by
        # construction (Sec. 5.4.1) the law for f_E = 0, and with no control authority there is
        # nothing the evader can force.
        return Update(p0, ve_hat, None, 0, 0.0)
    g_hat = game.with_ve(ve_hat)
    vf = solve_hjb(g_hat, grid, d_set, u_node, avoid=p0.labels == SIGMA0, evader_reaches=True,
                   controls=controls, method=method, start=start, u_tables=u_tables)
    labels = p0.labels.copy()
    labels[(labels == SIGMA1) & vf.finite] = SIGMA2
    return Update(Partition(grid, labels, p0.laws, p0.lookahead), ve_hat, vf, vf.nodes_touched,
                  vf.seconds)


# The speed the update assumes for an estimate (one place; sim/pursuit_ttc's memo and the
# control-update service both use ve_hat_for_update): clamped into the declared range
# [0, ve_hat_max], ve_hat_max < vp (the update needs ve_hat < vp: the far-field closing speed
# vp - ve_hat and Example 4's Dulac bound), by default 0.99 vp, then rounded to the quantum.
VE_HAT_MAX_RATIO = 0.99
# 0.01: sigma_2 moves by a few nodes per 0.01 of ve_hat at grid 51-201 (a cell is 0.1-0.4 m);
# an estimate that stays within half a quantum of the last one is answered by the kept update
VE_HAT_QUANTUM = 0.01
BELOW, INSIDE, ABOVE = -1, 0, 1


def ve_hat_top(game: Game, ve_hat_max: float | None = None) -> float:
    """The largest evader speed the update assumes: ve_hat_max (declared, < vp) or 0.99 vp."""
    top = VE_HAT_MAX_RATIO * game.vp if ve_hat_max is None else float(ve_hat_max)
    if not (math.isfinite(top) and 0.0 < top < game.vp):
        raise InvalidParameter(
            f"ve_hat_max must lie in (0, vp) = (0, {game.vp:g}), got {ve_hat_max!r}")
    return top


def ve_hat_for_update(ve_hat: float, game: Game, ve_hat_max: float | None = None,
                      quantum: float = VE_HAT_QUANTUM) -> tuple[float, int]:
    """(v, clamp): the speed the update assumes for the estimate ve_hat and where ve_hat lay.

    v = ve_hat clamped into [0, top] (ve_hat_top) and rounded to `quantum` (0: not rounded);
    clamp is BELOW (< 0), ABOVE (> top) or INSIDE. The estimate of Eq. 6.21 is a norm of a
    noisy velocity and overshoots (measured up to 3.1 for ve = 1, vp = 2, README), while the
    update is defined only for ve_hat < vp: the caller counts what was clamped. A non-finite
    estimate raises InvalidParameter."""
    if not math.isfinite(ve_hat):
        raise InvalidParameter(f"ve_hat must be a finite speed, got {ve_hat!r}")
    if quantum < 0 or not math.isfinite(quantum):
        raise InvalidParameter(f"the ve_hat quantum must be >= 0, got {quantum!r}")
    top = ve_hat_top(game, ve_hat_max)
    clamp = BELOW if ve_hat < 0.0 else ABOVE if ve_hat > top else INSIDE
    v = min(max(ve_hat, 0.0), top)
    if quantum > 0:
        v = min(round(v / quantum) * quantum, top)
    return v, clamp


def ahead_window(ve_hat: float, window: float, top: float,
                 quantum: float = VE_HAT_QUANTUM) -> list[float]:
    """The speeds to compute ahead of the estimates near ve_hat (a quantum of
    ve_hat_for_update): the quanta within `window` of it in [0, top], those above it first, each
    group ascending -- so each but the first of the lower group warm-starts from the one just
    below it (PartitionUpdater: the warm start is the largest kept speed below; that first one
    from wherever the ladder has one) and a rise, where the update's cost grows, is covered
    first."""
    if not (math.isfinite(window) and window >= 0):
        raise InvalidParameter(f"the window must be a speed >= 0, got {window!r}")
    if quantum <= 0:
        raise InvalidParameter(f"the window needs a quantum > 0, got {quantum!r}")
    k = int(round(ve_hat / quantum))
    w = int(math.floor(window / quantum + 1e-9))
    # j * quantum: the float ve_hat_for_update gives for that quantum (kept speeds compare by ==);
    # a quantum above top (top = 0.99 vp is 2.9699999999999998 for vp = 3, 297 * 0.01 is 2.97)
    # is one it never gives
    return ([j * quantum for j in range(k + 1, k + w + 1) if j * quantum <= top]
            + [j * quantum for j in range(max(k - w, 0), k)])


class PartitionUpdater:
    """The control solved recursively (contribution 2, Sec. 6.3.4): successive updates for the
    estimates ve_hat_1, ve_hat_2, ... of one game reuse what earlier ones computed.

    - P0, the sigma_1 law's u at every node and its velocity tables (solvers.law_tables) do
      not depend on ve_hat: computed once.
    - The reach set of D grows with the evader's speed (a faster evader reaches D from wherever
      a slower one does, and sooner), so z(ve) <= z(ve') for ve <= ve': the value of the largest
      kept ve_hat at or below the new one is a lower bound, and the FMSL starts from it
      (kernels.fmsl_from: band sweeps, no march). The discrete operator's monotonicity in ve is
      checked, not assumed: a few values falling during the sweeps are let through
      (`warm_with_falls`: 1-4 nodes measured, solvers.WARM_MAX_FALLS), more send the update
      cold (`fell_back`).
    - Falling estimates start from below too: the kept updates are a ladder over ve_hat, not a
      queue -- when one must go, it is the one closest in ve_hat to another kept one (the
      newest and the lowest stay), so a fall finds a kept value close below it. Starting from
      the kept value *above* would be an upper bound, which the least-fixed-point sweeps cannot
      start from (they stop at a larger fixed point, and an unreachable node's value decays only
      by exp(-lam h) per sweep). Only a fall below every kept ve_hat goes cold (`cold_below`).
    - An estimate equal to a kept one returns that update (`reused`; with the service's
      quantum, ve_hat_for_update, every estimate within half a quantum of a kept one).
    - Updates may be computed ahead of their estimate (`ahead=True`: the service's idle time,
      ahead_window): counted as `ahead`, not as how an estimate's update started; an estimate
      answered by one of them counts `reused` and `ahead_hits`. The labels do not depend on
      where a warm start began (every quantum 0-1.98 at grid 51, chains of stride 1-10 against
      the cold update: no label differs, measured), so computing ahead changes no partition.
    `keep` updates are kept (about 18 n^2 bytes each: 1.5 MB at grid 201 for 32).
    """

    def __init__(self, game: Game, grid: Grid, controls: Controls = Controls(),
                 p0: Partition | None = None, keep: int = 32, warm: bool = True) -> None:
        if keep < 2:
            raise InvalidParameter(f"keep must be >= 2, got {keep}")
        self.game, self.grid, self.controls = game, grid, controls
        self.p0 = initial_partition(game, grid) if p0 is None else p0
        self.u_node = _sigma1_u(game, grid, controls, self.p0)
        self.u_node.flags.writeable = False
        self.u_tables = law_tables(game, grid, self.u_node, controls)
        self.keep, self.warm = keep, warm
        self._kept: list[Update] = []  # in the order computed
        self.counts = {"warm": 0, "cold": 0, "reused": 0, "fell_back": 0, "cold_below": 0,
                       "warm_with_falls": 0, "ahead": 0, "ahead_hits": 0}
        self.last_start = ""  # how the last update started: warm | cold | reused | fell_back
        self._unasked: set[float] = set()  # computed ahead, not yet asked for

    def kept(self, ve_hat: float) -> bool:
        return any(up.ve_hat == ve_hat for up in self._kept)

    def update(self, ve_hat: float, ahead: bool = False) -> Update:
        """The update for ve_hat, equal to update_partition(game, ve_hat, grid) within the
        solver tolerance. ahead: computed before any estimate asked for it (counted apart)."""
        _check_ve_hat(self.game, ve_hat)
        for up in self._kept:
            if up.ve_hat == ve_hat:
                if not ahead:
                    self.counts["reused"] += 1
                    self.last_start = "reused"
                    if ve_hat in self._unasked:
                        self._unasked.discard(ve_hat)
                        self.counts["ahead_hits"] += 1
                return up
        start = None
        if self.warm:
            below = [up for up in self._kept if up.ve_hat < ve_hat and up.value is not None]
            if below:
                start = max(below, key=lambda up: up.ve_hat).value
        up = _update(self.game, ve_hat, self.grid, self.controls, self.p0, self.u_node, "fmsl",
                     start, self.u_tables)
        if ahead:
            self.counts["ahead"] += 1
            self._unasked.add(ve_hat)
        else:
            self._count_start(up, start is not None)
        self._kept.append(up)
        if len(self._kept) > self.keep:
            self._unasked.discard(self._kept.pop(self._evict()).ve_hat)
        return up

    def _count_start(self, up: Update, had_start: bool) -> None:
        """How an asked-for update started: warm | cold | fell_back (a warm start refused)."""
        if up.value is None:
            self.last_start = "cold"
            return
        if up.value.warm:
            self.last_start = "warm"
        elif had_start:
            self.last_start = "fell_back"
            self.counts["fell_back"] += 1
        else:
            self.last_start = "cold"
            if self.warm and any(k.value is not None for k in self._kept):
                self.counts["cold_below"] += 1
        self.counts["warm" if up.value.warm else "cold"] += 1
        self.counts["warm_with_falls"] += int(up.value.falls > 0)

    def _evict(self) -> int:
        """Index of the kept update to drop: of all but the newest and the lowest, the one with
        the smallest ve_hat gap to a neighbour (ties: the oldest) -- the ladder stays spread."""
        newest = len(self._kept) - 1
        lowest = min(range(len(self._kept)), key=lambda i: self._kept[i].ve_hat)
        ves = sorted(up.ve_hat for up in self._kept)
        best, best_gap = None, math.inf
        for i, up in enumerate(self._kept):
            if i in (newest, lowest):
                continue
            k = ves.index(up.ve_hat)
            gap = min(ves[k] - ves[k - 1] if k > 0 else math.inf,
                      ves[k + 1] - ves[k] if k + 1 < len(ves) else math.inf)
            if gap < best_gap:
                best, best_gap = i, gap
        return 0 if best is None else best


def sigma2_exits_by_dulac(game: Game) -> bool:
    """Example 4: with z(x) = x2, div(z xdot) <= -vp + ve < 0 under the sigma_2 law (Eq. 5.34-5.39),
    so no closed orbit lies in sigma_2 and trajectories leave it whenever vp > ve."""
    return game.vp > game.ve


def invariant_nodes(partition: Partition, k: int, game: Game,
                    controls: Controls = Controls(), method: str = "fmsl") -> np.ndarray:
    """Nodes of sigma_k from where the evader keeps the state in sigma_k forever (Eq. 5.33).

    The evader maximises the time to leave sigma_k against sigma_k's law; V = inf marks the
    invariant part (Sec. 5.4.3). Leaving into any other partition counts as leaving.
    """
    if not (1 <= k <= partition.q):
        raise InvalidParameter(f"k must be a partition label in 1..{partition.q}, got {k}")
    inside = partition.labels == k
    if not inside.any():
        return inside
    target = ~inside
    u_node = partition.u_grid(game, controls)
    vf = solve_hjb(game, partition.grid, target, u_node, evader_reaches=False,
                   controls=controls, method=method)
    return inside & ~vf.finite


def construct_partition(game: Game, grid: Grid, library: tuple[str, ...] = LIBRARY,
                        controls: Controls = Controls(), lookahead: float = LOOKAHEAD_S,
                        max_laws: int = 8, hold: float = 0.05) -> Partition:
    """Alg. 4: build P0 from a library, with f_E = 0.

    sigma_q collects the remaining states whose trajectory under some library law reaches
    sigma_0 .. sigma_{q-1}; the first law (if it has one) that adds states is taken. States no
    law can move on are left in a last, invariant partition (step 8).

    Step 4 integrates the trajectories, as the algorithm says (`_reached_under`), rather than
    solving an HJB for the reach set: with f_E = 0 the flow is deterministic, and the HJB's
    interpolation smears the reach set outward by a band of nodes per solve, so every round found
    "new" states for the same law (nine identical min-distance partitions at grid 51 instead of
    Example 2's two laws).
    """
    for name in library:
        if name not in LIBRARY:
            raise InvalidParameter(f"unknown law {name!r}; the library has {LIBRARY}")
    labels = np.full((grid.n, grid.n), -1, dtype=np.int8)
    labels[target_mask(game, grid)] = SIGMA0
    laws: list[str] = []
    while (labels < 0).any() and len(laws) < max_laws:
        reached_by = None
        for name in library:
            new = _reached_under(game, grid, labels >= 0, name, controls, lookahead, hold)
            if new.any():
                reached_by = (name, new)
                break
        if reached_by is None:
            break
        laws.append(reached_by[0])
        labels[reached_by[1]] = len(laws)
    if (labels < 0).any():
        # step 8: what no law moves on is the last (invariant) partition; it keeps the last law
        laws.append(laws[-1] if laws else library[0])
        labels[labels < 0] = len(laws)
    return Partition(grid, labels, tuple(laws), lookahead)


def _reached_under(game: Game, grid: Grid, done: np.ndarray, law: str, controls: Controls,
                   lookahead: float, hold: float) -> np.ndarray:
    """Nodes outside `done` whose trajectory under library law `law` (f_E = 0, u held for `hold`
    and re-evaluated, as the plant does) enters the set within hjb_horizon: |x| <= l (the
    target itself, exactly) or a cell whose four corners all lie in `done` (laws.reaches_under_law,
    jitted: the runtime computes P0 at every service start, 0.2 s at grid 51). A trajectory may
    leave the box and come back: with f_E = 0 the flow is known everywhere (Eq. 5.20's sigma_1
    is everything outside the discs, though from behind the pursuer the min-distance turn swings
    the state far out first)."""
    return reaches_under_law(np.ascontiguousarray(~done), np.ascontiguousarray(done), grid.n,
                             -grid.bound, grid.dx, game.l, law_index(law), controls.u,
                             game.vp, game.r, lookahead, hold, hjb_horizon(game, grid))
