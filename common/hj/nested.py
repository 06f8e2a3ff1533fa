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

Two starts (`start=`): "fine" (above, Ch. 4's) and "coarse" -- each grid solved cold in turn from
the outermost in, its held inner nodes free and its ring at the grid outside: the outermost grid
is then solve_hji's V* on it and the next the HJI on a finer patch held at its values (session
5's solvers.solve_hji_patch); the rounds then couple them both ways. Ch. 6's V* near the pursuer
(`solve_hji_refined`) uses "coarse": where V* is finite almost everywhere the outer solution is
a close start, and no state starts as "escape".

Every grid's first solve is the FMSL (kernels.fmsl, held nodes FIXED at their data); a later
solve sweeps from the previous iterate with only the free neighbours of held nodes that changed
dirty (kernels.band_sweeps re-marks the neighbours of every node it changes, so the result is
the fixed point of the full sweep to the same eps).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import InvalidParameter, SolverError
from ..grid import Controls, Grid
from . import kernels as K
from .settings import Edge, Interp, Kind, Mode, SolverSettings
from .solvers import (LAM_SCALE, REACH_FACTOR, GameParams, ValueFunction, _chauffeur, _tables,
                      _z_to_v, default_horizon, disc_table, solve_hji, target_mask)

# coarse nodes this far inside the fine box's edge take the fine values: the fine ring's data
# then come from free coarse nodes at least `overlap` away from the held ones
DEFAULT_OVERLAP = 0.5
DEFAULT_TOL = 1e-3  # s: the held data of both grids moved less than this in the last round
MAX_ROUNDS = 60
STARTS = ("fine", "coarse")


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
    start: str = "fine"  # solve_hji_nested's start

    @property
    def coarse(self) -> ValueFunction:
        return self.levels[0]

    @property
    def fine(self) -> ValueFunction:
        return self.levels[-1]

    @property
    def pick_halves(self) -> tuple:
        """|x|_inf up to which each level answers (`pick`), levels coarse to fine: inf for the
        outermost, bound - 2 dx for the others (its ring and the cell inside it excluded, so
        the solver's one-cell look-ahead from x reads its free or held nodes). The batch's
        kernels (sim/pursuit_ttc_kernels.heads) take these."""
        return (math.inf,) + tuple(vf.grid.bound - 2.0 * vf.grid.dx for vf in self.levels[1:])

    def pick(self, x) -> ValueFunction:
        a = max(abs(float(x[0])), abs(float(x[1])))
        halves = self.pick_halves
        for k in range(len(self.levels) - 1, 0, -1):
            if a <= halves[k]:
                return self.levels[k]
        return self.levels[0]

    def value(self, x) -> float:
        """V* at a continuous state (z interpolated as the solve read it: ValueFunction.interp)."""
        vf = self.pick(x)
        g = vf.grid
        z = float(K.interp_z_many(vf.z, g.n1, g.n2, g.lo1, g.lo2, g.dx,
                                  np.array([float(x[0])]), np.array([float(x[1])]),
                                  K.EDGE_FARFIELD, vf.lam, 0.0, vf.interp)[0])
        return -math.log(z) / vf.lam if z > 0.0 else math.inf

    def as_dict(self) -> dict:
        return {"levels": [dict(vf.grid.as_dict(), dx=vf.grid.dx) for vf in self.levels],
                "overlap": self.overlap, "rounds": self.rounds,
                "seconds": round(self.seconds, 1), "start": self.start}


def value_at(vstar, x) -> ValueFunction:
    """The ValueFunction that answers at x: a NestedValue's `pick`, a plain one itself."""
    return vstar.pick(x) if isinstance(vstar, NestedValue) else vstar


def _interp(z: np.ndarray, g: Grid, p1: np.ndarray, p2: np.ndarray, lam: float,
            interp: int) -> np.ndarray:
    return K.interp_z_many(z, g.n1, g.n2, g.lo1, g.lo2, g.dx, np.ascontiguousarray(p1),
                           np.ascontiguousarray(p2), K.EDGE_FARFIELD, lam, 0.0, interp)


class _Part:
    """One grid of the chain: its tables, node kinds (TARGET disc, held nodes FIXED) and z."""

    def __init__(self, game: GameParams, grid: Grid, controls: Controls, held: np.ndarray,
                 settings: SolverSettings):
        self.grid = grid
        self.settings = settings
        dyn = _chauffeur(game, controls)
        self.tables = _tables(dyn, grid, Mode.HJI, None)
        target = target_mask(game, grid).reshape(-1)
        self.held = held.reshape(-1) & ~target
        kind = np.where(target, Kind.TARGET, Kind.FREE).astype(np.int8)
        self.kind_free = np.ascontiguousarray(kind.copy())  # held nodes free: a plain solve
        kind[self.held] = Kind.FIXED
        self.kind = np.ascontiguousarray(kind)
        self.discs = disc_table(((0.0, 0.0, game.l, Kind.TARGET),))
        far = 1.0 / (game.vp - game.ve)
        s = settings
        self.prm = K.KernelParams(int(Mode.HJI), int(Edge.FARFIELD), s.lam, far, s.z_cap,
                                  float(s.tolerance), int(s.max_sweeps), 1, int(s.interp))
        x1, x2 = grid.mesh()
        self.x1, self.x2 = x1.reshape(-1), x2.reshape(-1)
        self.z = np.where(target, 1.0, 0.0)
        self.touched = np.zeros(self.z.size, dtype=np.uint8)
        self.changed = np.zeros(self.z.size, dtype=bool)  # held data set since the last solve
        self.solved = False
        self.evals = 0

    def cold(self, held_free: bool = False) -> None:
        """The FMSL with the held nodes FIXED at their current data (z = 0 at first:
        absorbing), or free (held_free: the plain HJI on this grid, its ring still held)."""
        g, (h, fu, ja, ev, scale) = self.grid, self.tables
        kind = self.kind
        if held_free:
            kind = self.kind_free.copy()
            kind[self.held & _ring(g)] = Kind.FIXED
        z, touched, pops, ok = K.fmsl(kind, np.where(kind == Kind.FIXED, self.z, 0.0), g.n1,
                                      g.n2, g.lo1, g.lo2, g.dx, h, fu, ja, ev, scale,
                                      self.discs, self.prm)
        if not ok:
            raise SolverError(f"fmsl did not converge on {g} ({pops} steps)")
        self.z, self.touched = z, touched
        self.solved = True
        self.evals += int(pops)

    def sweep(self) -> None:
        """Gauss-Seidel sweeps from the current z with the held data as set: the free
        neighbours of the held nodes changed since the last solve start dirty (the first solve
        is the FMSL)."""
        if not self.solved:
            self.cold()
            return
        g, (h, fu, ja, ev, scale) = self.grid, self.tables
        nn = self.z.size
        ubest = np.full(nn, fu.shape[1] // 2, dtype=np.int64)
        touched = np.ones(nn, dtype=np.uint8)
        near = self.changed.reshape(g.n1, g.n2).copy()
        for _ in range(K.reach_cells(self.prm)):  # the nodes whose candidates read a changed one
            ch = near.copy()
            near[1:, :] |= ch[:-1, :]
            near[:-1, :] |= ch[1:, :]
            near[:, 1:] |= near[:, :-1].copy()
            near[:, :-1] |= near[:, 1:].copy()
        dirty = np.ascontiguousarray((near.reshape(-1) & (self.kind == Kind.FREE))
                                     .astype(np.uint8))
        self.changed[:] = False
        ok, evals, _ = K.band_sweeps(self.z, touched, dirty, 0, g.n1 - 1, 0, g.n2 - 1,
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
        idx = np.flatnonzero(which)
        old = self.z[idx]
        lam = self.settings.lam
        with np.errstate(divide="ignore", invalid="ignore"):
            dv = np.abs(np.log(np.maximum(values, 1e-300)) - np.log(np.maximum(old, 1e-300)))
        both_zero = (values <= 0) & (old <= 0)
        dv[both_zero] = 0.0
        self.changed[idx[values != old]] = True
        self.z[idx] = values
        return float(dv.max() / lam) if dv.size else 0.0

    def value_function(self, seconds: float, method: str) -> ValueFunction:
        g, s = self.grid, self.settings
        V = _z_to_v(self.z, s.lam, (g.n1, g.n2))
        V[V > s.horizon] = np.inf
        return ValueFunction(g, V, int(self.touched.sum()), self.evals, method, seconds,
                             s.horizon, s.lam, self.z.copy(), self.touched.copy(),
                             interp=int(s.interp))


def solve_hji_nested(game: GameParams, grids, controls: Controls = Controls(),
                     overlap: float = DEFAULT_OVERLAP, tol: float = DEFAULT_TOL,
                     max_rounds: int = MAX_ROUNDS, eps: float | None = None,
                     reach: float = REACH_FACTOR, on_round=None,
                     start: str = "fine", interp: Interp = Interp.BILINEAR) -> NestedValue:
    """V* (solve_hji's problem: same operator, lam, horizon and controls) on the nested square
    grids `grids` (coarse to fine, each inside the one before), coupled by Schwarz rounds
    (module docstring). on_round(k, dv) after each round (dv: the largest change of held data,
    seconds). start: "fine" (round 1 from the finest grid, its ring absorbing) or "coarse"
    (each grid cold from the outermost in, its ring at the grid outside; module docstring).
    interp: the foot interpolation on every grid and of the data passed between them
    (settings.Interp; Ch. 4's V* needs the ENO quadratic: sim/games/fuzzy.VSTAR_INTERP).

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
    if start not in STARTS:
        raise InvalidParameter(f"start must be one of {', '.join(STARTS)}, got {start!r}")
    horizon = default_horizon(game, grids[0])
    if not reach >= 1.0:
        raise InvalidParameter(f"reach must be >= 1 horizon, got {reach!r}")
    settings = SolverSettings(Mode.HJI, Edge.FARFIELD, horizon, LAM_SCALE, reach,
                              1.0 / (game.vp - game.ve), "fmsl", eps, interp=interp)
    interp = int(settings.interp)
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
    lam = settings.lam
    if start == "fine":
        parts[-1].cold()
    else:
        for k, f in enumerate(parts):
            if k > 0:
                c, ring = parts[k - 1], _ring(grids[k])
                f.set_held(_interp(c.z, c.grid, f.x1[ring], f.x2[ring], lam, interp), ring)
            f.cold(held_free=True)
    rounds = 0
    for rounds in range(1, max_rounds + 1):
        tr = time.perf_counter()
        dv = 0.0
        for k in range(len(parts) - 2, -1, -1):  # fine -> coarse: the held inner nodes
            c, f = parts[k], parts[k + 1]
            inner = c.held & (np.maximum(np.abs(c.x1), np.abs(c.x2)) < grids[k].bound - 1e-9)
            if k > 0:
                inner &= ~_ring(grids[k])
            dv = max(dv, c.set_held(_interp(f.z, f.grid, c.x1[inner], c.x2[inner], lam, interp),
                                    inner))
            c.sweep()
        for k in range(1, len(parts)):  # coarse -> fine: the rings
            c, f = parts[k - 1], parts[k]
            ring = _ring(grids[k])
            dv = max(dv, f.set_held(_interp(c.z, c.grid, f.x1[ring], f.x2[ring], lam, interp),
                                    ring))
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
                       rounds, seconds, tuple(history), start)


def _ring(g: Grid) -> np.ndarray:
    r = np.zeros((g.n1, g.n2), dtype=bool)
    r[0, :] = r[-1, :] = r[:, 0] = r[:, -1] = True
    return r.reshape(-1)


# Ch. 6's V* near the pursuer (issue 10 item 6): grid 51 (dx 0.4 against l = 0.75) or 101 does
# not resolve the end of the barrier at the capture disc, where V* jumps by 2-4 s within a cell,
# and the minimax players on it misplay there (the evader slips past the disc: a lost loop of
# 2 pi r / vp each time; or it walks into capture early; README, minimax). REFINE_LEVELS:
# (half, dx) of each finer grid, coarse to fine -- it answers up to |x|_inf <= half. dx 0.1
# (grid 201's spacing) out to 5: the games from [-3, 3]^2 loop out to |x| ~ 5 before capture
# (session 5's one-way patch, grid 51's players against grid 801's V*: L1 9.6 % over |x| <= 3,
# max 2.7 s; 4.1 % over 5 and 7 alike, max 0.54 s). dx 0.05 out to 3.5: at dx 0.1 (as at grid
# 201) the evader still walks into capture 2-2.5 s early from starts behind the pursuer at
# |x| 2.5-3 (7 of the Fig. 6.5 batch's 144 smooth starts within |x0| <= 3 off by more than
# 0.75 s, max 5.1 s); with this level none (max 0.57 s), as on grid 401; out to 4.2 no better.
REFINE_LEVELS = ((5.0, 0.1), (3.5, 0.05))


def refined_grids(grid: Grid, levels=REFINE_LEVELS) -> tuple:
    """(grid, the square grids of `levels` that refine it): a level (half, dx) has spacing dx
    and bound half + 2 dx, so that `pick` uses it up to |x|_inf <= half
    (NestedValue.pick_halves). A level is dropped where it cannot refine the grid before it
    (no finer; or not inside it with solve_hji_nested's overlap and two of its cells: a small
    box or a coarse grid of another game), so every game the graph accepts gets a V*."""
    out = [grid]
    for half, dx in levels:
        if not (math.isfinite(half) and half > 0 and math.isfinite(dx) and dx > 0):
            raise InvalidParameter(
                f"a refinement needs half > 0 and dx > 0, got {half!r}, {dx!r}")
        outer = out[-1]
        bound = math.ceil(half / dx - 1e-9) * dx + 2.0 * dx
        if (outer.dx <= dx or bound + DEFAULT_OVERLAP >= outer.bound
                or bound - DEFAULT_OVERLAP < 2.0 * outer.dx):
            continue
        out.append(Grid(int(round(2.0 * bound / dx)) + 1, bound))
    return tuple(out)


def solve_hji_refined(game: GameParams, grid: Grid, controls: Controls = Controls(),
                      levels=REFINE_LEVELS) -> NestedValue:
    """Ch. 6's V* (the evader's Eq. 6.20, case (i)'s pursuer of Eq. 5.3): solve_hji on `grid`
    and the same HJI on the finer grids of `levels` (refined_grids) near the capture disc,
    coupled both ways (solve_hji_nested, start "coarse"); `grid` alone (one level) when it is as
    fine as they are."""
    grids = refined_grids(grid, levels)
    if len(grids) == 1:
        vf = solve_hji(game, grid, controls)
        return NestedValue((vf,), 0.0, 0, vf.seconds, start="coarse")
    return solve_hji_nested(game, grids, controls, start="coarse")
