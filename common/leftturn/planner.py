"""The evader's receding-horizon path generator (Sec. 7.3.3, Eq. 7.40-7.42).

Candidate turn-command sequences d(.) (piecewise constant, `segments` pieces over the horizon,
levels in [-1, 1]) are rolled out with the evader's car dynamics (Eq. 7.24) and the pursuer's
predicted motion (Eq. 7.2 under its assumed u); each is scored by

    cost = w1 V_-hc(z(t_f)) + w2 mean_t row2(t)
           + w3 mean_t [e^{(x2 - zeta1) gamma} + e^{(zeta2 - x2) gamma}]

(Eq. 7.41). row2 = "printed" (default) is the second row as printed: v_e sin(x3) dV_-hc/dx1 +
v_e cos(x3) dV_-hc/dx2, the rate of V_-hc along the evader's own velocity, the gradient taken in
absolute coordinates (grad_x V = R(y3)^T grad_z V, z = R(y3)(x - y), Eq. 7.4) by central
differences of the interpolated V_-hc, averaged over the rollout's t in [t0, tf]. row2 =
"difference" is the earlier (V(tf) - V(t0)) / (tf - t0), the mean total rate, which the
first row already weighs (kept for the comparison in the README). The cheapest becomes the
path S(s) of Eq. 7.42. The lane term is printed as e^{(x2 + zeta1) gamma} +
e^{(-x2 + zeta2) gamma}; with zeta1 = 1.1, zeta2 = 0.1, gamma = 6 and the evader's lane
x2 in [0, 1.07] (Sec. 7.4) only the signs used here keep it in the lane, so the first sign
is taken as a misprint. V_-hc = inf (the evader cannot reach T_E) is scored as `big`.

Added to Eq. 7.41 (`clearance`, None to drop it): a candidate whose rollout comes within
l + clearance of the pursuer's predicted path (its broadcast pose and u) is scored `big`. V_-hc
is a worst-case value -- entering T_E at its rim counts as reached -- and with the printed cost
alone the evader entered T_E on the rim of the disc the pursuer was about to sweep and collided
(Monte Carlo of Fig. 7.8 in the README, with and without it).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from ..dynamics.car import Car
from ..pursuit.game import Game, Pose
from ..hj.solvers import ValueFunction
from ..interp import bilinear_points
from .params import ROW2_FORMS
from .tracking import Path, rollout


@dataclass(frozen=True)
class PlannerConfig:
    horizon_s: float = 30.0
    segments: int = 3
    levels: tuple = (-1.0, -0.5, 0.0, 0.5, 1.0)
    w: tuple = (1.0, 10.0, 1.0)
    zeta1: float = 1.1
    zeta2: float = 0.1
    gamma: float = 6.0
    steps: int = 30
    big: float = 1e4
    clearance: float | None = 0.15  # m beyond l: closer predicted passes are scored `big`
    row2: str = ROW2_FORMS[0]  # Eq. 7.41's second row: one of ROW2_FORMS (module doc)
    grad_h: float = 0.05  # m, the central-difference step of row2 = "printed"

    def __post_init__(self) -> None:
        if self.row2 not in ROW2_FORMS:
            raise ValueError(f"row2 {self.row2!r}: one of {', '.join(ROW2_FORMS)}")


@dataclass(frozen=True)
class Plan:
    d_seq: np.ndarray
    path: Path
    cost: float
    v_final: float


def _v_at(vf: ValueFunction, z: np.ndarray, big: float) -> np.ndarray:
    """V_-hc at reduced states z (..., 2) by bilinear interpolation (common/interp), inf read
    as `big`; 0 outside the grid (far from the pursuer: nothing to avoid)."""
    g = vf.grid
    V = np.minimum(np.where(np.isfinite(vf.V), vf.V, big), big)
    v = bilinear_points(V, -g.bound, -g.bound, g.dx, g.dx, z[..., 0], z[..., 1],
                        hi1=g.bound, hi2=g.bound)
    inside = (np.abs(z) <= g.bound).all(axis=-1)
    return np.where(inside, v, 0.0)


def eq_7_41_row2(vf: ValueFunction, z: np.ndarray, c: np.ndarray, s: np.ndarray,
                 x3: np.ndarray, ve: float, h: float, big: float) -> np.ndarray:
    """Eq. 7.41's second row as printed at each rollout point: v_e sin(x3) dV/dx1 +
    v_e cos(x3) dV/dx2 with V = V_-hc(z), z = R(y3)(x - y), R = [[c, -s], [s, c]] (Eq. 7.4),
    so grad_x V = R^T grad_z V; grad_z V by central differences of step h."""
    g1 = (_v_at(vf, z + [h, 0.0], big) - _v_at(vf, z - [h, 0.0], big)) / (2 * h)
    g2 = (_v_at(vf, z + [0.0, h], big) - _v_at(vf, z - [0.0, h], big)) / (2 * h)
    gx1, gx2 = g1 * c + g2 * s, -g1 * s + g2 * c
    return ve * (np.sin(x3) * gx1 + np.cos(x3) * gx2)


def plan_path(x0: np.ndarray, pursuer: Pose | None, u_pursuer: float,
              vf: ValueFunction | None, game: Game, re: float,
              cfg: PlannerConfig = PlannerConfig()) -> Plan:
    """x0 = (x1, x2, x3) evader pose; game carries vp, ve, r = r_p, l of the reduced model.
    pursuer or vf None: no pursuer to avoid, only the lane term counts. All candidates are
    rolled out together; the pursuer's predicted path is the same for all."""
    dt = cfg.horizon_s / cfg.steps
    seqs = np.array(list(itertools.product(cfg.levels, repeat=cfg.segments)))
    d = np.repeat(seqs, cfg.steps // cfg.segments, axis=1)
    traj = rollout(x0, d, game.ve, re, dt, substeps=2)  # (K, 2 steps + 1, 3)
    ev = traj[:, ::2, :2]  # one point per step
    vs = np.zeros(ev.shape[:2])
    near = np.zeros(len(seqs), dtype=bool)
    if pursuer is not None:
        y0 = np.array([pursuer.y1, pursuer.y2, pursuer.y3])
        u = np.full((1, ev.shape[1] - 1), float(u_pursuer))
        py = Car(game.vp, game.r).rollout(y0, u, dt, 1)[0]  # Eq. 7.2, the car's form
        y = py[:, :2]
        c, s = np.cos(py[:, 2]), np.sin(py[:, 2])
        dx1, dx2 = ev[..., 0] - y[:, 0], ev[..., 1] - y[:, 1]
        z = np.stack([dx1 * c - dx2 * s, dx1 * s + dx2 * c], axis=-1)  # to_reduced, Eq. 7.4
        if cfg.clearance is not None:
            near = np.hypot(dx1, dx2).min(axis=1) < game.l + cfg.clearance
        if vf is not None:
            vs = _v_at(vf, z, cfg.big)
            if cfg.row2 == "printed":
                vel_rate = eq_7_41_row2(vf, z, c, s, traj[:, ::2, 2], game.ve, cfg.grad_h,
                                        cfg.big)
    x2 = ev[..., 1]
    lane = np.exp((x2 - cfg.zeta1) * cfg.gamma) + np.exp((cfg.zeta2 - x2) * cfg.gamma)
    if cfg.row2 == "printed" and pursuer is not None and vf is not None:
        rate = vel_rate.mean(axis=1)  # Eq. 7.41, row 2 as printed, over t in [t0, tf]
    else:
        rate = (vs[:, -1] - vs[:, 0]) / (vs.shape[1] - 1) / dt  # mean of the differences
    cost = (cfg.w[0] * vs[:, -1] + cfg.w[1] * rate + cfg.w[2] * lane.mean(axis=1)
            + cfg.big * near)
    k = int(np.argmin(cost))
    path = Path(traj[k, :, :2].copy(), traj[k, :, 2].copy())
    return Plan(seqs[k].astype(float), path, float(cost[k]), float(vs[k, -1]))
