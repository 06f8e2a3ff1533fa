"""Batch (no wall clock) simulation of the Ch. 7 left-turn scenario with the realistic car
dynamics (Eq. 7.24), with the agents' logic of common/leftturn/agents (the same code the real-time
services run): the pursuer drives its lane and turns left (u = -1) at a given x1; once it is off
its course the evader knows its pose (the fault broadcast), plans with V_-hc (Prop. 5) until it
enters T_E (t*), then plans back to its lane (Prop. 6); a sliding-mode tracker follows the plan.
Sec. 7.4 parameters (common/leftturn/params).

Outcome (common/leftturn/road.judge_t_a): collision (|evader - pursuer| <= l), left_omega (the
evader outside Omega, x1 in [0, 5.8], x2 in [0, 2.14]), success (the evader reached T_a of
Sec. 7.2.2: back on its lane's centre line at a state the pursuer cannot reach), timeout (none
of these by t_max = 400 s).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ...common.pursuit.game import Pose
from ...common.leftturn.agents import Evasion, LeftTurn
from ...common.leftturn.params import SEC_7_4, LeftTurnParams
from ...common.leftturn.planner import PlannerConfig
from ...common.leftturn.road import is_fault, judge_t_a
from ...common.leftturn.values import scenario_value


@dataclass(frozen=True)
class Scenario:
    p: LeftTurnParams = SEC_7_4  # Sec. 7.4, the same set the real-time run uses
    turn_x1: float = 3.5  # where the pursuer starts its left turn
    evade_from_start: bool = False  # Fig. 7.8's runs: the evader knows the pursuer from t0


@dataclass
class Result:
    outcome: str
    min_separation_m: float
    maneuver_time_s: float | None
    t_star: float | None
    evader: np.ndarray = field(repr=False)
    pursuer: np.ndarray = field(repr=False)
    plan_ms: list = field(default_factory=list, repr=False)
    t_fault: float | None = None  # when the pursuer's fault broadcast began


def simulate(evader0: np.ndarray, sc: Scenario = Scenario(),
             cfg: PlannerConfig = PlannerConfig()) -> Result:
    """One run on the true states: the evader learns the pursuer's pose once the pursuer is
    off its course (the fault broadcast of Sec. 7.3.2), exactly as the services do."""
    p = sc.p
    game = p.game
    ev_logic = Evasion(game, scenario_value(p.vp, p.ve, p.rp, p.l), p.re, p.plan_every_s, cfg)
    script = LeftTurn(sc.turn_x1)
    course = np.array(p.pursuer0)
    evader_car, pursuer_car = p.evader_car, p.pursuer_car
    x = np.asarray(evader0, dtype=float).copy()
    pose = Pose(*p.pursuer0)
    ev, pu = [x.copy()], [(pose.y1, pose.y2)]
    min_sep = np.inf
    turning = False
    t_fault = None
    t = 0.0
    while t < p.t_max:
        y = np.array([pose.y1, pose.y2, pose.y3])
        u = script.u(y, turning)
        turning = u != 0.0
        if t_fault is None and (sc.evade_from_start or is_fault(y, course, u)):
            t_fault = t
        d = ev_logic.step(t, x, pose if t_fault is not None else None, u)
        x = evader_car.flow(x, d, p.dT)  # exact arcs, as the planner's rollout
        pose = Pose(*map(float, pursuer_car.flow(y, u, p.dT)))  # Eq. 7.2, exact
        t += p.dT
        ev.append(x.copy())
        pu.append((pose.y1, pose.y2))
        min_sep = min(min_sep, float(np.hypot(x[0] - pose.y1, x[1] - pose.y2)))
        outcome = judge_t_a(x, (pose.y1, pose.y2), p.l, p.ve, p.vp)
        if outcome is not None:
            return Result(outcome, min_sep, t if outcome == "success" else None,
                          ev_logic.t_star, np.array(ev), np.array(pu), ev_logic.plan_ms, t_fault)
    return Result("timeout", min_sep, None, ev_logic.t_star, np.array(ev), np.array(pu),
                  ev_logic.plan_ms, t_fault)


def simulate_uncontrolled(evader0: np.ndarray, sc: Scenario = Scenario()) -> Result:
    """Fig. 7.9b: the same game with the evader's control not applied (d = 0, straight on)."""
    p = sc.p
    script = LeftTurn(sc.turn_x1)
    x = np.asarray(evader0, dtype=float).copy()
    y = np.array(p.pursuer0, dtype=float)
    ev, pu = [x.copy()], [tuple(y[:2])]
    min_sep = np.inf
    turning = False
    t = 0.0
    while t < p.t_max:
        u = script.u(y, turning)
        turning = u != 0.0
        x = p.evader_car.flow(x, 0.0, p.dT)
        y = np.asarray(p.pursuer_car.flow(y, u, p.dT), dtype=float)
        t += p.dT
        ev.append(x.copy())
        pu.append(tuple(y[:2]))
        min_sep = min(min_sep, float(np.hypot(x[0] - y[0], x[1] - y[1])))
        outcome = judge_t_a(x, (y[0], y[1]), p.l, p.ve, p.vp)
        if outcome is not None:
            return Result(outcome, min_sep, t if outcome == "success" else None, None,
                          np.array(ev), np.array(pu))
    return Result("timeout", min_sep, None, None, np.array(ev), np.array(pu))


def passing_side(r: Result) -> str:
    """Which side of the pursuer the evader passed at their closest approach: "below"
    (smaller x2, Fig. 7.9a's region A) or "above" (Fig. 7.9c's region C)."""
    n = min(len(r.evader), len(r.pursuer))
    d = np.hypot(r.evader[:n, 0] - r.pursuer[:n, 0], r.evader[:n, 1] - r.pursuer[:n, 1])
    k = int(np.argmin(d))
    return "below" if r.evader[k, 1] < r.pursuer[k, 1] else "above"


def region_of(r: Result) -> str:
    """Fig. 7.8's region letter of a start from its run: A success passing below the
    pursuer, C success passing above it, B a collision (no escape), D the rest (the road's
    bounds or the time limit stopped the maneuver)."""
    if r.outcome == "success":
        return "A" if passing_side(r) == "below" else "C"
    return "B" if r.outcome == "collision" else "D"
