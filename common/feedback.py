"""Feedback laws at a continuous state: the switched law and the laws derived from V*.

The gradient forms of Eq. 6.20 / 5.3 are evaluated in their semi-Lagrangian form,
d = argmax_d min_u V*(x + h f(x, u, d)): the same one-step look-ahead the solver used, robust
where V* jumps (the barrier) or is infinite (values are compared through z = exp(-lam V)).
"""

from __future__ import annotations

import math

import numpy as np

from . import kernels as K
from .game import Game
from .grid import Controls
from .laws import apply_law
from .partition import SIGMA0, Partition
from .solvers import ValueFunction


def switched_u(x: np.ndarray, partition: Partition, game: Game, controls: Controls) -> float:
    """M(x) = m^T I (Eq. 5.12 / 6.4): the law of the partition holding x, applied at x."""
    k = partition.label_at(x)
    if k == SIGMA0:
        return 0.0
    return apply_law(partition.laws[k - 1], x, controls.u, game.vp, game.r, partition.lookahead)


def _z_at(vf: ValueFunction, p1: float, p2: float, far_slope: float) -> float:
    g = vf.grid
    return float(K.interp_z_at(vf.z, g.n, -g.bound, g.dx, p1, p2, K.EDGE_FARFIELD, vf.lam,
                               far_slope))


def _step(x: np.ndarray, game: Game, vf: ValueFunction) -> float:
    a = max(game.vp * abs(x[1]) / game.r + game.ve, game.vp * abs(x[0]) / game.r + game.vp + game.ve)
    return vf.grid.dx / a


def evader_heading(x: np.ndarray, vf: ValueFunction, game: Game, controls: Controls) -> float:
    """The evader's worst-case heading from V* (Eq. 6.20): maximise the time to capture assuming
    the pursuer answers with its best u."""
    h = _step(x, game, vf)
    far = 1.0 / (game.vp - game.ve) if game.vp > game.ve else 0.0
    best_d, best_z = 0.0, math.inf
    for d in controls.d:
        worst = 0.0  # pursuer maximises z
        for u in controls.u:
            w = game.vp * u / game.r
            p1 = x[0] + h * (-w * x[1] + game.ve * math.sin(d))
            p2 = x[1] + h * (w * x[0] - game.vp + game.ve * math.cos(d))
            worst = max(worst, _z_at(vf, p1, p2, far))
        if worst < best_z - 1e-15:
            best_z, best_d = worst, float(d)
    if best_z <= 0.0 or not np.isfinite(best_z):
        # V* is infinite around x: the evader already escapes; run straight away from the pursuer
        return math.atan2(x[0], x[1])
    return best_d


def pursuer_optimal_u(x: np.ndarray, vf: ValueFunction, game: Game, controls: Controls) -> float:
    """Case (i) of Sec. 6.5.2: the pursuer's u from V* (Eq. 5.3), min_u max_d in SL form."""
    h = _step(x, game, vf)
    far = 1.0 / (game.vp - game.ve) if game.vp > game.ve else 0.0
    best_u, best_z = 0.0, -1.0
    for u in controls.u:
        w = game.vp * u / game.r
        worst = math.inf
        for d in controls.d:
            p1 = x[0] + h * (-w * x[1] + game.ve * math.sin(d))
            p2 = x[1] + h * (w * x[0] - game.vp + game.ve * math.cos(d))
            worst = min(worst, _z_at(vf, p1, p2, far))
        if worst > best_z + 1e-15:
            best_z, best_u = worst, float(u)
    return best_u
