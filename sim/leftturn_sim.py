"""Batch (no wall clock) simulation of the Ch. 7 left-turn scenario with the realistic car
dynamics (Eq. 7.24): the pursuer drives its lane and turns left (u = -1) at a random x1; the
evader plans with V_-hc (Prop. 5) until it enters T_E (t*), then plans back to its lane
(Prop. 6), and a sliding-mode tracker follows the plan. Sec. 7.4 parameters.

Outcome: collision (|evader - pursuer| <= l), left_road (evader off x2 in [0, 2.14]), success
(the pursuer has left the road and the evader is on it), timeout.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from ..common.game import Game, Pose, pursuer_step, to_reduced
from ..common.grid import Grid
from ..common.leftturn import v_minus_hc
from ..common.planner import PlannerConfig, plan_path
from ..common.tracking import integrate_path, sliding_mode_d

ROAD_X2 = (0.0, 2.14)
ROAD_X1 = (0.0, 5.8)


@dataclass(frozen=True)
class Scenario:
    ve: float = 0.038
    vp: float = 0.038
    re: float = 1.0
    rp: float = 3.0
    l: float = 0.33
    pursuer0: tuple = (5.35, 1.576, -np.pi / 2)
    turn_x1: float = 3.5  # where the pursuer starts its left turn
    dT: float = 0.5
    plan_every_s: float = 4.0
    t_max: float = 400.0


@dataclass
class Result:
    outcome: str
    min_separation_m: float
    maneuver_time_s: float | None
    t_star: float | None
    evader: np.ndarray = field(repr=False)
    pursuer: np.ndarray = field(repr=False)
    plan_ms: list = field(default_factory=list, repr=False)


@lru_cache(maxsize=4)
def _value(vp: float, ve: float, rp: float, l: float):
    return v_minus_hc(Game(vp, ve, rp, l), Grid(61, 6.0))


def _drive(x: np.ndarray, d: float, ve: float, re: float, dt: float, n: int = 5) -> np.ndarray:
    for _ in range(n):
        x = x + dt / n * np.array([ve * np.sin(x[2]), ve * np.cos(x[2]), ve * d / re])
    return x


def simulate(evader0: np.ndarray, sc: Scenario = Scenario(),
             cfg: PlannerConfig = PlannerConfig()) -> Result:
    import time

    game = Game(sc.vp, sc.ve, sc.rp, sc.l)
    vf = _value(sc.vp, sc.ve, sc.rp, sc.l)
    x = np.asarray(evader0, dtype=float).copy()
    pose = Pose(*sc.pursuer0)
    path = None
    t_star = None
    next_plan = 0.0
    ev, pu, plan_ms = [x.copy()], [(pose.y1, pose.y2)], []
    min_sep = np.inf
    t = 0.0
    while t < sc.t_max:
        turning = pose.y1 <= sc.turn_x1 or pose.y3 != sc.pursuer0[2]
        u = -1.0 if turning else 0.0
        z = to_reduced(x[:2], pose)
        in_te = ((z[0] - sc.rp) ** 2 + z[1] ** 2 < sc.rp ** 2 or
                 (z[0] + sc.rp) ** 2 + z[1] ** 2 < sc.rp ** 2)
        if t_star is None and in_te and np.hypot(*z) > sc.l:
            t_star = t
            next_plan = t  # Prop. 6: switch to the lane law now
        # after t*, hold the heading until the pursuer has passed (Sec. 7.2.2: do not veer
        # towards the pursuer to get back to the path), then plan back to the lane
        ahead = np.array([np.sin(x[2]), np.cos(x[2])]) @ (np.array([pose.y1, pose.y2]) - x[:2])
        passed = ahead < 0 or pose.y2 < ROAD_X2[0]
        if t_star is not None and not passed:
            path = integrate_path(x, np.zeros(4), sc.ve, sc.re, sc.plan_every_s)
            next_plan = t
        elif t >= next_plan:
            t0 = time.perf_counter()
            plan = plan_path(x, pose, u, vf if t_star is None else None, game, sc.re, cfg)
            plan_ms.append((time.perf_counter() - t0) * 1e3)
            path = plan.path
            next_plan = t + sc.plan_every_s
        d = sliding_mode_d(x, path, sc.re)
        x = _drive(x, d, sc.ve, sc.re, sc.dT)
        pose = pursuer_step(game, pose, u, sc.dT)
        t += sc.dT
        ev.append(x.copy())
        pu.append((pose.y1, pose.y2))
        sep = float(np.hypot(x[0] - pose.y1, x[1] - pose.y2))
        min_sep = min(min_sep, sep)
        if sep <= sc.l:
            return Result("collision", min_sep, None, t_star, np.array(ev), np.array(pu), plan_ms)
        if not (ROAD_X2[0] <= x[1] <= ROAD_X2[1]):
            return Result("left_road", min_sep, None, t_star, np.array(ev), np.array(pu), plan_ms)
        if pose.y2 < ROAD_X2[0] - 0.5 or pose.y1 < ROAD_X1[0] - 0.5:
            return Result("success", min_sep, t, t_star, np.array(ev), np.array(pu), plan_ms)
    return Result("timeout", min_sep, None, t_star, np.array(ev), np.array(pu), plan_ms)
