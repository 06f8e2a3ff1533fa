"""Feedback laws at a continuous state: the switched law and the laws derived from V*.

The gradient forms of Eq. 6.20 / 5.3 are evaluated in their semi-Lagrangian form,
d = argmax_d min_u V*(x + h f(x, u, d)): the same one-step look-ahead the solver used, robust
where V* jumps (the barrier) or is infinite (values are compared through z = exp(-lam V)).
"""

from __future__ import annotations

import math

import numpy as np

from ..grid import Controls
from ..hj import kernels as K
from ..hj.nested import NestedValue, value_at
from ..hj.settings import Kind
from ..hj.solvers import ValueFunction, disc_table
from .game import Game
from .laws import apply_law
from .partition import SIGMA0, Partition


def switched_u(x: np.ndarray, partition: Partition, game: Game, controls: Controls) -> float:
    """M(x) = m^T I (Eq. 5.12 / 6.4): the law of the partition holding x, applied at x."""
    k = partition.label_at(x)
    if k == SIGMA0:
        return 0.0
    return apply_law(partition.laws[k - 1], x, controls.u, game.vp, game.r, partition.lookahead)


def _foot_z(x: np.ndarray, vstar: ValueFunction | NestedValue, game: Game,
            controls: Controls) -> np.ndarray:
    """z = exp(-lam V*) one step ahead for every (u, d), shape (n_u, n_d): the solver's own
    candidates (kernels.candidates_at: its step, second-order foot, exact capture disc and
    far-field edge), so the laws play the operator V* is the fixed point of -- on the grid of
    a nested V* that answers at x (NestedValue.pick: the finer V* near the capture disc,
    nested.solve_hji_refined), with its step of one cell of that grid."""
    dyn = game.dynamics(controls)
    bound = (vstar.coarse if isinstance(vstar, NestedValue) else vstar).grid.bound
    vf = value_at(vstar, x)
    g = vf.grid
    x1 = np.array([[float(x[0])]])
    x2 = np.array([[float(x[1])]])
    u = dyn.u_set[None, :]
    a1, a2 = dyn.u_part(x1, x2, u)
    fu = np.empty((u.shape[1], 2))
    fu[:, 0] = np.broadcast_to(a1, u.shape)[0]
    fu[:, 1] = np.broadcast_to(a2, u.shape)[0]
    ja = _jacobian(dyn, x1, x2, u, bound)
    ev, scale = dyn.d_part(x1.reshape(-1), x2.reshape(-1))
    far = 1.0 / (game.vp - game.ve) if game.vp > game.ve else 0.0
    return K.candidates_at(float(x[0]), float(x[1]), vf.z, g.n1, g.n2, g.lo1, g.lo2, g.dx, fu, ja,
                           np.ascontiguousarray(ev[0], dtype=np.float64), float(scale),
                           disc_table(((0.0, 0.0, game.l, Kind.TARGET),)), vf.lam,
                           K.EDGE_FARFIELD, far, vf.interp)  # as the solve read z


def _jacobian(dyn, x1: np.ndarray, x2: np.ndarray, u: np.ndarray, bound: float) -> np.ndarray:
    """da/dx at one state for every u, shape (n_u, 2, 2), by the solver's central differences."""
    step = 1e-4 * max(1.0, bound)
    ja = np.empty((u.shape[1], 2, 2))
    for col, (e1, e2) in enumerate(((step, 0.0), (0.0, step))):
        p1, p2 = dyn.u_part(x1 + e1, x2 + e2, u)
        m1, m2 = dyn.u_part(x1 - e1, x2 - e2, u)
        ja[:, 0, col] = np.broadcast_to((np.asarray(p1) - m1) / (2.0 * step), u.shape)[0]
        ja[:, 1, col] = np.broadcast_to((np.asarray(p2) - m2) / (2.0 * step), u.shape)[0]
    return ja


def evader_heading(x: np.ndarray, vf: ValueFunction | NestedValue, game: Game,
                   controls: Controls) -> float:
    """The evader's worst-case heading from V* (Eq. 6.20): maximise the time to capture assuming
    the pursuer answers with its best u."""
    worst = _foot_z(x, vf, game, controls).max(axis=0)  # the pursuer maximises z
    best_d, best_z = 0.0, math.inf
    for d, zd in zip(controls.d, worst):
        if zd < best_z - 1e-15:
            best_z, best_d = zd, float(d)
    if best_z <= 0.0 or not np.isfinite(best_z):
        # V* is infinite around x: the evader already escapes; run straight away from the pursuer
        return math.atan2(x[0], x[1])
    return best_d


def pursuer_optimal_u(x: np.ndarray, vf: ValueFunction | NestedValue, game: Game,
                      controls: Controls) -> float:
    """Case (i) of Sec. 6.5.2: the pursuer's u from V* (Eq. 5.3), min_u max_d in SL form."""
    worst = _foot_z(x, vf, game, controls).min(axis=1)  # the evader minimises z
    best_u, best_z = 0.0, -1.0
    for u, zu in zip(controls.u, worst):
        if zu > best_z + 1e-15:
            best_z, best_u = zu, float(u)
    return best_u
