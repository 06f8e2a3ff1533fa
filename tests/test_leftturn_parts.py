"""Ch. 7 building blocks: path feasibility, the sliding-mode tracker, the EKF on simulated
Cricket ranges."""

import numpy as np
import pytest

from swerve.common.dynamics.car import Car
from swerve.common.leftturn.ekf import RobotEKF
from swerve.common.leftturn.params import SEC_7_4
from swerve.common.leftturn.tracking import integrate_path, sliding_mode_d
from swerve.sim.cricket import CricketSystem

VE, RE = SEC_7_4.ve, SEC_7_4.re
CAR = Car(VE, RE)


def drive(x, d, dt):
    return CAR.flow(x, d, dt)


def test_car_flow_is_the_arc_and_converges_to_euler():
    """Eq. 7.24's exact flow: a quarter turn at d = 1 lands on the circle of radius r_e about
    (x1 + r_e, x2) (heading +x2, turning towards +x1); fine Euler steps converge to it at first
    order; the velocity is Eq. 7.24's right-hand side."""
    x0 = np.array([1.0, 2.0, 0.0])
    t = (np.pi / 2) * RE / VE
    x = CAR.flow(x0, 1.0, t)
    assert np.allclose(x, [1.0 + RE, 2.0 + RE, np.pi / 2], rtol=0, atol=1e-12)
    assert np.allclose(CAR.flow(x0, 0.0, 10.0), [1.0, 2.0 + 10 * VE, 0.0], rtol=0, atol=1e-12)
    errs = []
    for n in (100, 200):
        y = x0.copy()
        for _ in range(n):
            y = CAR.euler(y, 1.0, t / n)
        errs.append(np.abs(y - x).max())
    assert errs[1] < 0.6 * errs[0] and errs[1] < 0.01
    assert np.allclose(CAR.velocity(x0, 0.5), [0.0, VE, VE * 0.5 / RE])
    # A = d euler / dx by central differences
    h = 1e-6
    A = np.column_stack([(CAR.euler(x0 + e, 0.3, 0.5) - CAR.euler(x0 - e, 0.3, 0.5)) / (2 * h)
                         for e in np.eye(3) * h])
    assert np.allclose(A, CAR.jacobian_x(x0, 0.3, 0.5), atol=1e-8)


def test_generated_paths_are_feasible():
    rng = np.random.default_rng(0)
    for _ in range(20):
        path = integrate_path(np.array([1.0, 0.5, 0.3]), rng.uniform(-1, 1, 8), VE, RE, 2.0)
        r = path.curvature_radius()
        assert np.all(np.abs(r[np.isfinite(r)]) >= RE * (1 - 1e-6))


@pytest.mark.parametrize("d_path", [0.0, 0.4])
def test_tracker_converges(d_path):
    """Straight (d=0) and curved (radius r_e/0.4 = 2.5 m) paths, starting 0.15 m off and 0.3
    rad askew: the offset falls below 2 cm and stays there."""
    path = integrate_path(np.array([0.0, 0.0, 0.0]), np.full(60, d_path), VE, RE, 2.0)
    x = np.array([0.15, 0.0, -0.3])
    offs = []
    for _ in range(1000):
        d = sliding_mode_d(x, path, RE)
        x = drive(x, d, 0.1)
        offs.append(np.min(np.hypot(*(path.xy - x[:2]).T)))
    offs = np.array(offs)
    assert offs[0] > 0.1 and offs[-300:].max() < 0.02


def test_ekf_converges_on_cricket_ranges():
    cs = CricketSystem(rng=np.random.default_rng(3))
    hmap = cs.calibrate(nx=25, ny=17, samples=4)
    cs.rng = np.random.default_rng(4)
    ekf = RobotEKF(VE, RE, dT=0.5, hmap=hmap)
    x = np.array([2.9, 0.8, np.pi / 2])  # a 1 m circle inside the room (d = -1: left)
    ekf.init(x + np.array([0.3, -0.25, 0.3]))
    errs = [np.hypot(0.3, -0.25)]
    for k in range(400):
        d = -1.0
        x = drive(x, d, 0.5)
        ekf.predict(d)
        ekf.update(cs.measure(x))
        errs.append(np.hypot(*(ekf.x[:2] - x[:2])))
    assert errs[0] > 0.3
    assert np.median(errs[-100:]) < 0.05
    assert ekf.updates > 100
    print('final error', np.median(errs[-100:]), 'rejected', ekf.rejected)


