"""The Fig. 5.9 loop at run time (Sec. 5.4.3, 6.3.4): after each update, Theorem 10 on the new
partition's digraph; if it fails, the next law assignment of the library.

The digraph's edges at run-time cost (Eq. 5.16-5.17; the Homicidal Chauffeur's three partitions
of Eq. 5.20, sigma_1 played with laws[0], sigma_2 with laws[1]):
- a_12 (criterion 3, the only edge that can close a cycle, Example 3): from the update's own
  reach set (Prop. 4) -- a node the partition still labels sigma_1 whose update value is finite
  is one from where the evader steers into sigma_2. The one-step adjacency estimate
  (digraph.adjacency) cannot see this edge at grid 51 (no cell has four corners in the turn
  discs of radius r - l = 0.25), and re-solving the reach problem into the *new* sigma_2 smears
  the set outward by a band per solve (measured: 50-1835 spurious sigma_1 nodes at grid 51), so
  the edge is read off the update that made the partition.
- a_kk (criteria 1 and 2, invariant sets): for Eq. 5.20's laws (min distance, max distance)
  Example 4's Dulac bound, vp > ve_hat; for any other assignment the on-line FMSL test of Sec.
  5.4.3 (partition.invariant_nodes) -- 35-470 ms at grid 51 (measured), far over the update's
  budget, so only the loop's alternatives pay it.
- a_k0, a_21: the partitions share a border (8-neighbour nodes); sigma_2's trajectories leave it
  (criterion 1) across that border.
`late` counts sigma_1 nodes from where the evader reaches sigma_2 only after the update's
horizon (z > 0 but V beyond it): the partition keeps them in sigma_1 by the horizon's
definition; reported, not an edge.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass
from typing import Callable

import numba as nb
import numpy as np

from ..errors import InvalidParameter
from ..grid import Controls
from .digraph import theorem10
from .game import Game
from .laws import LIBRARY
from .partition import (SIGMA0, SIGMA1, SIGMA2, Partition, PartitionUpdater, Update,
                        invariant_nodes, sigma2_exits_by_dulac, update_partition)

EQ520_LAWS = ("min_distance", "max_distance")  # the assignment Example 4's Dulac bound covers


@dataclass(frozen=True)
class Verdict:
    """Theorem 10 on one update's partition: ok when every partition is in the capture set."""

    ok: bool
    reason: str  # "conditions 1-3 hold" or the failed conditions, per partition
    laws: tuple[str, ...]
    adjacency: tuple[tuple[int, ...], ...]
    tried: int  # law assignments checked (1: the update's own passed)
    late: int
    seconds: float
    alt_seconds: float = 0.0  # the longest alternative's update + check (0: none tried)


def _borders(labels: np.ndarray, q: int) -> np.ndarray:
    """B[i, j] = some node of sigma_i has an 8-neighbour in sigma_j."""
    # writeable and contiguous: numba compiles a read-only array (P0's labels, the update at
    # v_hat = 0) as another type, which cost the game's first update 5-9 ms (measured)
    return _border_pairs(np.require(labels, requirements="CW"), q)


@nb.njit(cache=True)
def _border_pairs(labels, q):
    """_borders in one pass: jitted, since four shifted whole-grid comparisons in numpy cost
    0.2-0.3 ms of every update in the game's rhythm (an update every 0.1 s runs cold; measured)."""
    B = np.zeros((q + 1, q + 1), dtype=np.bool_)
    n1, n2 = labels.shape
    for i in range(n1):
        for j in range(n2):
            a = labels[i, j]
            for di, dj in ((1, 0), (0, 1), (1, 1), (1, -1)):
                ii, jj = i + di, j + dj
                if 0 <= ii < n1 and 0 <= jj < n2:
                    b = labels[ii, jj]
                    if a != b:
                        B[a, b] = True
                        B[b, a] = True
    return B


