"""Value functions on a grid: the generic semi-Lagrangian solve of any 2-D system with finite
control sets (`solve`, dynamics from common/dynamics), and the Homicidal Chauffeur's problems
built on it -- the full HJI (Eq. 5.4 / 2.38, in its upper form min_u max_d) and the fixed-law
HJB problems of Prop. 3/4.

Two methods solve the same discrete equations: `fmsl` (fast marching, Alg. 5/6, with re-opening,
see kernels.fmsl) and `classic` (full-grid value iteration, Alg. 2). Both return the least fixed
point of the same monotone operator, so on the same grid they agree to the stopping tolerance.

Reading V:
- V is the time to reach the target (inf where it cannot be reached within `horizon`).
- lam is the Kruzkov scale (w = 1 - exp(-lam V), Eq. 2.39/5.32; the dissertation's lam = 1 in
  time units). Values are kept as z = 1 - w, so V keeps full precision up to the horizon (w
  itself rounds to 1 beyond V = 37 s in double precision).

Box edge: HJI foot points outside the box use the far-field extrapolation of
kernels.foot_value (V grows with slope 1/(vp - ve) outward). In the reaching HJB (Eq. 5.32) a
state that leaves the box is taken not to reach the target set; in the avoiding one (Eq. 5.33)
it has left the partition (it is not trapped in it).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Protocol

import numpy as np

from ..dynamics.base import GridDynamics
from ..dynamics.chauffeur import Chauffeur
from ..errors import InvalidParameter, SolverError
from ..grid import Controls, Grid
from . import kernels as K
from .settings import METHODS, Edge, Interp, Kind, Mode, SolverSettings

__all__ = ["METHODS", "ValueFunction", "solve", "solve_hji", "solve_hjb"]


class GameParams(Protocol):
    """What the Homicidal Chauffeur problems read of a game (pursuit.game.Game)."""

    vp: float
    ve: float
    r: float
    l: float


@dataclass(frozen=True)
class ValueFunction:
    """V on the grid (inf where unreachable) and what computing it cost."""

    grid: Grid
    V: np.ndarray
    nodes_touched: int
    iterations: int
    method: str
    seconds: float
    horizon: float
    lam: float  # the Kruzkov scale the values were computed with (z = exp(-lam V))
    z: np.ndarray = field(repr=False)
    # the FMSL's band (flat, uint8): every node whose foot cell can hold a positive value; with z
    # it is what a warm start (solve's start=) needs. None for the classic method.
    touched: np.ndarray | None = field(default=None, repr=False)
    warm: bool = False  # solved from a given start (fmsl_from) rather than cold
    falls: int = 0  # warm: values that fell below the start on the way (kernels.fmsl_from)
    interp: int = int(Interp.BILINEAR)  # the foot interpolation of the solve (settings.Interp):
    #                                     the feedback laws read V* with the same one

    @property
    def finite(self) -> np.ndarray:
        return np.isfinite(self.V)


# lam * horizon of the HJI: small, so V* stays sharp where the evader escapes (Isaacs' condition
# tests) and close to linear interpolation in V (V(0, 5) -> 4.25 s as the grid refines).
LAM_SCALE = 0.15
# a warm start may see this many values fall before it is judged not a lower bound and the
# solve goes cold (kernels.fmsl_from: 1-4 falls measured on starts from a smaller ve, hundreds
# from a larger one)
WARM_MAX_FALLS = 32
REACH_FACTOR = 10.0  # nodes are propagated while V < REACH_FACTOR * horizon
# 1: the fmsl evaluates the fixed-law modes through per-node foot tables (kernels.feet_row:
# bit-identical values, 3.4x cheaper evaluations, only the nodes that read a change are
# re-evaluated); 0: hjb_update directly at every evaluation (session 4's kernel; the benches'
# same-run baseline, tests/bench/bench_warm_update.py)
FOOT_TABLES = 1
# The fixed-law HJB (the sigma_2 update) trades two errors with lam: too small and the reach set
# shrinks at its border (the evader re-enters sigma_2 from sigma_1 and the switched law cycles);
# too large and it smears (sigma_2 covers the grid). The set {V < inf} of a z-scheme is decided
# at the jump of V to inf by lam, not by dx (README, Fig. 5.11), so lam * horizon must not grow
# with refinement as the old 1.5 sqrt(0.4 / dx) did (Fig. 5.11's error then rose 4.4 -> 8.4 %
# from grid 51 to 401). lam * horizon = min(3, 0.8 / dx), calibrated by capture from the seven
# starts of tests/bench/bench_lambda.py against the evader of the issue-10 V*: 3 captures 7/7
# at grids 101 and 201 (1.5: 3/7); at grid 51 (dx = 0.4) 2 captures 7/7 (1.5: 2/7) while 2.5
# and more spill the reach set over 7-10 % of the grid (1100-1650 nodes, 50x the update time).
HJB_REACH_FACTOR = 1.3
HJB_LAM_SCALE = 3.0
HJB_LAM_COARSE = 0.8  # s * m: lam * horizon <= HJB_LAM_COARSE / dx on coarse grids


def hjb_lam_scale(grid: Grid) -> float:
    return min(HJB_LAM_SCALE, HJB_LAM_COARSE / grid.dx)


def default_horizon(game: GameParams, grid: Grid) -> float:
    """Longest time-to-reach kept finite: three box diagonals at the closing speed."""
    diag = 2.0 * math.sqrt(2.0) * grid.bound
    closing = game.vp - game.ve if game.vp > game.ve else game.vp
    return 3.0 * diag / closing + 2.0 * math.pi * game.r / game.vp


def hjb_horizon(game: GameParams, grid: Grid) -> float:
    """Horizon of the fixed-law problems: three box diagonals at the pursuer's speed. The
    evader's way into (or out of) a partition is a local manoeuvre; unlike the HJI's capture
    time it does not grow without bound as ve -> vp (with the closing speed here the update at
    ve_hat = 0.99 vp took 212 ms at grid 51)."""
    diag = 2.0 * math.sqrt(2.0) * grid.bound
    return 3.0 * diag / game.vp + 2.0 * math.pi * game.r / game.vp


def target_mask(game: GameParams, grid: Grid) -> np.ndarray:
    """Nodes of the capture set T = {|x| <= l} (Eq. 6.8)."""
    X1, X2 = grid.mesh()
    mask = X1 * X1 + X2 * X2 <= game.l * game.l + 1e-12
    if not mask.any():
        raise InvalidParameter(
            f"capture radius l={game.l} holds no grid node (dx={grid.dx:.3g}); refine the grid"
        )
    return mask


@lru_cache(maxsize=16)
def _nodes(grid: Grid) -> tuple[np.ndarray, np.ndarray]:
    """Flat node coordinates (k = i n2 + j), computed as lo + i dx like the kernels do."""
    ax1 = grid.lo1 + np.arange(grid.n1) * grid.dx
    ax2 = grid.lo2 + np.arange(grid.n2) * grid.dx
    x1, x2 = np.repeat(ax1, grid.n2), np.tile(ax2, grid.n1)
    x1.flags.writeable = False
    x2.flags.writeable = False
    return x1, x2


def _tables(dyn: GridDynamics, grid: Grid, mode: Mode, u_node: np.ndarray | None,
            u_tables: tuple[np.ndarray, np.ndarray] | None = None):
    """The per-node tables of kernels (h, fu, ja, ev, ev_scale) for `dyn` on `grid`: the fixed-law
    modes' step h = dx / (speed bound), the u part a(x, u), for the HJI its Jacobian da/dx
    (central differences: exact to rounding for a linear a such as Eq. 5.7; one row when it
    does not depend on x), and the d part. u_tables: (fu, ja) from an earlier call with the same
    u part (`law_tables`), not recomputed."""
    x1, x2 = _nodes(grid)
    if mode == Mode.HJI:
        u = dyn.u_set[None, :]
    else:
        u = (np.zeros(x1.shape) if u_node is None else u_node)[:, None]
    fu, ja = _u_tables(dyn, grid, mode, u) if u_tables is None else u_tables
    ev, scale = dyn.d_part(x1, x2)
    u_abs = float(np.max(np.abs(dyn.u_set))) if mode == Mode.HJI else np.abs(u[:, 0])
    h = np.ascontiguousarray(grid.dx / dyn.speed_bound(x1, x2, u_abs), dtype=np.float64)
    return (h, fu, ja, np.ascontiguousarray(ev, dtype=np.float64), float(scale))


def _u_tables(dyn: GridDynamics, grid: Grid, mode: Mode, u: np.ndarray):
    x1, x2 = _nodes(grid)
    c1, c2 = x1[:, None], x2[:, None]
    a1, a2 = dyn.u_part(c1, c2, u)
    a1 = np.broadcast_to(a1, np.broadcast_shapes(c1.shape, u.shape))
    a2 = np.broadcast_to(a2, a1.shape)
    fu = np.empty(a1.shape + (2,))
    fu[..., 0] = a1
    fu[..., 1] = a2
    fu = np.ascontiguousarray(fu, dtype=np.float64)
    if mode != Mode.HJI:
        # the fixed-law modes keep the first-order step (kernels.hjb_update): no Jacobian; the
        # update runs at every estimate, so it is not computed for nothing
        return fu, np.zeros((1, 1, 2, 2))
    step = 1e-4 * max(1.0, abs(grid.lo1), abs(grid.lo2), abs(grid.hi1), abs(grid.hi2))
    ja = np.empty(a1.shape + (2, 2))
    for col, (e1, e2) in enumerate(((step, 0.0), (0.0, step))):
        p1, p2 = dyn.u_part(c1 + e1, c2 + e2, u)
        m1, m2 = dyn.u_part(c1 - e1, c2 - e2, u)
        ja[..., 0, col] = (np.asarray(p1) - m1) / (2.0 * step)
        ja[..., 1, col] = (np.asarray(p2) - m2) / (2.0 * step)
    if np.allclose(ja, ja[:1], rtol=0.0, atol=1e-9):
        ja = ja[:1]
    return fu, np.ascontiguousarray(ja, dtype=np.float64)


def law_tables(game: GameParams, grid: Grid, u_node: np.ndarray,
               controls: Controls = Controls()) -> tuple[np.ndarray, np.ndarray]:
    """The fixed-law HJB's u-part tables (fu, ja) for the pursuer law u_node: they do not depend
    on the evader's speed, so a caller repeating solve_hjb for new ve computes them once
    (solve_hjb's u_tables)."""
    u = np.ascontiguousarray(u_node.reshape(-1), dtype=np.float64)[:, None]
    return _u_tables(_chauffeur(game, controls), grid, Mode.HJB_REACH, u)


def disc_table(discs) -> np.ndarray:
    """Rows (c1, c2, radius, kind) of exact target (Kind.TARGET) / avoid (Kind.AVOID) discs."""
    if discs is None or len(discs) == 0:
        return K.NO_DISCS
    t = np.array([[float(c1), float(c2), float(rad), int(kind)] for c1, c2, rad, kind in discs])
    if np.any(t[:, 2] <= 0) or np.any((t[:, 3] != Kind.TARGET) & (t[:, 3] != Kind.AVOID)):
        raise InvalidParameter("discs need a positive radius and kind TARGET or AVOID")
    return np.ascontiguousarray(t)


def solve(dyn: GridDynamics, grid: Grid, kind: np.ndarray, settings: SolverSettings,
          u_node: np.ndarray | None = None, discs=(), start: ValueFunction | None = None,
          u_tables: tuple[np.ndarray, np.ndarray] | None = None,
          fixed: np.ndarray | None = None) -> ValueFunction:
    """The value of any 2-D system `dyn` (dynamics.base) on `grid`.

    kind: (n, n) node kinds (settings.Kind: FREE, TARGET, AVOID); u_node: the fixed first-player
    value per node for the HJB modes (None: 0, e.g. a pure drift). Mode.HJI plays u over
    dyn.u_set against d over dyn.d_set. discs: (c1, c2, radius, Kind.TARGET | Kind.AVOID)
    tuples held exactly (kernels.candidate); their nodes should carry the same kind.

    start: a warm start for the fmsl, an earlier solution on the same grid whose z is a lower
    bound of this problem's (kernels.fmsl_from); the result equals the cold one within the
    tolerance. If the sweeps see a value fall (start not a lower bound) it solves cold.
    u_tables: (fu, ja) of u_node (`law_tables`) computed once by a caller that repeats a problem.
    fixed: (n, n) z = exp(-lam V) held at the nodes of kind Kind.FIXED (read only there).
    """
    n1, n2 = grid.n1, grid.n2
    if kind.shape != (n1, n2):
        raise InvalidParameter(f"kind must have shape {(n1, n2)}")
    if u_node is not None:
        if settings.mode == Mode.HJI:
            raise InvalidParameter("u_node is for the fixed-law modes, not the HJI")
        if u_node.shape != (n1, n2):
            raise InvalidParameter(f"u_node must have shape {(n1, n2)}")
        u_node = np.ascontiguousarray(u_node.reshape(-1), dtype=np.float64)
    h, fu, ja, ev, scale = _tables(dyn, grid, settings.mode, u_node, u_tables)
    dt = disc_table(discs)
    lam = settings.lam
    eps = settings.tolerance
    prm = K.KernelParams(int(settings.mode), int(settings.edge), lam, float(settings.far_slope),
                         settings.z_cap, float(eps), int(settings.max_sweeps), int(FOOT_TABLES),
                         int(settings.interp))
    kind_flat = np.ascontiguousarray(kind.reshape(-1), dtype=np.int8)
    if fixed is None:
        if (kind_flat == Kind.FIXED).any():
            raise InvalidParameter("nodes of kind FIXED need their values (fixed=)")
        z_fix = np.zeros(0)
    else:
        if fixed.shape != (n1, n2):
            raise InvalidParameter(f"fixed must have shape {(n1, n2)}")
        z_fix = np.ascontiguousarray(fixed.reshape(-1), dtype=np.float64)
    t0 = time.perf_counter()
    touched = None
    warm = False
    falls = 0
    if settings.method == "fmsl":
        ok = False
        if start is not None and start.touched is not None and start.grid == grid:
            z, touched, pops, ok, falls = K.fmsl_from(start.z, start.touched, kind_flat, n1, n2,
                                                      grid.lo1, grid.lo2, grid.dx, h, fu, ja, ev,
                                                      scale, dt, prm, WARM_MAX_FALLS)
            warm = bool(ok)
            falls = int(falls) if warm else 0
        if not ok:
            z, touched, pops, ok = K.fmsl(kind_flat, z_fix, n1, n2, grid.lo1, grid.lo2,
                                          grid.dx, h, fu, ja, ev, scale, dt, prm)
        nodes, iters = int(touched.sum()), int(pops)
    else:
        z, sweeps, ok = K.value_iteration(kind_flat, z_fix, n1, n2, grid.lo1, grid.lo2,
                                           grid.dx, h, fu, ja, ev, scale, dt, prm)
        nodes, iters = n1 * n2, int(sweeps)
    seconds = time.perf_counter() - t0
    if not ok:
        raise SolverError(f"{settings.method} did not converge within its bound ({iters} steps)")
    V = _z_to_v(z, lam, (n1, n2))
    V[V > settings.horizon] = np.inf
    return ValueFunction(grid, V, nodes, iters, settings.method, seconds, settings.horizon, lam,
                         z, touched, warm, falls, interp=int(settings.interp))


def _z_to_v(z: np.ndarray, lam: float, shape: tuple[int, int]) -> np.ndarray:
    with np.errstate(divide="ignore"):
        V = np.where(z > 0.0, -np.log(np.maximum(z, 1e-300)) / lam, np.inf)
    return V.reshape(shape)


def _chauffeur(game: GameParams, controls: Controls, headings: np.ndarray | None = None,
               pursuer_moves: bool = True) -> Chauffeur:
    d = None if headings is None else tuple(np.asarray(headings, dtype=float).tolist())
    vp = game.vp if pursuer_moves else 0.0  # 0: the evader alone in absolute coordinates
    return _chauffeur_cached(float(vp), float(game.ve), float(game.r), controls, d)


@lru_cache(maxsize=64)
def _chauffeur_cached(vp: float, ve: float, r: float, controls: Controls,
                      headings: tuple[float, ...] | None) -> Chauffeur:
    return Chauffeur(vp, ve, r, tuple(controls.u), tuple(controls.d) if headings is None
                     else headings)


def solve_hji(game: GameParams, grid: Grid, controls: Controls = Controls(),
              method: str = "fmsl", horizon: float | None = None, eps: float | None = None,
              max_sweeps: int = 20000, interp: Interp = Interp.BILINEAR) -> ValueFunction:
    """V* of the time-optimal game (Eq. 5.4-5.6) in the upper form min_u max_d of its discrete
    Eq. 2.38/2.39 (kernels.hji_update says why not the printed max_d min_u). The capture disc
    |x| <= l is held exactly (kernels.candidate), its nodes are the target nodes.

    Needs vp > ve: the box edge extrapolates V with the far-field slope 1/(vp - ve). interp:
    the foot interpolation (settings.Interp)."""
    if not game.vp > game.ve:
        raise InvalidParameter(
            f"the HJI needs vp > ve (far-field slope 1/(vp - ve)); got vp={game.vp}, ve={game.ve}")
    kind = np.where(target_mask(game, grid), Kind.TARGET, Kind.FREE).astype(np.int8)
    h = default_horizon(game, grid) if horizon is None else horizon
    far_slope = 1.0 / (game.vp - game.ve) if game.vp > game.ve else 0.0
    settings = SolverSettings(Mode.HJI, Edge.FARFIELD, h, LAM_SCALE, REACH_FACTOR, far_slope,
                              method, eps, max_sweeps, interp)
    return solve(_chauffeur(game, controls), grid, kind, settings,
                 discs=((0.0, 0.0, game.l, Kind.TARGET),))


def solve_hjb(game: GameParams, grid: Grid, target: np.ndarray, u_node: np.ndarray,
              avoid: np.ndarray | None = None, evader_reaches: bool = True,
              controls: Controls = Controls(), method: str = "fmsl",
              horizon: float | None = None, eps: float | None = None,
              max_sweeps: int = 20000, headings: np.ndarray | None = None,
              pursuer_moves: bool = True, start: ValueFunction | None = None,
              u_tables: tuple[np.ndarray, np.ndarray] | None = None) -> ValueFunction:
    """Time for the evader to reach `target` against the fixed pursuer law `u_node` (Prop. 3/4).

    `headings` replaces the uniform evader headings of `controls` (a restricted set D, Def. 6);
    pursuer_moves=False drops f_P: the evader's own time-optimal problem in absolute
    coordinates (Eq. 7.8).

    evader_reaches=True: the evader steers into the target as fast as it can (Eq. 5.32, V < inf
    where it can force entry); False: it keeps out of it as long as it can (Eq. 5.33, V = inf
    where it can stay out forever: the set is invariant). `avoid` nodes are absorbing (the game
    ended there, e.g. sigma_0 = capture).

    start: a warm start whose z is a lower bound of this problem's; u_tables: `law_tables` of
    u_node (see `solve`).
    """
    n = grid.n
    if target.shape != (n, n) or u_node.shape != (n, n):
        raise InvalidParameter(f"target and u_node must have shape {(n, n)}")
    if not target.any():
        raise InvalidParameter("the target set of the HJB problem is empty")
    kind = np.where(target, Kind.TARGET, Kind.FREE).astype(np.int8)
    if avoid is not None:
        kind[avoid & ~target] = Kind.AVOID
    h = hjb_horizon(game, grid) if horizon is None else horizon
    mode = Mode.HJB_REACH if evader_reaches else Mode.HJB_AVOID
    edge = Edge.ABSORB if evader_reaches else Edge.TARGET
    settings = SolverSettings(mode, edge, h, hjb_lam_scale(grid), HJB_REACH_FACTOR, 0.0, method,
                              eps, max_sweeps)
    return solve(_chauffeur(game, controls, headings, pursuer_moves), grid, kind, settings,
                 u_node, start=start, u_tables=u_tables)
