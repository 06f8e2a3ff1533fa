"""Batch: Sec. 4.4's Homicidal Chauffeur game, the adaptive fuzzy pursuer against the
time-optimal evader (no wall clock).

Dynamics Eq. 4.12-4.16 in absolute coordinates (common/pursuit/game: exact arcs for the pursuer, a
straight step for the evader, sub-stepped so the 0.15 capture disc cannot be jumped); the
pursuer starts at the origin heading +x2, the evader at (1, 0) -- the centre of the pursuer's
right turn circle. The evader plays Eq. 6.20 on the project's V* (common/pursuit/feedback.evader_heading,
semi-Lagrangian on the Kruzkov value z = exp(-lam V*), which stays positive beyond the solver's
horizon cut). The pursuer's two objectives are the project's library laws (common/pursuit/laws:
min / max distance after a 0.5 s look-ahead, Eq. 4.1 with the evader assumed still).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ...common.errors import InvalidParameter
from ...common.games import fuzzy as F
from ...common.grid import Controls, Grid
from ...common.hj.nested import NestedValue, solve_hji_nested
from ...common.hj.settings import Interp
from ...common.hj.solvers import ValueFunction, solve_hji
from ...common.pursuit.feedback import evader_heading
from ...common.pursuit.game import Game, Pose, evader_step, pursuer_step, to_reduced
from ...common.pursuit.laws import apply_law

GAME = Game(vp=2.0, ve=1.0, r=1.0, l=0.15)     # Sec. 4.4.1
# One uniform grid (`--grid N`): [-10, 10]^2; at 201 nodes (dx = 0.1) V* is finite on every node
# for l = 0.15 but far from converged (V*(0, 1) = 18.1 s; 10.6 s at 401). The smaller [-3, 3]^2
# box of before was inf on most of its nodes -- the box edge, not the game.
GRID = Grid(201, 10.0)
# The default V*: nested grids, coarse to fine (common/hj/nested; README, Ch. 4, the convergence
# table of tests/bench/bench_fuzzy_vstar.py)
VSTAR_LEVELS = (Grid(101, 10.0), Grid(201, 2.5), Grid(401, 1.25))  # dx 0.2 / 0.025 / 0.00625
VSTAR_REACH = 200.0  # horizons kept in the nested solve: the thin channel needs it (nested's doc)
# The foot interpolation of the nested solve: the ENO quadratic (settings.Interp). The capture
# channel's neck (0.044 wide at x2 = 0.5) is smeared shut by the bilinear down to dx 0.0008
# (README, Ch. 4: the convergence table, tests/bench/bench_fuzzy_vstar.py)
VSTAR_INTERP = Interp.ENO
CONTROLS = Controls()
DT = 0.05          # control period (s)
SUBSTEPS = 5       # capture tested every 0.01 s (closing speed <= 3: 0.03 per sub-step)
T_MAX = 60.0


def value_function(game: Game = GAME, grid: Grid = GRID) -> ValueFunction:
    """V* on one uniform grid."""
    return solve_hji(game, grid, CONTROLS)


def nested_value(game: Game = GAME, levels=VSTAR_LEVELS, on_round=None,
                 interp: Interp = VSTAR_INTERP) -> NestedValue:
    """V* on the nested grids `levels` (common/hj/nested), the foot interpolation `interp`."""
    return solve_hji_nested(game, levels, CONTROLS, reach=VSTAR_REACH, on_round=on_round,
                            interp=interp)


def _at(vf, x) -> ValueFunction:
    """The ValueFunction that answers at x (the finest nested grid holding x)."""
    return vf.pick(x) if isinstance(vf, NestedValue) else vf


V_POINTS = ((0.0, 1.0), (1.0, 0.0), (0.0, 0.3), (0.0, -1.0), (2.0, 2.0))  # reported V* states


def describe_v_star(vf: ValueFunction | NestedValue, solve_s: float) -> dict:
    """fuzzy.json's v_star: the grid(s), V* at V_POINTS, the finite share per grid."""
    levels = vf.levels if isinstance(vf, NestedValue) else (vf,)
    out = {"grids": [dict(v.grid.as_dict(), dx=v.grid.dx) for v in levels],
           "solve_s": round(solve_s, 1), "interp": Interp(levels[0].interp).name.lower(),
           "finite_fraction": [float(v.finite.mean()) for v in levels],
           "kruzkov_positive_fraction": [float((v.z > 0).mean()) for v in levels]}
    for x in V_POINTS:
        here = _at(vf, x)
        out[f"V_at_{x[0]:g}_{x[1]:g}"] = float(here.grid.interpolate(here.V, np.array(x)))
    if isinstance(vf, NestedValue):
        out["rounds"] = vf.rounds
    return out


@dataclass
class FuzzyGame:
    learning: bool
    captured: bool
    capture_time: float | None
    series: dict = field(repr=False)   # t, pursuer (N, 3), evader (N, 2), u, s, s_explore, ...


EVADERS = ("v-star", "turn-centre")


def turn_centre_heading(x: np.ndarray, pose: Pose, game: Game) -> float:
    """A scripted evader (not the seed's): heads for the nearer centre of the pursuer's turn
    circles, (+-r, 0) in reduced coordinates -- where Sec. 4.4.3 describes the time-optimal
    evader staying ("within the pursuer's turning radius"). At speed ve it cannot stand still,
    so it loops about the centre."""
    cx = game.r if x[0] >= 0 else -game.r
    return math.atan2(cx - x[0], -x[1]) + pose.y3