def runtime_adjacency(up: Update, game: Game,
                      controls: Controls = Controls()) -> tuple[np.ndarray, int]:
    """(A, late) of the partition of `up` against the evader of speed up.ve_hat (module doc)."""
    part = up.partition
    if part.q != 2:
        raise InvalidParameter(f"the run-time check is for Eq. 5.20's three partitions, got q={part.q}")
    labels = part.labels
    B = _borders(labels, 2)
    A = np.zeros((3, 3), dtype=np.int64)
    A[1, 0], A[2, 0], A[2, 1] = B[1, 0], B[2, 0], B[2, 1]
    late = 0
    if up.value is not None:
        s1 = labels == SIGMA1
        A[1, 2] = int((s1 & up.value.finite).any())
        late = int((s1 & (up.value.z.reshape(labels.shape) > 0) & ~up.value.finite).sum())
    g_hat = game.with_ve(up.ve_hat)
    if tuple(part.laws) == EQ520_LAWS:
        A[1, 1] = A[2, 2] = int(not sigma2_exits_by_dulac(g_hat))
    else:
        for k in (1, 2):
            A[k, k] = int(invariant_nodes(part, k, g_hat, controls).any())
    return A, late


def check(up: Update, game: Game, controls: Controls = Controls()) -> Verdict:
    """Theorem 10 on the partition of one update (tried = 1)."""
    t0 = time.perf_counter()
    A, late = runtime_adjacency(up, game, controls)
    v = theorem10(A)
    ok = all(v.in_capture_set)
    reason = "conditions 1-3 hold" if ok else "; ".join(
        f"sigma_{k}: {why}" for k, (inside, why) in enumerate(zip(v.in_capture_set, v.reasons))
        if not inside)
    return Verdict(ok, reason, tuple(up.partition.laws), tuple(map(tuple, A.tolist())), 1, late,
                   time.perf_counter() - t0)


def checked_update(updater: PartitionUpdater, ve_hat: float,
                   library: tuple[str, ...] = LIBRARY,
                   verdict_of: Callable[[Update], Verdict] | None = None,
                   budget_s: float = float("inf"),
                   alt_cost_s: float = 0.0) -> tuple[Update, Verdict]:
    """Fig. 5.9: the (warm-started) update for ve_hat, then Theorem 10; while it fails, the next
    assignment of library laws to sigma_1, sigma_2 (in library order), each updated from P0's
    sets with that assignment (cold: the kept values belong to the first one). The first
    assignment that passes is returned; when the library is exhausted, the update's own
    partition with its failed verdict ("a loss for the pursuer", Sec. 5.4.3) and every
    assignment counted in `tried`. An alternative is started only if the time spent plus
    alt_cost_s (the caller's estimate of one alternative; Verdict.alt_seconds measures it: the
    on-line invariance test makes it 0.1-1 s at grid 51) stays within budget_s; a loop cut
    short says so in the reason."""
    verdict_of = verdict_of or (lambda u: check(u, updater.game, updater.controls))
    first = updater.update(ve_hat)
    t0 = time.perf_counter()  # Verdict.seconds: the check and the loop, not the first update
    v = verdict_of(first)
    tried = 1
    if not v.ok:
        p0 = updater.p0
        cut = False
        alt_s = 0.0
        for laws in itertools.product(library, repeat=p0.q):
            if laws == tuple(p0.laws):
                continue
            if time.perf_counter() - t0 + max(alt_cost_s, alt_s) > budget_s:
                cut = True
                break
            ta = time.perf_counter()
            alt_p0 = Partition(p0.grid, p0.labels, laws, p0.lookahead)
            alt = update_partition(updater.game, ve_hat, p0.grid, updater.controls, p0=alt_p0)
            va = verdict_of(alt)
            alt_s = max(alt_s, time.perf_counter() - ta)
            tried += 1
            if va.ok:
                return alt, Verdict(True, va.reason, va.laws, va.adjacency, tried, va.late,
                                    time.perf_counter() - t0, alt_s)
        end = (f"time budget {budget_s:g} s spent" if cut else "library exhausted")
        return first, Verdict(False, f"{v.reason}; {end} ({tried} law sets tried)",
                              v.laws, v.adjacency, tried, v.late, time.perf_counter() - t0,
                              alt_s)
    return first, Verdict(True, v.reason, v.laws, v.adjacency, 1, v.late,
                          time.perf_counter() - t0)