def test_v_minus_hc_reaches_the_turn_discs():
    """Sec. 7.4 parameters in the reduced frame: vp = ve = 0.038 m/s, r_p = 3 m, l = 0.33 m."""
    from swerve.common.pursuit.game import Game
    from swerve.common.grid import Grid
    from swerve.common.leftturn.values import collision_ball, turn_discs, v_minus_hc
    game = Game(vp=0.038, ve=0.038, r=3.0, l=0.33)
    grid = Grid(61, 6.0)
    vf = v_minus_hc(game, grid)
    t_e = turn_discs(game, grid) & ~collision_ball(game, grid)
    assert (vf.V[t_e] == 0).all()
    assert not np.isfinite(vf.V[collision_ball(game, grid)]).any()
    reach = np.isfinite(vf.V) & ~t_e
    assert reach.sum() > 0.2 * t_e.sum()  # states outside T_E from where the evader gets in


def test_planner_keeps_the_lane_and_a_feasible_path():
    from swerve.common.pursuit.game import Game, Pose
    from swerve.common.grid import Grid
    from swerve.common.leftturn.values import v_minus_hc
    from swerve.common.leftturn.planner import plan_path
    game = Game(vp=0.038, ve=0.038, r=3.0, l=0.33)
    vf = v_minus_hc(game, Grid(61, 6.0))
    far = Pose(50.0, 1.576, -np.pi / 2)  # no pursuer anywhere near
    plan = plan_path(np.array([0.5, 0.9, np.pi / 2]), far, -1.0, vf, game, RE)
    assert 0.1 < plan.path.xy[:, 1].min() and plan.path.xy[:, 1].max() < 1.1
    r = plan.path.curvature_radius()
    assert np.all(np.abs(r[np.isfinite(r)]) >= RE * (1 - 1e-6))


def test_lane_value_is_finite_on_the_road_and_leads_to_the_centre():
    from swerve.common.grid import Grid
    from swerve.common.leftturn.values import lane_value
    grid = Grid(81, 2.4)  # x2 - 1.07 in [-2.4, 2.4] covers the road [0, 2.14]; x1 long enough
    vf = lane_value(0.038, grid, 1.07, lane=(0.0, 1.07), road=(0.0, 2.14))
    X1, X2 = grid.mesh()
    x2 = X2 + 1.07
    # the evader's own lane (the grid's x1 extent bounds how far it can drift sideways)
    own_lane = (x2 > 0.05) & (x2 < 1.07)
    assert np.isfinite(vf.V[own_lane & (np.abs(X1) < 0.5)]).all()
    assert not np.isfinite(vf.V[(x2 <= 0) | (x2 >= 2.14)]).any()
    # from the lane's edge the time is about the lateral distance / (ve sin 30 deg)
    i = np.argmin(np.abs(grid.axis - 0.0))
    j = np.argmin(np.abs(x2[i] - 1.0))
    lateral = abs(x2[i, j] - 0.535) - 0.05
    assert vf.V[i, j] == pytest.approx(lateral / (0.038 * 0.5), rel=0.25)


def test_batch_left_turn_avoids_a_late_turner():
    """Pursuer turning left at x1 = 4.5: driving straight passes within 0.34 m (l = 0.33) from
    (0.5, 0.8); the evader, told by the fault broadcast once the turn starts, succeeds with a
    wider berth."""
    from swerve.sim.leftturn.sim import Scenario, simulate
    r = simulate(np.array([0.5, 0.8, np.pi / 2]), Scenario(turn_x1=4.5))
    assert r.outcome == "success"
    assert r.min_separation_m > 0.45
    assert r.t_fault == pytest.approx((5.35 - 4.5) / 0.038, abs=1.0)
    assert r.t_star is not None and r.t_star > r.t_fault


@pytest.mark.parametrize("x1,x2", [(2.0, 0.3), (2.5, 0.53), (3.0, 0.8)])
def test_region_a_succeeds(x1, x2):
    """Fig. 7.8's setup (pursuer turns at y(t0), evader evades from t0): starts near the
    pursuer's turn disc succeed with the printed cost of Eq. 7.41 and with the clearance guard."""
    from swerve.common.leftturn.planner import PlannerConfig
    from swerve.sim.leftturn.sim import Scenario, simulate
    sc = Scenario(turn_x1=5.35, evade_from_start=True)
    for cfg in (PlannerConfig(), PlannerConfig(clearance=None)):
        r = simulate(np.array([x1, x2, np.pi / 2]), sc, cfg)
        assert r.outcome == "success" and r.min_separation_m > 0.4


