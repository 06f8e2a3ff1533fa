"""V* of the time-optimal Homicidal Chauffeur game (Eq. 5.4-5.6, the upper form of Eq. 2.38/2.39,
solvers.solve_hji) on nested square grids about the capture disc -- each finer box inside the one
before, the coarsest the usual [-b, b]^2 -- coupled by alternating Schwarz rounds.

Why: near Isaacs' threshold (l = 0.15 against l* = 0.128 at ve / vp = 0.5) the pursuer captures
directly only through a thin channel along the positive x2 axis ahead of the disc: the two
barriers leaving the disc's boundary of the usable part nearly meet there (at l* they close it).
On the axis the universal line gives V* = (x2 - l) / (vp - ve) (0.85 s at (0, 1)); a cell off it
the evader swerves past the disc and V* is the long way round (~10-20 s). A semi-Lagrangian step
interpolates z = exp(-lam V) across that jump, so on one uniform grid the channel is smeared
shut and V*(0, 1) = 18.1 s at dx 0.1, 10.6 s at dx 0.05 on [-10, 10]^2. A small box alone does
not do: its edge cuts the pursuer's turn-away loops (the far-field extrapolation of
kernels.foot_value then reads edge values that are inf themselves: [-5, 5]^2 at dx 0.05 is inf on
99.9 % of its nodes).

The nested solve: the same operator (kernels.hji_update, same lam, horizon and controls) on every
grid; a grid's outermost ring of nodes is held at the solution of the grid outside it
(interpolated), so no foot point of its free nodes leaves its box (a foot lies within one cell),
and its nodes with |x|_inf <= (next finer bound) - overlap are held at the next finer solution.
Held nodes carry kind AVOID with their z preset: kernels.band_sweeps never recomputes a node that
is not FREE and reads every node's z, so they act as Dirichlet data. Round 1 solves the finest
grid cold with its ring at z = 0 (absorbing: a lower bound), every later solve sweeps from the
previous iterate. Each grid's operator is monotone in z and a contraction (factor exp(-lam h) per
step), so the coupled problem has one fixed point; from below the iterates rise to it. The rounds
stop when no held datum moved by more than `tol` seconds in a round.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import InvalidParameter, SolverError
from ..grid import Controls, Grid
from . import kernels as K
from .settings import Edge, Kind, Mode, SolverSettings
from .solvers import (LAM_SCALE, REACH_FACTOR, GameParams, ValueFunction, _chauffeur, _tables,
                      _z_to_v, default_horizon, disc_table, target_mask)

# coarse nodes this far inside the fine box's edge take the fine values: the fine ring's data
# then come from free coarse nodes at least `overlap` away from the held ones
DEFAULT_OVERLAP = 0.5
DEFAULT_TOL = 1e-3  # s: the held data of both grids moved less than this in the last round
MAX_ROUNDS = 60


@dataclass(frozen=True)
class NestedValue:
    """V* on nested square grids, coarse to fine (`levels`). `pick(x)` is the finest grid whose
    semi-Lagrangian look-ahead at x stays on its own free or held nodes (two cells inside its
    ring); the outermost grid answers everywhere else."""

    levels: tuple  # ValueFunctions, coarse to fine
    overlap: float
    rounds: int
    seconds: float
    history: tuple = field(default=(), repr=False)  # per round: (largest change of any held
    #                                                 data in seconds, seconds of the round)

    @property
    def coarse(self) -> ValueFunction:
        return self.levels[0]

    @property
    def fine(self) -> ValueFunction:
        return self.levels[-1]

    def pick(self, x) -> ValueFunction:
        a = max(abs(float(x[0])), abs(float(x[1])))
        for vf in reversed(self.levels[1:]):
            if a <= vf.grid.bound - 2.0 * vf.grid.dx:
                return vf
        return self.levels[0]

    def value(self, x) -> float:
        """V* at a continuous state (bilinear in z, like the solvers read it)."""
        vf = self.pick(x)
        g = vf.grid
        z = float(K.interp_z_many(vf.z, g.n1, g.n2, g.lo1, g.lo2, g.dx,
                                  np.array([float(x[0])]), np.array([float(x[1])]),
                                  K.EDGE_FARFIELD, vf.lam, 0.0)[0])
        return -math.log(z) / vf.lam if z > 0.0 else math.inf

    def as_dict(self) -> dict:
        return {"levels": [dict(vf.grid.as_dict(), dx=vf.grid.dx) for vf in self.levels],
                "overlap": self.overlap, "rounds": self.rounds,
                "seconds": round(self.seconds, 1)}


def _interp(z: np.ndarray, g: Grid, p1: np.ndarray, p2: np.ndarray, lam: float) -> np.ndarray:
    return K.interp_z_many(z, g.n1, g.n2, g.lo1, g.lo2, g.dx, np.ascontiguousarray(p1),
                           np.ascontiguousarray(p2), K.EDGE_FARFIELD, lam, 0.0)


class _Part:
    """One grid of the pair: its tables, node kinds (TARGET disc, held nodes as AVOID) and z."""

    def __init__(self, game: GameParams, grid: Grid, controls: Controls, held: np.ndarray,
                 settings: SolverSettings):
        self.grid = grid
        self.settings = settings
        dyn = _chauffeur(game, controls)
        self.tables = _tables(dyn, grid, Mode.HJI, None)
        target = target_mask(game, grid).reshape(-1)
        self.held = held.reshape(-1) & ~target
        kind = np.where(target, Kind.TARGET, Kind.FREE).astype(np.int8)
        kind[self.held] = Kind.AVOID
        self.kind = np.ascontiguousarray(kind)
        self.discs = disc_table(((0.0, 0.0, game.l, Kind.TARGET),))
        far = 1.0 / (game.vp - game.ve)
        s = settings
        self.prm = K.KernelParams(int(Mode.HJI), int(Edge.FARFIELD), s.lam, far, s.z_cap,
                                  float(s.tolerance), int(s.max_sweeps))
        x1, x2 = grid.mesh()
        self.x1, self.x2 = x1.reshape(-1), x2.reshape(-1)
        self.z = np.where(target, 1.0, 0.0)
        self.touched = np.zeros(self.z.size, dtype=np.uint8)
        self.evals = 0

    def cold(self) -> None:
        """The FMSL with the held nodes at z = 0 (absorbing)."""
        g, (h, fu, ja, ev, scale) = self.grid, self.tables
        z, touched, pops, ok = K.fmsl(self.kind, np.zeros(0), g.n1, g.n2, g.lo1, g.lo2, g.dx, h,
                                      fu, ja, ev, scale, self.discs, self.prm)
        if not ok:
            raise SolverError(f"fmsl did not converge on {g} ({pops} steps)")
        self.z, self.touched = z, touched
        self.evals += int(pops)

    def sweep(self) -> None:
        """Gauss-Seidel sweeps from the current z (a lower bound) with the held data as set."""
        g, (h, fu, ja, ev, scale) = self.grid, self.tables
        nn = self.z.size
        ubest = np.full(nn, fu.shape[1] // 2, dtype=np.int64)
        touched = np.ones(nn, dtype=np.uint8)
        ok, evals, _ = K.band_sweeps(self.z, touched, touched.copy(), 0, g.n1 - 1, 0, g.n2 - 1,
                                     self.kind, g.n1, g.n2, g.lo1, g.lo2, g.dx, h, fu, ja, ev,
                                     scale, self.discs, self.prm, ubest, -1,
                                     *K.feet_alloc(nn, ev.shape[1], 1))  # no foot tables: HJI
        if not ok:
            raise SolverError(f"band sweeps did not converge on {g}")
        self.touched = touched
        self.evals += int(evals)

    def set_held(self, values: np.ndarray, which: np.ndarray) -> float:
        """Hold the nodes `which` (a subset of the held ones) at `values` (z); returns the
        largest change in seconds."""
        old = self.z[which]
        lam = self.settings.lam
        with np.errstate(divide="ignore", invalid="ignore"):
            dv = np.abs(np.log(np.maximum(values, 1e-300)) - np.log(np.maximum(old, 1e-300)))
        both_zero = (values <= 0) & (old <= 0)
        dv[both_zero] = 0.0
        self.z[which] = values
        return float(dv.max() / lam) if dv.size else 0.0

    def value_function(self, seconds: float, method: str) -> ValueFunction:
        g, s = self.grid, self.settings
        V = _z_to_v(self.z, s.lam, (g.n1, g.n2))
        V[V > s.horizon] = np.inf
        return ValueFunction(g, V, int(self.touched.sum()), self.evals, method, seconds,
                             s.horizon, s.lam, self.z.copy(), self.touched.copy())


def solve_hji_nested(game: GameParams, grids, controls: Controls = Controls(),
                     overlap: float = DEFAULT_OVERLAP, tol: float = DEFAULT_TOL,
                     max_rounds: int = MAX_ROUNDS, eps: float | None = None,
                     reach: float = REACH_FACTOR, on_round=None) -> NestedValue:
    """V* (solve_hji's problem: same operator, lam, horizon and controls) on the nested square
    grids `grids` (coarse to fine, each inside the one before), coupled by Schwarz rounds
    (module docstring). on_round(k, dv) after each round (dv: the largest change of held data,
    seconds).

    reach: nodes are propagated while V < reach * horizon (solve_hji: REACH_FACTOR = 10); values
    beyond are cut to z = 0. Round 1 solves the finest grid with its ring absorbing, so states
    that in the end take the long way round (out of the fine box and back) start near V = inf;
    where the capture channel is thin the cut can set it to "escape" for good, and the zeros then
    hold each other up over the rounds -- a fixed point only because of the cut (each grid's
    operator is a contraction). Measured for l = 0.15 at dx 0.2 / 0.025 / 0.00625: reach 10 left
    all but the disc's neighbourhood of [-1.25, 1.25]^2 "escape" (finite on 1.4 % of it),
    reach 200 is finite everywhere (V*(0, 1) = 2.40 s). A larger reach costs time where the
    round-1 escape region is large (l = 0.3 at dx 0.4 / 0.05: 2.5 s CPU at reach 10, > 150 s at
    200)."""
    grids = tuple(grids)
    if not game.vp > game.ve:
        raise InvalidParameter(
            f"the HJI needs vp > ve (far-field slope 1/(vp - ve)); got vp={game.vp}, ve={game.ve}")
    if len(grids) < 2:
        raise InvalidParameter("a nested solve needs at least two grids")
    for outer, inner in zip(grids, grids[1:]):
        if not (inner.bound < outer.bound and inner.bound - overlap >= 2.0 * outer.dx
                and inner.dx <= outer.dx):
            raise InvalidParameter(
                f"grid {inner} must lie inside {outer}, hold its nodes {overlap} inside its "
                "edge and be no coarser")
    horizon = default_horizon(game, grids[0])
    if not reach >= 1.0:
        raise InvalidParameter(f"reach must be >= 1 horizon, got {reach!r}")
    settings = SolverSettings(Mode.HJI, Edge.FARFIELD, horizon, LAM_SCALE, reach,
                              1.0 / (game.vp - game.ve), "fmsl", eps)
    parts = []
    for k, g in enumerate(grids):
        X1, X2 = g.mesh()
        held = np.zeros(X1.shape, dtype=bool)
        if k > 0:  # the ring, from the grid outside
            held[0, :] = held[-1, :] = held[:, 0] = held[:, -1] = True
        if k + 1 < len(grids):  # the nodes inside the next grid, from it
            held |= np.maximum(np.abs(X1), np.abs(X2)) <= grids[k + 1].bound - overlap + 1e-9
        parts.append(_Part(game, g, controls, held, settings))
    t0 = time.perf_counter()
    history = []
    parts[-1].cold()
    lam = settings.lam
    rounds = 0
    for rounds in range(1, max_rounds + 1):
        tr = time.perf_counter()
        dv = 0.0
        for k in range(len(parts) - 2, -1, -1):  # fine -> coarse: the held inner nodes
            c, f = parts[k], parts[k + 1]
            inner = c.held & (np.maximum(np.abs(c.x1), np.abs(c.x2)) < grids[k].bound - 1e-9)
            if k > 0:
                inner &= ~_ring(grids[k])
            dv = max(dv, c.set_held(_interp(f.z, f.grid, c.x1[inner], c.x2[inner], lam), inner))
            c.sweep()
        for k in range(1, len(parts)):  # coarse -> fine: the rings
            c, f = parts[k - 1], parts[k]
            ring = _ring(grids[k])
            dv = max(dv, f.set_held(_interp(c.z, c.grid, f.x1[ring], f.x2[ring], lam), ring))
            f.sweep()
        history.append((dv, time.perf_counter() - tr))
        if on_round is not None:
            on_round(rounds, dv)
        if rounds > 1 and dv < tol:
            break
    else:
        raise SolverError(f"nested solve: the held data still moved {history[-1][0]:.3g} s "
                          f"after {max_rounds} rounds")
    seconds = time.perf_counter() - t0
    return NestedValue(tuple(p.value_function(seconds, "fmsl-nested") for p in parts), overlap,
                       rounds, seconds, tuple(history))


def _ring(g: Grid) -> np.ndarray:
    r = np.zeros((g.n1, g.n2), dtype=bool)
    r[0, :] = r[-1, :] = r[:, 0] = r[:, -1] = True
    return r.reshape(-1)
