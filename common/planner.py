"""The evader's receding-horizon path generator (Sec. 7.3.3, Eq. 7.40-7.42).

Candidate turn-command sequences d(.) (piecewise constant, `segments` pieces over the horizon,
levels in [-1, 1]) are rolled out with the evader's car dynamics (Eq. 7.24) and the pursuer's
predicted motion (Eq. 7.2 under its assumed u); each is scored by

    cost = w1 V_-hc(z(t_f)) + w2 mean_t dV_-hc/dt + w3 mean_t [e^{(x2 - zeta1) gamma} + e^{(zeta2 - x2) gamma}]

(Eq. 7.41) and the cheapest becomes the path S(s) of Eq. 7.42. The lane term is printed as
e^{(x2 + zeta1) gamma} + e^{(-x2 + zeta2) gamma}; with zeta1 = 1.1, zeta2 = 0.1, gamma = 6 and the
evader's lane x2 in [0, 1.07] (Sec. 7.4) only the signs used here keep it in the lane, so the
first sign is taken as a misprint. V_-hc = inf (the evader cannot reach T_E) is scored as `big`.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from .game import Game, Pose, pursuer_step, to_reduced
from .solvers import ValueFunction
from .tracking import Path, integrate_path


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


@dataclass(frozen=True)
class Plan:
    d_seq: np.ndarray
    path: Path
    cost: float
    v_final: float


def _v_at(vf: ValueFunction | None, z: np.ndarray, big: float) -> float:
    if vf is None:
        return 0.0  # no pursuer to avoid (after t*, Prop. 6): only the lane term counts
    g = vf.grid
    if not g.contains(z):
        return 0.0  # far from the pursuer: nothing to avoid
    v = g.interpolate(np.where(np.isfinite(vf.V), vf.V, big), z)
    return min(v, big)


def plan_path(x0: np.ndarray, pursuer: Pose, u_pursuer: float, vf: ValueFunction | None,
              game: Game, re: float, cfg: PlannerConfig = PlannerConfig()) -> Plan:
    """x0 = (x1, x2, x3) evader pose; game carries vp, ve, r = r_p, l of the reduced model."""
    best = None
    dt = cfg.horizon_s / cfg.steps
    for seq in itertools.product(cfg.levels, repeat=cfg.segments):
        d_seq = np.repeat(np.array(seq), cfg.steps // cfg.segments)
        path = integrate_path(np.asarray(x0, float), d_seq, game.ve, re, dt, substeps=2)
        ev = path.xy[::2]  # one point per step
        pose = pursuer
        vs, lane = [], []
        for k in range(len(ev)):
            z = to_reduced(ev[k], pose)
            vs.append(_v_at(vf, z, cfg.big))
            x2 = ev[k][1]
            lane.append(np.exp((x2 - cfg.zeta1) * cfg.gamma) + np.exp((cfg.zeta2 - x2) * cfg.gamma))
            pose = pursuer_step(game, pose, u_pursuer, dt)
        vs = np.array(vs)
        rate = float(np.mean(np.diff(vs))) / dt if len(vs) > 1 else 0.0
        cost = cfg.w[0] * vs[-1] + cfg.w[1] * rate + cfg.w[2] * float(np.mean(lane))
        if best is None or cost < best.cost:
            best = Plan(np.array(seq), path, cost, float(vs[-1]))
    return best