@pytest.mark.parametrize("x1,x2", [(0.3, 0.53), (0.8, 0.3), (1.2, 0.8)])
def test_region_b_collides_with_the_printed_cost_and_not_with_the_guard(x1, x2):
    """Far starts (x1 <= 1.2) meet the turning pursuer where it crosses the lane: with Eq. 7.41
    as printed the evader enters T_E on the rim the pursuer is about to sweep and collides
    (this reproduction's region B); rejecting paths predicted to pass within l + 0.15 m of the
    pursuer succeeds."""
    from swerve.common.leftturn.planner import PlannerConfig
    from swerve.sim.leftturn.sim import Scenario, simulate
    sc = Scenario(turn_x1=5.35, evade_from_start=True)
    printed = simulate(np.array([x1, x2, np.pi / 2]), sc, PlannerConfig(clearance=None))
    assert printed.outcome == "collision" and printed.t_star is not None
    guarded = simulate(np.array([x1, x2, np.pi / 2]), sc)
    assert guarded.outcome == "success" and guarded.min_separation_m > 0.4


def test_region_experiment_cli(tmp_path):
    import json

    from helpers import run_cli  # in-process main(): one process's work
    p = run_cli(["experiment", "left-turn-region", "--samples", "4", "--seed", "2", "--out",
                 str(tmp_path)])
    assert p.returncode == 0, p.stderr[-2000:]
    res = json.loads((tmp_path / "region.json").read_text())
    assert res["samples"] == 4 and 0 <= res["success_fraction"] <= 1
    # the issue-16 contract: Omega is the road by default, success is reaching T_a
    assert res["omega"] == "road"
    assert res["omega_bounds"] == [[0.0, 5.8], [0.0, 2.14]]
    assert "T_a" in res["success_definition"]
    assert set(res["outcomes"]) == {"success", "collision", "left_omega", "timeout"}
    assert all(0 <= r["x1"] <= 5.8 and 0 <= r["x2"] <= 2.14 for r in res["runs"])
    # Fig. 7.8's regions A-D per start and Fig. 7.9's trajectories
    assert sum(res["regions"].values()) == 4
    assert all(r["region"] == ("B" if r["outcome"] == "collision" else
                               "D" if r["outcome"] != "success" else r["region"])
               and r["region"] in "ABCD" for r in res["runs"])
    assert set(res["fig_7_9"]) == set("abcd")
    assert (tmp_path / "trajectories.png").stat().st_size > 10_000
    lo, hi = res["ci95"]
    assert lo <= res["success_fraction"] <= hi
    assert sum(res["outcomes"].values()) == 4
    assert (tmp_path / "region.png").stat().st_size > 10_000
    # Fig. 7.7: V_-hc finite on the road except around T_P (Sec. 7.4.1)
    assert (tmp_path / "value.png").stat().st_size > 10_000
    assert 0.9 < res["v_minus_hc_finite_on_road"] < 1.0
    bad = run_cli(["experiment", "left-turn-region", "--samples", "0", "--out", str(tmp_path)])
    assert bad.returncode == 2 and "Traceback" not in bad.stderr
    for argv in (["--samples", "0"], ["--samples", "-3"], ["--omega", "highway"]):
        bad = run_cli(["experiment", "left-turn-region", *argv, "--out", str(tmp_path / "b")])
        assert bad.returncode == 2, argv
        assert len(bad.stderr.strip().splitlines()) == 1 and "Traceback" not in bad.stderr
        assert not (tmp_path / "b").exists()  # refused before any work


def test_region_experiment_lane_omega(tmp_path):
    """`--omega lane` keeps the lane-only result under its own name and bounds."""
    import json

    from helpers import run_cli
    p = run_cli(["experiment", "left-turn-region", "--omega", "lane", "--samples", "2",
                 "--seed", "2", "--out", str(tmp_path)])
    assert p.returncode == 0, p.stderr[-2000:]
    res = json.loads((tmp_path / "region.json").read_text())
    assert res["omega"] == "lane" and res["omega_bounds"] == [[0.0, 3.5], [0.1, 1.0]]
    assert all(0 <= r["x1"] <= 3.5 and 0.1 <= r["x2"] <= 1.0 for r in res["runs"])


def test_library_rejects_bad_experiment_input(tmp_path):
    from swerve.sim.leftturn.experiment import ExperimentError, run
    with pytest.raises(ExperimentError):
        run(3, 0, tmp_path, progress=False, omega="highway")
    with pytest.raises(ExperimentError):
        run(0, 0, tmp_path, progress=False)


def test_fig_7_9_sides_and_the_uncontrolled_crash():
    """Fig. 7.9: a start that passes below the turning pursuer is region A, and the same start
    without the control (b) crashes."""
    from swerve.sim.leftturn.sim import Scenario, region_of, simulate, simulate_uncontrolled
    sc = Scenario(turn_x1=5.35, evade_from_start=True)
    x0 = np.array([3.6174, 1.2987, np.pi / 2])
    r = simulate(x0, sc)
    assert r.outcome == "success" and region_of(r) == "A"
    assert simulate_uncontrolled(x0, sc).outcome == "collision"


