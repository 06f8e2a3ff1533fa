"""The road of Sec. 7.4 and the robots' frames: lanes, the odometry -> road frame map, the
fault test of Sec. 7.3.2 and the outcome of a maneuver (judge_t_a, for the batch and the live
run alike). Pure, no I/O.

Road frame: x1 along the road, x2 across it, headings from +x2 towards +x1 (Eq. 7.24). A robot's
odometry frame (the OI driver's) starts at its start pose with x forward and theta CCW.
"""

from __future__ import annotations

import math

import numpy as np

from ..dynamics.car import Car

ROAD_X2 = (0.0, 2.14)  # Sec. 7.4: two counter-flow lanes of 1.07 m
ROAD_X1 = (0.0, 5.8)  # Sec. 7.4: Omega's left and right bounds
EVADER_LANE = (0.0, 1.07)
PURSUER_LANE = (1.07, 2.14)
# judge_t_a's outcomes, then the time limit's: the batch (sim/leftturn) and the live referee
# (services/leftturn/scenario) decide a maneuver by this one criterion
OUTCOMES = ("success", "collision", "left_omega", "timeout")
SUCCESS_DEFINITION = (
    "the evader reaches T_a (Sec. 7.2.2): on its lane's path T_ss (centre line x2 = {c:.3f} m, "
    "within 0.15 m and 0.15 rad of it, heading +x1) at a state the pursuer cannot reach whatever "
    "it does (|e(tau) - y| - vp*tau > l along the rest of the lane path to x1 = {x1max} m), "
    "or crossing Omega's right bound x1 = {x1max} m on that path (T_a 'on the right boundary', "
    "Sec. 7.4), never closer than l = {l} m to the pursuer, never outside Omega (x1 in [0, 5.8], "
    "x2 in [0, 2.14]) otherwise, within t_max = {tmax:g} s; the pursuer leaving the road does "
    "not count")


def off_course(pose: np.ndarray, course: np.ndarray, max_heading: float = 0.15,
               max_offset: float = 0.15) -> bool:
    """Sec. 7.3.2's fault: heading more than `max_heading` rad from the course's heading or
    more than `max_offset` m to its side. pose and course are (x1, x2, heading). The defaults
    sit above the EKF's noise on Cricket ranges (a few cm, a few degrees) so that noise alone
    does not raise a fault."""
    dth = math.remainder(float(pose[2] - course[2]), 2 * math.pi)
    side = (float(pose[0] - course[0]) * math.cos(course[2])
            - float(pose[1] - course[1]) * math.sin(course[2]))
    return abs(dth) > max_heading or abs(side) > max_offset


def is_fault(pose: np.ndarray, course: np.ndarray, u: float) -> bool:
    """An agent broadcasts a fault while it commands a turn off its course (it knows its own
    command) or while its estimate is off the course anyway (Sec. 7.3.2)."""
    return u != 0.0 or off_course(pose, course)


def odometry_to_road(start: np.ndarray, x: float, y: float, theta: float) -> np.ndarray:
    """Road-frame pose of a robot that started at `start` = (x1, x2, heading) and whose
    odometry reads (x forward m, y left m, theta CCW rad)."""
    h = float(start[2])
    fwd = np.array([math.sin(h), math.cos(h)])
    left = np.array([-math.cos(h), math.sin(h)])
    p = np.asarray(start[:2], float) + x * fwd + y * left
    return np.array([p[0], p[1], h - theta])


def turn_rate_ccw(v: float, d: float, r: float) -> float:
    """The CCW turn rate (rad/s) a driver needs for turn command d of Eq. 7.24 (d > 0 turns
    towards +x1, i.e. clockwise seen from above)."""
    return -Car(v, r).turn_rate(d)


def lane_centre(lane: tuple = EVADER_LANE) -> float:
    """T_ss of Sec. 7.4: "the center of the evader's lane"."""
    return 0.5 * (lane[0] + lane[1])


def pursuer_cannot_reach(evader: np.ndarray, pursuer: tuple, l: float, ve: float, vp: float,
                         road_x1: tuple = ROAD_X1) -> bool:
    """Sec. 7.2.2's T_a test for an evader on T_ss: driving its lane's path straight on (+x1 at
    ve) to Omega's right bound, is it out of the pursuer's reach whatever the pursuer does?
    Conservative: the pursuer may move anywhere at vp (a disc of radius vp*tau, a superset of
    its car's reachable set), so the state is in T_a when |e(tau) - y| - vp*tau > l for every
    tau of the rest of the path. With ve >= vp an evader ahead of the pursuer by more than l
    in x1 always passes (the gap cannot shrink)."""
    tau_end = max(0.0, (road_x1[1] - float(evader[0])) / ve)
    tau = np.linspace(0.0, tau_end, 257)
    dx = float(evader[0]) + ve * tau - pursuer[0]
    dy = float(evader[1]) - pursuer[1]
    return bool(np.all(np.hypot(dx, dy) - vp * tau > l))


def success_definition(l: float, t_max: float) -> str:
    """judge_t_a's success in words, with the numbers of the run (region.json, report.json)."""
    return SUCCESS_DEFINITION.format(c=lane_centre(), x1max=ROAD_X1[1], l=l, tmax=t_max)


def judge_t_a(evader: np.ndarray, pursuer: tuple, l: float, ve: float, vp: float,
              road_x1: tuple = ROAD_X1, road_x2: tuple = ROAD_X2,
              lane: tuple = EVADER_LANE) -> str | None:
    """The outcome of Fig. 7.8 at one instant, or None while the maneuver goes on:
    collision (closer than l, into T_P), left_omega (the evader outside Omega, x1 in road_x1,
    x2 in road_x2, except through the right bound on its lane's path: that is T_a "on the
    right boundary" of Sec. 7.4, a success), success (the evader has reached T_a: on its
    lane's path T_ss -- within the
    fault test's tolerances of off_course of the lane's centre line, heading +x1 -- at a
    state the pursuer cannot reach, pursuer_cannot_reach). Whether the pursuer left the road
    does not enter. The one criterion of the batch runs and of the live referee."""
    if math.hypot(evader[0] - pursuer[0], evader[1] - pursuer[1]) <= l:
        return "collision"
    on_path = not off_course(evader, np.array([evader[0], lane_centre(lane), math.pi / 2]))
    if on_path and evader[0] >= road_x1[1]:
        return "success"  # T_a "on the right boundary" of Omega (Sec. 7.4), not in T_P
    if not (road_x1[0] <= evader[0] <= road_x1[1] and road_x2[0] <= evader[1] <= road_x2[1]):
        return "left_omega"
    if on_path and pursuer_cannot_reach(evader, pursuer, l, ve, vp, road_x1):
        return "success"
    return None