def play(vf: ValueFunction | NestedValue | None, learning: bool, rng: np.random.Generator,
         p: F.FuzzyParams = F.FuzzyParams(), game: Game = GAME, t_max: float = T_MAX,
         dt: float = DT, substeps: int = SUBSTEPS, evader: str = "v-star",
         evader0: tuple = (1.0, 0.0)) -> FuzzyGame:
    """One game; learning=False keeps the consequents at 0 (exploration noise only)."""
    if not (dt > 0 and t_max > 0 and t_max / dt <= 1e6 and substeps >= 1):
        raise InvalidParameter("need dt > 0, t_max > 0, at most 1e6 steps, substeps >= 1")
    if evader not in EVADERS or (evader == "v-star" and vf is None):
        raise InvalidParameter(f"evader must be one of {', '.join(EVADERS)} (v-star needs V*)")
    chi = np.zeros(p.rules)
    zeta = np.zeros(p.rules)
    pose = Pose(0.0, 0.0, 0.0)
    ev = np.array(evader0, dtype=float)
    x = to_reduced(ev, pose)
    phi = F.bearing(x)
    rate = 0.0
    h = dt / substeps
    rec = {k: [] for k in ("t", "px", "py", "ph", "ex", "ey", "u", "s", "s_explore", "phi",
                           "phi_dot", "r", "delta", "stagnant", "kruzkov_positive")}
    captured, t_cap = False, None
    steps = int(round(t_max / dt))
    for k in range(steps):
        t = k * dt
        w = F.rule_weights(phi, rate, p)
        s = F.ts_output(w, chi)
        v_now = F.ts_output(w, zeta)
        s_exp = s + p.sigma * float(rng.standard_normal())
        u_min = apply_law("min_distance", x, CONTROLS.u, game.vp, game.r)
        u_max = apply_law("max_distance", x, CONTROLS.u, game.vp, game.r)
        u = F.compile_objectives(s_exp, u_min, u_max)
        here = None if vf is None else _at(vf, x)
        if evader == "v-star":
            d_abs = evader_heading(x, here, game, CONTROLS) + pose.y3
        else:
            d_abs = turn_centre_heading(x, pose, game)
        for key, val in (("t", t), ("px", pose.y1), ("py", pose.y2), ("ph", pose.y3),
                         ("ex", ev[0]), ("ey", ev[1]), ("u", u), ("s", s), ("s_explore", s_exp),
                         ("phi", phi), ("phi_dot", rate),
                         ("stagnant", float(F.stagnant(phi, rate))),
                         # the evader's V* information at its state: z = exp(-lam V*) > 0
                         ("kruzkov_positive", math.nan if here is None else
                          float(here.grid.contains(x) and here.grid.interpolate(
                              here.z.reshape(here.grid.n, here.grid.n), x) > 0))):
            rec[key].append(val)
        for m in range(substeps):
            pose = pursuer_step(game, pose, u, h)
            ev = evader_step(game, ev, d_abs, h)
            if math.hypot(ev[0] - pose.y1, ev[1] - pose.y2) < game.l:
                captured, t_cap = True, t + (m + 1) * h
                break
        x = to_reduced(ev, pose)
        phi_next = F.bearing(x)
        rate = F.bearing_rate(phi_next, phi, dt)
        phi = phi_next
        r_next = F.reinforcement(phi, rate, p.reinf_rate_scale)
        v_next = F.ts_output(F.rule_weights(phi, rate, p), zeta)
        delta = F.temporal_difference(r_next, v_next, v_now, p)
        rec["r"].append(r_next)
        rec["delta"].append(delta)
        if learning:
            chi, zeta = F.adapt(chi, zeta, w, s, s_exp, delta, p)
        if captured:
            break
    series = {k: np.asarray(v, dtype=float) for k, v in rec.items()}
    series["pursuer"] = np.column_stack([series.pop("px"), series.pop("py"), series.pop("ph")])
    series["evader"] = np.column_stack([series.pop("ex"), series.pop("ey")])
    series["chi"] = chi
    return FuzzyGame(learning, captured, t_cap, series)


def run(games: int, seed: int, vf: ValueFunction | NestedValue | None = None,
        p: F.FuzzyParams = F.FuzzyParams(), t_max: float = T_MAX,
        evader: str = "v-star", on_progress=None) -> dict:
    """`games` games per scenario, game g's noise from (seed, g) -- the same draws with and
    without learning. Returns {"without_learning": [FuzzyGame], "with_learning": [...]}.
    on_progress(done, total) after each game (services/progress)."""
    if games < 1:
        raise InvalidParameter(f"games must be >= 1, got {games}")
    if vf is None and evader == "v-star":
        vf = nested_value()
    out = {}
    done = 0
    for name, learning in (("without_learning", False), ("with_learning", True)):
        out[name] = []
        for g in range(games):
            out[name].append(play(vf, learning, np.random.default_rng([seed & 0xFFFFFFFF, g]),
                                  p, t_max=t_max, evader=evader))
            done += 1
            if on_progress is not None:
                on_progress(done, 2 * games)
    return out


def summary(games: list[FuzzyGame]) -> dict:
    times = [g.capture_time for g in games if g.captured]
    return {"games": len(games), "captured": len(times),
            "median_capture_s": float(np.median(times)) if times else None}
