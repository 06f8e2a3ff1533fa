"""Value functions of the game: the full HJI (Eq. 5.4 / 2.38) and the HJB problems of Prop. 3/4.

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

import numpy as np

from . import kernels as K
from .errors import InvalidParameter, SolverError
from .game import Game
from .grid import Controls, Grid

METHODS = ("fmsl", "classic")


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

    @property
    def finite(self) -> np.ndarray:
        return np.isfinite(self.V)


# Stopping tolerances (seconds): fmsl stops re-computing a node once no neighbour moved by more
# than eps; classic stops when the L2 norm of the whole-grid change (Eq. 2.29) is below eps.
# lam * horizon of the HJI: small, so V* stays sharp where the evader escapes (Isaacs' condition
# tests) and close to linear interpolation in V (V(0, 5) -> 4.25 s as the grid refines).
LAM_SCALE = 0.15
REACH_FACTOR = 10.0  # nodes are propagated while V < REACH_FACTOR * horizon
# The fixed-law HJB (the sigma_2 update) trades two errors with lam: too small and the reach set
# shrinks at its border (the evader re-enters sigma_2 from sigma_1 and the switched law cycles:
# no capture from (2, 0)); too large and it smears (sigma_2 covers the grid). Calibrated by
# capture from x0 = (2, 0) at grids 51, 101, 201 (tests/bench/bench_lambda.py):
# lam * horizon = 1.5 * sqrt(0.4 / dx).
HJB_REACH_FACTOR = 1.3


def hjb_lam_scale(grid: Grid) -> float:
    return 1.5 * math.sqrt(0.4 / grid.dx)
DEFAULT_EPS = {"fmsl": 1e-4, "classic": 1e-6}


def default_horizon(game: Game, grid: Grid) -> float:
    """Longest time-to-reach kept finite: three box diagonals at the closing speed."""
    diag = 2.0 * math.sqrt(2.0) * grid.bound
    closing = game.vp - game.ve if game.vp > game.ve else game.vp
    return 3.0 * diag / closing + 2.0 * math.pi * game.r / game.vp


def hjb_horizon(game: Game, grid: Grid) -> float:
    """Horizon of the fixed-law problems: three box diagonals at the pursuer's speed. The
    evader's way into (or out of) a partition is a local manoeuvre; unlike the HJI's capture
    time it does not grow without bound as ve -> vp (with the closing speed here the update at
    ve_hat = 0.99 vp took 212 ms at grid 51)."""
    diag = 2.0 * math.sqrt(2.0) * grid.bound
    return 3.0 * diag / game.vp + 2.0 * math.pi * game.r / game.vp


def target_mask(game: Game, grid: Grid) -> np.ndarray:
    """Nodes of the capture set T = {|x| <= l} (Eq. 6.8)."""
    X1, X2 = grid.mesh()
    mask = X1 * X1 + X2 * X2 <= game.l * game.l + 1e-12
    if not mask.any():
        raise InvalidParameter(
            f"capture radius l={game.l} holds no grid node (dx={grid.dx:.3g}); refine the grid"
        )
    return mask


def _z_to_v(z: np.ndarray, lam: float, n: int) -> np.ndarray:
    with np.errstate(divide="ignore"):
        V = np.where(z > 0.0, -np.log(np.maximum(z, 1e-300)) / lam, np.inf)
    return V.reshape(n, n)


def _run(mode: int, kind: np.ndarray, game: Game, grid: Grid, controls: Controls,
         u_node: np.ndarray, edge: int, horizon: float, method: str,
         eps: float | None, max_sweeps: int, lam_scale: float,
         reach_factor: float = 1.0, headings: np.ndarray | None = None,
         pursuer_moves: bool = True) -> ValueFunction:
    if method not in METHODS:
        raise InvalidParameter(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if not (math.isfinite(horizon) and horizon > 0):
        raise InvalidParameter(f"horizon must be a positive finite time, got {horizon!r}")
    n = grid.n
    lam = lam_scale / horizon
    d = controls.d if headings is None else np.asarray(headings, dtype=float)
    sd, cd = np.sin(d), np.cos(d)
    vp = game.vp if pursuer_moves else 0.0  # 0: the evader alone in absolute coordinates
    far_slope = 1.0 / (game.vp - game.ve) if game.vp > game.ve else 0.0
    z_cap = math.exp(-lam * horizon * reach_factor)
    lo = -grid.bound
    kind_flat = np.ascontiguousarray(kind.reshape(-1), dtype=np.int8)
    u_flat = np.ascontiguousarray(u_node.reshape(-1), dtype=np.float64)
    if eps is None:
        eps = DEFAULT_EPS[method]
    t0 = time.perf_counter()
    if method == "fmsl":
        z, touched, pops, ok = K.fmsl(
            mode, kind_flat, n, lo, grid.dx, vp, game.ve, game.r, controls.u, u_flat,
            sd, cd, lam, edge, far_slope, z_cap, eps, max_sweeps)
        nodes, iters = int(touched.sum()), int(pops)
    else:
        z, sweeps, ok = K.value_iteration(
            mode, kind_flat, n, lo, grid.dx, vp, game.ve, game.r, controls.u, u_flat,
            sd, cd, lam, edge, far_slope, z_cap, eps, max_sweeps)
        nodes, iters = n * n, int(sweeps)
    seconds = time.perf_counter() - t0
    if not ok:
        raise SolverError(f"{method} did not converge within its bound ({iters} steps)")
    V = _z_to_v(z, lam, n)
    V[V > horizon] = np.inf
    return ValueFunction(grid, V, nodes, iters, method, seconds, horizon, lam, z)


def solve_hji(game: Game, grid: Grid, controls: Controls = Controls(), method: str = "fmsl",
              horizon: float | None = None, eps: float | None = None,
              max_sweeps: int = 20000) -> ValueFunction:
    """V* of the time-optimal game (Eq. 5.4-5.6, discrete form Eq. 2.38/2.39: max_d min_u)."""
    kind = np.where(target_mask(game, grid), K.TARGET, K.FREE).astype(np.int8)
    h = default_horizon(game, grid) if horizon is None else horizon
    return _run(0, kind, game, grid, controls, np.zeros(grid.n * grid.n), K.EDGE_FARFIELD, h,
                method, eps, max_sweeps, LAM_SCALE, REACH_FACTOR)


def solve_hjb(game: Game, grid: Grid, target: np.ndarray, u_node: np.ndarray,
              avoid: np.ndarray | None = None, evader_reaches: bool = True,
              controls: Controls = Controls(), method: str = "fmsl",
              horizon: float | None = None, eps: float | None = None,
              max_sweeps: int = 20000, headings: np.ndarray | None = None,
              pursuer_moves: bool = True) -> ValueFunction:
    """Time for the evader to reach `target` against the fixed pursuer law `u_node` (Prop. 3/4).

    `headings` replaces the uniform evader headings of `controls` (a restricted set D, Def. 6);
    pursuer_moves=False drops f_P: the evader's own time-optimal problem in absolute
    coordinates (Eq. 7.8).

    evader_reaches=True: the evader steers into the target as fast as it can (Eq. 5.32, V < inf
    where it can force entry); False: it keeps out of it as long as it can (Eq. 5.33, V = inf
    where it can stay out forever: the set is invariant). `avoid` nodes are absorbing (the game
    ended there, e.g. sigma_0 = capture).
    """
    n = grid.n
    if target.shape != (n, n) or u_node.shape != (n, n):
        raise InvalidParameter(f"target and u_node must have shape {(n, n)}")
    if not target.any():
        raise InvalidParameter("the target set of the HJB problem is empty")
    kind = np.where(target, K.TARGET, K.FREE).astype(np.int8)
    if avoid is not None:
        kind[avoid & ~target] = K.AVOID
    h = hjb_horizon(game, grid) if horizon is None else horizon
    mode = 1 if evader_reaches else 2
    edge = K.EDGE_ABSORB if evader_reaches else K.EDGE_TARGET
    return _run(mode, kind, game, grid, controls, u_node, edge, h, method, eps,
                max_sweeps, hjb_lam_scale(grid), HJB_REACH_FACTOR, headings, pursuer_moves)