def test_success_is_reaching_t_a_not_the_pursuer_leaving_the_road():
    """Sec. 7.2.2: success is the evader on T_ss at a state the pursuer cannot reach. The old
    judge (gone: the batch and the live referee share judge_t_a) called any instant with the
    pursuer off the road a success, wherever the evader was."""
    from swerve.common.leftturn import road
    from swerve.common.leftturn.road import judge_t_a
    assert not hasattr(road, "judge")  # one criterion
    ve = vp = 0.038
    gone = (2.35, -1.5)  # the pursuer below the road after its left turn
    swerved = np.array([2.0, 1.5, np.pi / 2])  # evader in the pursuer's lane
    assert judge_t_a(swerved, gone, 0.33, ve, vp) is None  # not back on its lane's path
    crooked = np.array([3.0, 0.535, np.pi / 2 + 0.4])  # on the centre line, heading off it
    assert judge_t_a(crooked, gone, 0.33, ve, vp) is None
    back = np.array([3.0, 0.535, np.pi / 2])
    assert judge_t_a(back, gone, 0.33, ve, vp) == "success"  # ahead of it by > l in x1
    # on the path but the pursuer still ahead and crossing the lane: reachable, not T_a
    assert judge_t_a(np.array([1.0, 0.535, np.pi / 2]), (3.0, 0.8), 0.33, ve, vp) is None
    # outside Omega: to the right of x1 = 5.8 off the lane path, or below the road
    assert judge_t_a(np.array([5.9, 1.5, np.pi / 2]), gone, 0.33, ve, vp) == "left_omega"
    # ... but through the right bound on the lane path is T_a "on the right boundary"
    assert judge_t_a(np.array([5.81, 0.535, np.pi / 2]), gone, 0.33, ve, vp) == "success"
    assert judge_t_a(np.array([3.0, -0.01, np.pi / 2]), gone, 0.33, ve, vp) == "left_omega"
    assert judge_t_a(back, (3.1, 0.6), 0.33, ve, vp) == "collision"


def test_one_parameter_set_for_batch_and_live():
    """Sec. 7.4's numbers are typed once (common/leftturn/params): the batch Scenario holds the
    set, the real-time run's node parameters are read from it; the pursuer starts at
    y(t0) = (5.35, 1.576, -pi/2) in both."""
    from swerve.services.leftturn.scenario import scenario_params
    from swerve.sim.leftturn.sim import Scenario
    live = scenario_params(1, 8.0, 4.8, 0.25, "printed")
    assert Scenario().p is SEC_7_4
    assert live["start"]["pursuer"] == list(SEC_7_4.pursuer0)
    assert live["start"]["pursuer"][1] == 1.576
    assert live["start"]["evader"] == list(SEC_7_4.evader0)
    for k in ("ve", "vp", "re", "rp", "l", "dT", "plan_every_s", "meas_period", "t_max"):
        assert live[k] == getattr(SEC_7_4, k)


def test_eq_7_41_row2_as_printed_against_a_linear_value():
    """Eq. 7.41 row 2 = v_e sin(x3) dV/dx1 + v_e cos(x3) dV/dx2 in absolute coordinates: for
    V(z) = 2 z1 + 3 z2 and z = R(y3)(x - y), grad_x V = R^T (2, 3). The earlier
    (V(tf) - V(t0))/T would not depend on the evader's heading x3 at all."""
    import dataclasses

    from swerve.common.leftturn.planner import PlannerConfig, eq_7_41_row2
    from swerve.common.leftturn.values import scenario_value
    vf = scenario_value(0.038, 0.038, 3.0, 0.33)
    Z1, Z2 = vf.grid.mesh()
    lin = dataclasses.replace(vf, V=2.0 * Z1 + 3.0 * Z2)
    y3 = 0.7
    c, s = np.cos(y3), np.sin(y3)
    z = np.array([[[0.4, -1.1], [1.3, 0.2]]])
    x3 = np.array([[0.3, 2.0]])
    got = eq_7_41_row2(lin, z, np.array([c, c]), np.array([s, s]), x3, 0.038, 0.05, 1e4)
    gx = np.array([[c, s], [-s, c]]) @ np.array([2.0, 3.0])
    want = 0.038 * (np.sin(x3) * gx[0] + np.cos(x3) * gx[1])
    assert np.allclose(got, want, rtol=1e-6)
    with pytest.raises(ValueError):
        PlannerConfig(row2="typo")
