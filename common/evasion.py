"""The left-turn agents' decision logic (Sec. 7.2.2, 7.3.2-7.3.4, 7.4.2), shared by the batch
simulation (sim/leftturn_sim) and the real-time services (services/leftturn_*): pure, no I/O.

- `Evasion`: the evader's high-level controller. Until an agent broadcasts a fault it keeps its
  lane (the lane term of Eq. 7.41 only); once the pursuer is known it plans with V_-hc
  (Prop. 5) every `plan_every_s`, and when it first enters T_E (t*) it switches to the lane law
  (Prop. 6) -- holding its heading until the pursuer has passed, so it does not veer towards
  the pursuer on the way back. The sliding-mode tracker turns the current path into d.
- `LeftTurn`: the pursuer's script: straight, then u = -1 from `turn_x1` on.
- `off_course`: the fault test of Sec. 7.3.2 (maneuvering too far from the steady course).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .game import Game, Pose, to_reduced
from .planner import PlannerConfig, plan_path
from .solvers import ValueFunction
from .tracking import Path, integrate_path, sliding_mode_d

ROAD_X2 = (0.0, 2.14)  # Sec. 7.4: two counter-flow lanes of 1.07 m
EVADER_LANE = (0.0, 1.07)
PURSUER_LANE = (1.07, 2.14)


def off_course(pose: np.ndarray, course: np.ndarray, max_heading: float = 0.05,
               max_offset: float = 0.1) -> bool:
    """Sec. 7.3.2's fault: heading more than `max_heading` rad from the course's heading or
    more than `max_offset` m to its side. pose and course are (x1, x2, heading)."""
    dth = math.remainder(float(pose[2] - course[2]), 2 * math.pi)
    side = (float(pose[0] - course[0]) * math.cos(course[2])
            - float(pose[1] - course[1]) * math.sin(course[2]))
    return abs(dth) > max_heading or abs(side) > max_offset


@dataclass(frozen=True)
class LeftTurn:
    """Sec. 7.4.2's pursuer: drives its lane, then turns left (u = -1) once y1 <= turn_x1."""

    turn_x1: float

    def u(self, y: np.ndarray, turning: bool) -> float:
        return -1.0 if turning or y[0] <= self.turn_x1 else 0.0


def in_turn_discs(z: np.ndarray, game: Game) -> bool:
    """z in T_E (the pursuer's turn discs, Eq. 7.18) and outside the collision ball T_P."""
    r = game.r
    inside = (z[0] - r) ** 2 + z[1] ** 2 < r * r or (z[0] + r) ** 2 + z[1] ** 2 < r * r
    return bool(inside and math.hypot(z[0], z[1]) > game.l)


@dataclass
class Evasion:
    game: Game  # vp, ve, r = r_p, l of the reduced model
    vf: ValueFunction  # V_-hc (Prop. 5)
    re: float
    plan_every_s: float = 4.0
    planner: PlannerConfig = PlannerConfig()
    road_x2: tuple = ROAD_X2
    t_star: float | None = None
    path: Path | None = None
    next_plan: float = 0.0
    plan_ms: list = field(default_factory=list)
    planned_against: int = 0  # plans that used V_-hc

    def step(self, t: float, x: np.ndarray, pursuer: Pose | None, u_pursuer: float) -> float:
        """The turn command d in [-1, 1] (Eq. 7.24) for evader pose x at time t; pursuer is
        None while no fault has been broadcast."""
        x = np.asarray(x, dtype=float)
        if pursuer is not None:
            z = to_reduced(x[:2], pursuer)
            if self.t_star is None and in_turn_discs(z, self.game):
                self.t_star = t
                self.next_plan = t  # Prop. 6: switch to the lane law now
            ahead = (np.array([math.sin(x[2]), math.cos(x[2])])
                     @ (np.array([pursuer.y1, pursuer.y2]) - x[:2]))
            passed = ahead < 0 or pursuer.y2 < self.road_x2[0]
        if pursuer is not None and self.t_star is not None and not passed:
            self.path = integrate_path(x, np.zeros(4), self.game.ve, self.re, self.plan_every_s)
            self.next_plan = t
        elif self.path is None or t >= self.next_plan:
            against = pursuer is not None and self.t_star is None
            t0 = time.perf_counter()
            plan = plan_path(x, pursuer, u_pursuer,
                             self.vf if against else None, self.game, self.re, self.planner)
            self.plan_ms.append((time.perf_counter() - t0) * 1e3)
            self.planned_against += against
            self.path = plan.path
            self.next_plan = t + self.plan_every_s
        return sliding_mode_d(x, self.path, self.re)


def judge(evader: np.ndarray, pursuer: np.ndarray, l: float,
          road_x2: tuple = ROAD_X2, road_x1: tuple = (0.0, 5.8)) -> str | None:
    """The outcome of Sec. 7.4 at one instant from the true positions, or None while the
    maneuver goes on: collision (closer than l), left_road (the evader off x2 in the road),
    success (the pursuer has left the road)."""
    if math.hypot(evader[0] - pursuer[0], evader[1] - pursuer[1]) <= l:
        return "collision"
    if not (road_x2[0] <= evader[1] <= road_x2[1]):
        return "left_road"
    if pursuer[1] < road_x2[0] - 0.5 or pursuer[0] < road_x1[0] - 0.5:
        return "success"
    return None
