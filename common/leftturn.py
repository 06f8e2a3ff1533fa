"""Ch. 7's collision-avoidance value by partitions (Prop. 5, Eq. 7.17-7.20).

The evader (the car avoiding the collision) tries to reach T_E, the pursuer's turn discs, which
the pursuer cannot enter while turning; T_P, the ball of radius l around the pursuer, is the
collision and is absorbing; the pursuer plays its worst-case law u = sgn(z1) (turn towards the
evader, [64]). This is the fixed-law HJB problem the partition solver already handles.
"""

from __future__ import annotations

import numpy as np

from .game import Game
from .grid import Controls, Grid
from .solvers import ValueFunction, solve_hjb


def turn_discs(game: Game, grid: Grid) -> np.ndarray:
    X1, X2 = grid.mesh()
    r = game.r
    return ((X1 - r) ** 2 + X2 ** 2 < r * r) | ((X1 + r) ** 2 + X2 ** 2 < r * r)


def collision_ball(game: Game, grid: Grid) -> np.ndarray:
    X1, X2 = grid.mesh()
    return X1 ** 2 + X2 ** 2 <= game.l ** 2


def v_minus_hc(game: Game, grid: Grid, controls: Controls = Controls()) -> ValueFunction:
    """V_-hc of Prop. 5: time for the evader to reach T_E against u = sgn(z1), inf where it
    cannot (Eq. 7.18: 0 on T_E, inf on T_P)."""
    X1, _ = grid.mesh()
    t_p = collision_ball(game, grid)
    t_e = turn_discs(game, grid) & ~t_p
    u = np.sign(X1).astype(float)
    return solve_hjb(game, grid, t_e, u, avoid=t_p, evader_reaches=True, controls=controls)
